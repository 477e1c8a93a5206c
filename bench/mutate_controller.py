"""Mutation testing of the controller's physics modules (``make mutate-controller``).

mutmut reads one configuration, ``[tool.mutmut]`` in pyproject.toml, which holds the
planner's set (``make mutate``). This wrapper runs mutmut with that table overlaid by
``[tool.mutmut.controller]`` (the controller's modules and its fast test selection), so
the two sets live side by side in one file::

    python -m bench.mutate_controller                 # fresh run, then the report
    python -m bench.mutate_controller --keep          # resume the run in mutants/
    python -m bench.mutate_controller --keep --rerun  # re-run the survivors (new tests)
    python -m bench.mutate_controller show NAME       # any mutmut command, same config
    python -m bench.mutate_controller report          # the report of the last run
    python -m bench.mutate_controller hand NAME TESTS # apply NAME to a scratch copy, run TESTS

Which mutants. ``physics_functions`` lists the functions that hold physics formulas
(the rest of these modules is event bookkeeping, labels, input checks and cache glue),
and ``sample_every = K`` runs the mutants whose name hashes (CRC-32) to 0 modulo K: a
fixed, reproducible sample of every K-th physics mutant, the same before and after, so
that a run fits in 10-30 minutes on one shared core. ``sample_every = 1`` runs them all.

Before and after. The tests listed in ``new_tests`` run last in every mutant's child
(which stops at the first failure), and tests/conftest.py logs that first failure, so one
run gives both kill rates: a mutant first failed by a new test survived the older tests.
``mutants/before.json`` (exit codes of a run without the new tests), when present, takes
precedence. ``MUTMUT_KEEP_COMPILED=1`` switches the conftest hook below off, to show the
false survivors it prevents.

Compiled CasADi models and mutmut. mutmut 3 runs every mutant in a child forked from
its main process and switches mutants at *call* time through trampolines. The
controller compiles its models once (``controller.plant.full_model``,
``controller.task_space.compiled``, ...) and caches them at module level; a model
compiled before the fork holds the unmutated graph, and calls into it never reach a
trampoline. ``tests/conftest.py`` therefore drops those caches under mutmut (the
``MUTANT_UNDER_TEST`` variable): before every test during mutmut's stats pass (so each
test is credited with the functions its own model build calls), and once at the start
of each mutant's child (so the child compiles the mutant). It also re-imports test
modules that build models at import time.

One more step, here: mutmut credits a function to a test only if the trampoline was hit
during that test, and a module-scoped fixture (a shared simulation) runs inside the
first test that uses it. After mutmut's stats pass this wrapper therefore widens every
function's tests to all the selected tests of the same files. Running more tests for a
mutant can only find more real failures, never a false kill.
"""

from __future__ import annotations

import fnmatch
import json
import re
import shutil
import sys
import tomllib
import zlib
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

SECTION = "controller"
#: Mutants whose first verdict is known (re-run with --rerun): their new tests go first.
RERUN: set[str] = set()


def merged_config(path: Path = Path("pyproject.toml")) -> dict[str, Any]:
    """``[tool.mutmut]`` overlaid by ``[tool.mutmut.controller]``."""
    table = dict(tomllib.loads(path.read_text("utf-8"))["tool"]["mutmut"])
    overlay = table.pop(SECTION)
    table.update(overlay)
    return table


def selected(name: str, table: dict[str, Any]) -> bool:
    """Whether a mutant is in the run: a physics function's, and in the fixed sample."""
    pats = [f"controller.{p}__mutmut_*" for p in table.get("physics_functions", ["*"])]
    every = int(table.get("sample_every", 1))
    return (any(fnmatch.fnmatchcase(name, p) for p in pats)
            and zlib.crc32(name.encode()) % every == 0)


def _filter_mutants(rerun: bool) -> None:
    """Run only the selected mutants; with ``rerun``, the selected survivors again too."""
    import mutmut.__main__ as mm

    table = merged_config()
    original = mm.collect_source_file_mutation_data

    def collect(*, mutant_names):
        mutants, by_path = original(mutant_names=mutant_names)
        keep = []
        for m, key, result in mutants:
            if not selected(key, table):
                continue
            if rerun and result in (0, 33):  # survived, or no test covered it
                m.exit_code_by_key[key] = None
                result = None
                RERUN.add(key)
            keep.append((m, key, result))
        return keep, by_path

    mm.collect_source_file_mutation_data = collect
    if rerun:
        # Tests were only *added* since the run: every kill still stands, and mutmut's
        # incremental stats map the new tests. So a longer test selection must not reset
        # all results (as mutmut does for any change of the selection).
        from mutmut.configuration import config
        from mutmut.state import state

        invalidate = mm._apply_config_change_invalidation

        def keep_kills(*args, **kwargs):
            old = state().old_config_fingerprint
            if old:
                old["test_selection"] = config().config_fingerprint()["test_selection"]
            return invalidate(*args, **kwargs)

        mm._apply_config_change_invalidation = keep_kills


def _before_verdicts(root: Path, table: dict[str, Any], after: dict[str, str]) -> dict[str, str]:
    """Each mutant's verdict under the tests that existed before ``new_tests`` were added.

    From ``before.json`` (the exit codes of a run without them, if one was stopped and
    snapshotted there) or else from the logged first failing test: tests run older first,
    so a mutant whose first failure is in a new file survived the older tests.
    """
    from mutmut.stats import status_by_exit_code

    new = tuple(table.get("new_tests", []))
    snap_path = root / "before.json"
    snap = json.loads(snap_path.read_text()) if snap_path.exists() else {}
    killers: dict[str, str] = {}
    log = root / "mutmut-killers.jsonl"
    for line in log.read_text().splitlines() if log.exists() else []:
        rec = json.loads(line)
        killers.setdefault(rec["mutant"], rec["test"])
    stats = json.loads((root / "mutmut-stats.json").read_text())["tests_by_mangled_function_name"]
    out = {}
    for key, status in after.items():
        if snap.get(key) is not None:
            out[key] = status_by_exit_code[snap[key]]
            continue
        covering = stats.get(re.sub(r"__mutmut_\d+$", "", key), [])
        old = [t for t in covering if not t.split("::")[0].endswith(new)]
        if not old:
            out[key] = "no tests"
        elif status == "killed" and key in killers:
            out[key] = "survived" if killers[key].split("::")[0].endswith(new) else "killed"
        elif status == "killed":  # killed without a logged failure (crash, timeout)
            out[key] = "killed"
        else:
            out[key] = status
    return out


def report(root_dir: str = "mutants") -> int:
    """Kill rate per module and per function, before and after ``new_tests``; survivors."""
    from mutmut.stats import status_by_exit_code

    root = Path(root_dir)
    table = merged_config()
    after: dict[str, str] = {}
    for meta in sorted(root.rglob("*.py.meta")):
        for key, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            if selected(key, table):
                after[key] = status_by_exit_code[code]
    before = _before_verdicts(root, table, after)

    def module_function(key: str) -> tuple[str, str]:
        mod, _, rest = key.partition(".x")
        return mod, re.sub(r"__mutmut_\d+$", "", rest.lstrip("_ǁ")).replace("ǁ", ".")

    def rate(c: Counter[str]) -> str:
        judged = c["killed"] + c["survived"]
        if not judged:
            return f"{'-':>17s}"
        return f"{c['killed']:4d}/{judged:<4d} {100 * c['killed'] / judged:5.1f}%"

    every = table.get('sample_every', 1)
    print(f"sample: 1 in {every} of the physics functions' mutants (CRC-32 % {every} == 0); "
          f"before = without {', '.join(table.get('new_tests', [])) or '(nothing)'}")
    print(f"{'module':26s} {'before':>17s} {'no tests':>8s}   {'after':>17s} {'no tests':>8s}"
          "  not run")
    groups: dict[str, tuple[Counter[str], Counter[str]]] = defaultdict(
        lambda: (Counter(), Counter()))
    funcs: dict[str, tuple[Counter[str], Counter[str]]] = defaultdict(
        lambda: (Counter(), Counter()))
    for key, status in after.items():
        mod, func = module_function(key)
        for g in (groups[mod], groups["all"], funcs[f"{mod}.{func}"]):
            g[0][before[key]] += 1
            g[1][status] += 1
    for mod in sorted(groups, key=lambda m: (m == "all", m)):
        b, a = groups[mod]
        print(f"{mod:26s} {rate(b)} {b['no tests']:8d}   {rate(a)} {a['no tests']:8d}"
              f"  {a['not checked']:7d}")
    print("\nper function (before -> after)")
    for name, (b, a) in sorted(funcs.items()):
        print(f"  {name:52s} {rate(b)} -> {rate(a)}")
    survivors = [k for k, v in after.items() if v == "survived"]
    print(f"\n{len(survivors)} survivors after")
    for key in survivors:
        print(f"  {key}")
    return 0


def hand(name: str, *pytest_args: str) -> int:
    """Apply one mutant by hand to a scratch copy of the sources and run pytest there.

    The check of a verdict without mutmut (no trampolines, no fork, no cached models):
    exit 0 means every test passed (the mutant survives them), 1 that one failed.
    """
    import subprocess
    import tempfile

    from mutmut.__main__ import find_mutant, get_diff_for_mutant

    _install_config()
    diff = get_diff_for_mutant(name, path=find_mutant(name).path).splitlines()
    path = diff[0].split()[1]
    old = "".join(line[1:] + "\n" for line in diff[3:] if line.startswith("-"))
    new = "".join(line[1:] + "\n" for line in diff[3:] if line.startswith("+"))
    with tempfile.TemporaryDirectory() as tmp:
        for d in ("controller", "planner", "service", "examples", "tests"):
            shutil.copytree(d, Path(tmp) / d, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy("pyproject.toml", tmp)
        src = (Path(tmp) / path).read_text()
        if src.count(old) != 1:
            raise SystemExit(f"{name}: the mutated lines are not unique in {path}")
        (Path(tmp) / path).write_text(src.replace(old, new))
        print(f"{name} applied to {path}:\n{new}", flush=True)
        rc = subprocess.call([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:randomly",
                              "-p", "no:cacheprovider", *pytest_args], cwd=tmp)
    print("survived these tests" if rc == 0 else "killed" if rc == 1 else f"pytest exit {rc}")
    return rc


def _install_config() -> None:
    """Make mutmut read the merged table instead of pyproject's [tool.mutmut]."""
    import mutmut.configuration as conf

    table = merged_config()

    def reader():
        return lambda key, default: table.get(key, default)

    conf._config_reader = reader
    conf.reset_config()


def _widen_to_files() -> None:
    """Credit each covered function to every selected test of the files that cover it."""
    import mutmut.__main__ as mm
    from mutmut.state import state
    from mutmut.stats import save_stats

    original = mm.collect_or_load_stats

    def collect_then_widen(*args, **kwargs):
        original(*args, **kwargs)
        st = state()
        by_file: dict[str, set[str]] = {}
        for test in st.duration_by_test:
            by_file.setdefault(test.split("::")[0], set()).add(test)
        for name, tests in st.tests_by_mangled_function_name.items():
            files = {t.split("::")[0] for t in tests}
            st.tests_by_mangled_function_name[name] = set(tests).union(
                *(by_file.get(f, set()) for f in files))
        save_stats()

    mm.collect_or_load_stats = collect_then_widen


def _cheap_tests_first() -> None:
    """Give each mutant's child its tests in ``test_order`` (file rank, then duration).

    The child stops at the first failure (-x), so model checks go before the files that
    run closed-loop simulations. The files in ``new_tests`` (tests added since the
    "before" run) go last, so the first failing test, which tests/conftest.py logs, says
    whether the older tests alone kill the mutant; for mutants re-run with --rerun (whose
    older verdict is known) they go first.
    """
    from mutmut.state import state
    from mutmut.workers import isolation

    table = merged_config()
    order, new = table.get("test_order", []), table.get("new_tests", [])

    def key(test: str, new_first: bool) -> tuple[int, int, float]:
        path = test.split("::")[0]
        rank = next((i for i, f in enumerate(order) if path.endswith(f)), len(order))
        is_new = any(path.endswith(f) for f in new)
        return (not is_new) if new_first else is_new, rank, state().duration_by_test.get(test, 0.0)

    for cls in (isolation.ForkRunner, isolation.ForkServerRunner):
        original = cls.submit

        def submit(self, mutant_name, tests, *args, _original=original, **kwargs):
            # mutmut's forked child sorts its tests by state().duration_by_test: hand it
            # ranks in our order instead (the parent gets the real durations back)
            tests = sorted(tests, key=lambda t: key(t, mutant_name in RERUN))
            durations = state().duration_by_test
            saved = {t: durations[t] for t in tests if t in durations}
            durations.update({t: float(i) for i, t in enumerate(tests)})
            try:
                return _original(self, mutant_name, tests, *args, **kwargs)
            finally:
                durations.update(saved)

        cls.submit = submit


def main(argv: list[str]) -> int:
    """Run mutmut (default: a fresh ``run --max-children 1``) and print the report."""
    if argv[:1] == ["report"]:
        return report(*argv[1:])
    if argv[:1] == ["hand"]:
        return hand(*argv[1:])
    keep, rerun = "--keep" in argv, "--rerun" in argv
    argv = [a for a in argv if a not in ("--keep", "--rerun")]
    if not argv:
        argv = ["run", "--max-children", "1"]
    if argv[0] == "run" and not keep:
        shutil.rmtree("mutants", ignore_errors=True)
    _install_config()
    _widen_to_files()
    _filter_mutants(rerun)
    _cheap_tests_first()
    import mutmut.__main__ as mm

    try:
        mm.cli.main(argv, standalone_mode=False)
    except SystemExit as exc:
        if exc.code:
            return int(exc.code)
    if argv[0] == "run":
        report()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
