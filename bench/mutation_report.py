"""Kill rate per module and per function from a finished ``mutmut run`` (``make mutate``).

Reads the ``mutants/**/*.py.meta`` files mutmut writes, classifies each mutant by
mutmut's own exit-code table, and prints killed / (killed + survived) per module and
per function, then the survivors by name with the line each one changes (``mutmut show
NAME`` prints the whole diff). A survivor whose change touches string literals only is
marked ``[string]``: a message, a label or an option name, never a formula (each still
needs a look: a misspelt option name can change what a solver does).

``python -m bench.mutation_report [ROOT] [--before OTHER_ROOT] [--sample [MODULE=]K ...]``:
with ``--before``, the per-module table has a column for the other run (e.g. a copy of
``mutants/`` from before new tests were added), side by side. ``--sample K`` (or
``--sample planner.reach=3`` for one module) counts only the mutants whose name hashes
(CRC-32) to 0 modulo K: the fixed sample a time-boxed run was given as mutant names
(``mutmut run NAME ...``), so that the mutants outside it do not count as unchecked.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import json
import re
import zlib
from collections import Counter, defaultdict
from pathlib import Path

from mutmut.stats import status_by_exit_code


def _split(key: str) -> tuple[str, str]:
    """('planner.friction_cone', 'tangent_basis') from a mutant name."""
    mod, _, rest = key.partition(".x")
    if not rest:  # methods: module.xǁClassǁmethod__mutmut_N
        mod, _, rest = key.rpartition(".xǁ")
    rest = rest.removeprefix("_").lstrip("ǁ")  # x_name keeps its own "_"; xǁClassǁmethod
    func = re.sub(r"__mutmut_\d+$", "", rest).replace("ǁ", ".")
    return mod, func


def _functions(source: Path) -> dict[str, str]:
    """Source text of every mutant and original function in a mutated file, by name."""
    text = source.read_text()
    lines = text.splitlines()
    return {node.name: "\n".join(lines[node.lineno - 1:node.end_lineno])
            for node in ast.walk(ast.parse(text))
            if isinstance(node, ast.FunctionDef) and "__mutmut_" in node.name}


def _change(funcs: dict[str, str], key: str) -> tuple[str, bool]:
    """The changed lines of a mutant (one string) and whether only string literals differ."""
    name = key.rsplit(".", 1)[-1]
    orig = re.sub(r"__mutmut_\d+$", "__mutmut_orig", name)
    if name not in funcs or orig not in funcs:
        return "?", False
    a, b = funcs[orig].splitlines(), funcs[name].replace(name, orig).splitlines()
    diff = [line for line in difflib.unified_diff(a, b, lineterm="", n=0)
            if line[:1] in "+-" and not line.startswith(("---", "+++"))]

    def strip(lines: list[str]) -> str:  # the code with every string literal blanked
        return re.sub(r"(f?)(\"[^\"]*\"|'[^']*')", "S", "\n".join(lines))

    label = strip([d[1:] for d in diff if d[0] == "-"]) == strip([d[1:] for d in diff if d[0] == "+"])
    return " | ".join(d.strip() for d in diff)[:240], label


def _in_sample(key: str, mod: str, sample: dict[str, int]) -> bool:
    """Whether a mutant is in the module's CRC-32 sample (``sample``: module or "" -> K)."""
    every = sample.get(mod, sample.get("", 1))
    return zlib.crc32(key.encode()) % every == 0


def collect(root: str, sample: dict[str, int] | None = None
            ) -> tuple[dict[str, Counter[str]], dict[tuple[str, str], Counter[str]],
                       list[tuple[str, str, bool]]]:
    """Counts per module and per function, and the survivors (name, change, label-only)."""
    by_module: dict[str, Counter[str]] = defaultdict(Counter)
    by_function: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    survivors: list[tuple[str, str, bool]] = []
    for meta in sorted(Path(root).rglob("*.py.meta")):
        funcs: dict[str, str] | None = None
        for key, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            mod, func = _split(key)
            if sample and not _in_sample(key, mod, sample):
                continue
            status = status_by_exit_code[code]
            by_module[mod][status] += 1
            by_function[(mod, func)][status] += 1
            if status == "survived":
                funcs = funcs if funcs is not None else _functions(meta.with_suffix(""))
                survivors.append((key, *_change(funcs, key)))
    return by_module, by_function, survivors


def rate(c: Counter[str]) -> str:
    """killed/judged and the kill rate, judged = killed + survived."""
    judged = c["killed"] + c["survived"]
    return f"{c['killed']:4d}/{judged:<4d} {100 * c['killed'] / judged:5.1f}%" if judged else "   -"


def main(argv: list[str] | None = None) -> int:
    """Print the report; the exit code is 0 (a report, not a gate)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default="mutants")
    parser.add_argument("--before", help="another run's mutants/ directory, shown side by side")
    parser.add_argument("--sample", action="append", default=[], metavar="[MODULE=]K",
                        help="count only the CRC-32 sample 1/K (of one module, or of all)")
    args = parser.parse_args(argv)
    sample = {}
    for item in args.sample:
        mod, _, k = item.rpartition("=")
        sample[mod] = int(k)
    by_module, by_function, survivors = collect(args.root, sample)
    before = collect(args.before, sample)[0] if args.before else None

    head = f"{'module':34s} " + (f"{'before':18s} " if before else "") + "killed/judged  rate"
    print(head + "   (other: no tests, timeouts, unchecked)")
    for mod, c in sorted(by_module.items()):
        other = sum(v for k, v in c.items() if k not in ("killed", "survived"))
        prev = f"{rate(before.get(mod, Counter())):18s} " if before is not None else ""
        print(f"{mod:34s} {prev}{rate(c)}   {other}")
    print("\nper function")
    for (mod, func), c in sorted(by_function.items()):
        print(f"  {mod}.{func:36s} {rate(c)}")
    strings = sum(1 for *_, only in survivors if only)
    print(f"\n{len(survivors)} survivors ({strings} change string literals only: [string])")
    for key, change, only in survivors:
        print(f"  {key}{' [string]' if only else ''}: {change}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
