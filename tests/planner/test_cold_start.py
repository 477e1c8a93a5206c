"""Cold start: planning on closed-form imports no solver package, and none is lost.

Each check runs in a fresh interpreter (a subprocess), since this process has long
imported everything. Timings are in bench/bench_cold_start.py, never here.
"""

import json
import subprocess
import sys
from pathlib import Path

import orjson
import pytest

ROOT = Path(__file__).resolve().parents[2]
# the two tests of planning then a backend family read one interpreter (a module fixture)
pytestmark = pytest.mark.xdist_group("planner-cold-start")

# what planning a circle on closed-form must not import: the solver packages and modelling
# layers, the plotting and optimisation libraries, the other packages of the project
HEAVY = ["cvxpy", "qpsolvers", "clarabel", "osqp", "scs", "ecos", "daqp", "quadprog", "piqp",
         "proxsuite", "highspy", "casadi", "matplotlib", "scipy.optimize", "scipy.sparse",
         "service", "controller", "fastapi", "tqdm"]


def _loaded_after(steps: list[str]) -> list[list[str]]:
    """Run ``steps`` one after another in one fresh interpreter; after each, which of HEAVY it
    has imported so far."""
    report = f"__import__('json').dumps([m for m in {HEAVY!r} if m in __import__('sys').modules])"
    probe = "\n".join(f"{step}\nprint({report})" for step in steps)
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    return [json.loads(line) for line in out.stdout.strip().splitlines()[-len(steps):]]


@pytest.fixture(scope="module")
def plan_then_cvxpy(tmp_path_factory) -> tuple[list[str], list[str], Path]:
    """One fresh interpreter: plan the paper's request on closed-form through the CLI, then
    ask the registry for ``cvxpy:CLARABEL``; what is imported after each step.

    The second step sees what the first loaded; the first test asserts that this holds no
    module of HEAVY, so each HEAVY module imported by the second step is imported by it,
    as in an interpreter of its own.
    """
    out = tmp_path_factory.mktemp("cold") / "plan.json"
    after_plan, after_cvxpy = _loaded_after([
        ("from planner.cli import main\n"
         f"assert main(['plan', 'examples/paper.json', '-o', {str(out)!r}]) == 0"),
        "from planner.backends import get_backend\nget_backend('cvxpy:CLARABEL')"])
    return after_plan, after_cvxpy, out


def test_cli_plan_on_closed_form_imports_no_solver_package(plan_then_cvxpy):
    loaded, _, out = plan_then_cvxpy
    assert loaded == []
    assert orjson.loads(out.read_bytes())["status"] == "optimal"  # 9.5 MB: orjson reads it 4x faster


def test_a_backend_family_imports_its_own_package_only(plan_then_cvxpy):
    before, loaded, _ = plan_then_cvxpy
    assert before == []  # so what follows was imported by get_backend('cvxpy:CLARABEL')
    assert "cvxpy" in loaded
    assert "qpsolvers" not in loaded and "casadi" not in loaded


def test_backends_command_still_lists_every_installed_backend():
    import cvxpy
    import qpsolvers

    from planner.backends.cvxpy_ import SOLVERS

    out = subprocess.run([sys.executable, "-m", "planner.cli", "backends"], capture_output=True,
                         text=True, cwd=ROOT, check=True).stdout
    listed = [line.split()[0] for line in out.splitlines() if line.strip()]
    expected = (["closed-form"]
                + [f"cvxpy:{s}" for s in SOLVERS if s in cvxpy.installed_solvers()]
                + [f"qpsolvers:{s}" for s in sorted(qpsolvers.available_solvers)]
                + ["batched:osqp", "batched:clarabel"])
    assert listed == expected


def test_unknown_backend_still_names_the_installed_ones():
    from planner.backends import get_backend
    from planner.errors import SolverNotFound

    try:
        get_backend("cvxpy:NOPE")
    except SolverNotFound as exc:
        assert "qpsolvers:daqp" in str(exc) and "batched:osqp" in str(exc)
    else:
        raise AssertionError("an unknown backend was accepted")
