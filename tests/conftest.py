"""Suite-wide fixtures and hooks: one live server per worker, tests that run last in
their module, and a hook that acts only under mutmut (``make mutate-controller``).

mutmut 3 switches mutants at call time in children forked from a process that has
already run tests. The controller compiles its CasADi models once and caches them at
module level, and a compiled model never calls back into Python: a child would test the
parent's unmutated model. Under mutmut (``MUTANT_UNDER_TEST`` set) the caches are
dropped before every test of the stats pass and once at the start of each mutant's
child, before any fixture is built; test modules that compiled a model at import time
are imported afresh in each child. See :mod:`bench.mutate_controller`.
"""

from __future__ import annotations

import gc
import inspect
import os
import sys

import pytest

_LAST: list = [None]  # (pid, mutant) the caches were last dropped for


def _drop_compiled_models() -> None:
    """Empty every module-level cache of compiled CasADi models in ``controller``."""
    import casadi as ca

    def compiled(v) -> bool:
        if isinstance(v, tuple | list):
            return any(compiled(x) for x in v)
        return isinstance(v, ca.Function) or type(v).__name__ == "FastFunction"

    for name, mod in list(sys.modules.items()):
        if not name.startswith("controller.") or mod is None:
            continue
        for attr, v in list(vars(mod).items()):
            if hasattr(v, "cache_clear"):  # functools caches
                v.cache_clear()
            elif isinstance(v, dict) and v and attr.startswith("_") and any(
                    compiled(x) for x in v.values()):
                v.clear()
            elif isinstance(v, ca.Function) and attr.startswith("_") and (
                    f"{attr} is None" in inspect.getsource(mod)):
                setattr(mod, attr, None)  # lazily built: `if _X is None: _X = ...`


def _mutant() -> str:
    """The active mutant ('' outside mutmut; MUTMUT_KEEP_COMPILED=1 shows what goes wrong)."""
    if os.environ.get("MUTMUT_KEEP_COMPILED") == "1":
        return ""
    return os.environ.get("MUTANT_UNDER_TEST", "")


def pytest_sessionstart(session) -> None:
    """In a mutant's child, import the test modules afresh (they may hold models)."""
    mutant = _mutant()
    if mutant and mutant not in ("stats", "fail", "list_all_tests", "mutant_generation"):
        _drop_compiled_models()
        _LAST[0] = (os.getpid(), mutant)
        for name in [n for n, m in sys.modules.items()
                     if n.split(".")[-1].startswith("test_")
                     and "tests" in str(getattr(m, "__file__", "") or "")]:
            del sys.modules[name]


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item) -> None:
    mutant = _mutant()
    if not mutant:
        return
    if mutant in ("stats", "fail") or _LAST[0] != (os.getpid(), mutant):
        _drop_compiled_models()
        _LAST[0] = (os.getpid(), mutant)


def pytest_runtest_logreport(report) -> None:
    """Under mutmut, log the test that killed a mutant (``mutants/mutmut-killers.jsonl``).

    With the older tests first and -x, the first failing test tells whether the tests
    that existed before a change already killed the mutant (the "before" verdict).
    """
    mutant = _mutant()
    if report.failed and mutant and mutant not in ("stats", "fail", "list_all_tests"):
        import json

        with open("mutmut-killers.jsonl", "a") as out:
            out.write(json.dumps({"mutant": mutant, "test": report.nodeid}) + "\n")


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", "last_in_module: run after the module's other tests (e.g. one that stops "
        "the module's server), in whatever order the others were collected or shuffled")


@pytest.hookimpl(trylast=True)  # after any plugin that reorders
def pytest_collection_modifyitems(items) -> None:
    """Move the tests marked ``last_in_module`` behind the other tests of their module."""
    last = [i for i in items if i.get_closest_marker("last_in_module")]
    for item in last:
        items.remove(item)
        ends = [k for k, other in enumerate(items)
                if getattr(other, "module", None) is item.module]
        items.insert(ends[-1] + 1 if ends else len(items), item)


def pytest_collection_finish(session) -> None:
    """Move what collection imported (cvxpy, scipy, MuJoCo, ...) out of the cyclic GC's reach.

    The imported modules' objects live for the whole run, and every full collection
    walked them again: ``gc.freeze`` halves the time a worker spends in the GC (about
    1.2 -> 0.6 s of CPU per worker). Tests still allocate and collect as before.
    """
    gc.freeze()


# The modules that use `live_server` carry this xdist group, so they run on one worker
# and share its one server (xdist's --dist loadgroup). `make test` runs this group, and
# the service-server one, in a pytest process beside the workers (tests/run_suite.py).
LIVE_SERVER_GROUP = "live-server"


@pytest.fixture(scope="session")
def live_server():
    """One real ``rolling-contacts serve`` (uvicorn, default settings) on a loopback port.

    Shared by the tests that only talk to a default server over HTTP (service end to end,
    simulation over HTTP, the viewer in headless chromium): none changes its state.
    """
    from tests.live_server import serve

    with serve() as (url, _, _):
        yield url
