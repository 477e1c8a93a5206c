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

Which mutants. ``physics_functions`` lists the functions that hold physics formulas
(the rest of these modules is event bookkeeping, labels, input checks and cache glue),
and ``sample_every = K`` runs the mutants whose name hashes (CRC-32) to 0 modulo K: a
fixed, reproducible sample of every K-th physics mutant, the same before and after, so
that a run fits in about half an hour on one shared core. ``sample_every = 1`` runs
them all.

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
            keep.append((m, key, result))
        return keep, by_path

    mm.collect_source_file_mutation_data = collect


def report(root: str = "mutants") -> int:
    """Kill rate per module and per function over the selected mutants, and the survivors."""
    from mutmut.stats import status_by_exit_code

    table = merged_config()
    by_module: dict[str, Counter[str]] = defaultdict(Counter)
    by_function: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    survivors = []
    for meta in sorted(Path(root).rglob("*.py.meta")):
        for key, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            if not selected(key, table):
                continue
            status = status_by_exit_code[code]
            mod, _, rest = key.partition(".x")
            func = re.sub(r"__mutmut_\d+$", "", rest.lstrip("_ǁ")).replace("ǁ", ".")
            by_module[mod][status] += 1
            by_function[(mod, func)][status] += 1
            if status == "survived":
                survivors.append(key)

    def rate(c: Counter[str]) -> str:
        judged = c["killed"] + c["survived"]
        if not judged:
            return "     -           "
        return f"{c['killed']:4d}/{judged:<4d} {100 * c['killed'] / judged:5.1f}%"

    print(f"sample: every {table.get('sample_every', 1)}th mutant of the physics functions")
    print(f"{'module':28s} killed/judged  rate   no tests  other")
    total: Counter[str] = Counter()
    for mod, c in sorted(by_module.items()):
        total += c
        other = sum(v for k, v in c.items() if k not in ("killed", "survived", "no tests"))
        print(f"{mod:28s} {rate(c)}   {c['no tests']:5d}  {other:5d}")
    print(f"{'all':28s} {rate(total)}   {total['no tests']:5d}")
    print("\nper function")
    for (mod, func), c in sorted(by_function.items()):
        print(f"  {mod}.{func:40s} {rate(c)}   {c['no tests']}")
    print(f"\n{len(survivors)} survivors")
    for key in survivors:
        print(f"  {key}")
    return 0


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


def main(argv: list[str]) -> int:
    """Run mutmut (default: a fresh ``run --max-children 1``) and print the report."""
    if argv[:1] == ["report"]:
        return report(*argv[1:])
    keep, rerun = "--keep" in argv, "--rerun" in argv
    argv = [a for a in argv if a not in ("--keep", "--rerun")]
    if not argv:
        argv = ["run", "--max-children", "1"]
    if argv[0] == "run" and not keep:
        shutil.rmtree("mutants", ignore_errors=True)
    _install_config()
    _widen_to_files()
    _filter_mutants(rerun)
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
