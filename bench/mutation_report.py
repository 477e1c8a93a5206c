"""Kill rate per module and per function from a finished ``mutmut run`` (``make mutate``).

Reads the ``mutants/**/*.py.meta`` files mutmut writes, classifies each mutant by
mutmut's own exit-code table, and prints killed / (killed + survived) per module and
per function, then the survivors by name (``mutmut show NAME`` prints the diff).
"""

from __future__ import annotations

import json
import re
import sys
from collections import Counter, defaultdict
from pathlib import Path

from mutmut.stats import status_by_exit_code


def _split(key: str) -> tuple[str, str]:
    """('planner.friction_cone', 'tangent_basis') from a mutant name."""
    mod, _, rest = key.partition(".x")
    if not rest:  # methods: module.xǁClassǁmethod__mutmut_N
        mod, _, rest = key.rpartition(".xǁ")
    func = re.sub(r"__mutmut_\d+$", "", rest.lstrip("_ǁ")).replace("ǁ", ".")
    return mod, func


def main(root: str = "mutants") -> int:
    """Print the report; the exit code is 0 (a report, not a gate)."""
    by_module: dict[str, Counter[str]] = defaultdict(Counter)
    by_function: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    survivors: list[str] = []
    for meta in sorted(Path(root).rglob("*.py.meta")):
        for key, code in json.loads(meta.read_text())["exit_code_by_key"].items():
            status = status_by_exit_code[code]
            mod, func = _split(key)
            by_module[mod][status] += 1
            by_function[(mod, func)][status] += 1
            if status == "survived":
                survivors.append(key)

    def rate(c: Counter[str]) -> str:
        judged = c["killed"] + c["survived"]
        return f"{c['killed']:4d}/{judged:<4d} {100 * c['killed'] / judged:5.1f}%" if judged else "   -"

    print(f"{'module':40s} killed/judged  rate   (other: no tests, timeouts, unchecked)")
    for mod, c in sorted(by_module.items()):
        other = sum(v for k, v in c.items() if k not in ("killed", "survived"))
        print(f"{mod:40s} {rate(c)}   {other}")
    print("\nper function")
    for (mod, func), c in sorted(by_function.items()):
        print(f"  {mod}.{func:36s} {rate(c)}")
    print(f"\n{len(survivors)} survivors")
    for key in survivors:
        print(f"  {key}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(*sys.argv[1:]))
