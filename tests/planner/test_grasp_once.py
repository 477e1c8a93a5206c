"""Each formula of the grasp physics is written once, in planner/grasp.py (issue 7).

A search of planner/ and controller/ for the shape of each formula finds it in
planner.grasp only; every other module calls it. ``planner/allocation.py`` (the
one-instant API) is being split under issue 8 and still computes Eqs. (18)-(19)
for its single result; it is listed here, not hidden, until it calls planner.grasp.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOT_YET = {"planner/allocation.py"}  # see the module docstring

FORMULAS = {
    "e12 = (P2 - P1) / |P2 - P1|": r"/\s*np\.linalg\.norm\((\w+\s*-\s*\w+|d)\b[^)]*\)",
    "Eq. (18) f_I = (f1 - f2).e12":
        r"\(\s*(np\.asarray\()?(f1|forces\[0\])\)?\s*-\s*(np\.asarray\()?(f2|forces\[1\])\b",
    "Eq. (19) f_cc = min(e12.f1, -e12.f2)": r"\bmin(imum)?\(.*(e12|_dot\(f1|a1, a2)",
    "friction angle atan2(n x f, n.f)": r"arctan2\((cross|_cross|self\.tangential|ft)",
    "Eq. (17) force closure": r"arccos\(.*(e12|_dot\(e,)",
    "Eq. (29) f_r = m (r'' - g) - w_f": r"mass\s*\*\s*\(.*-\s*(g|np\.asarray\(gravity\))\)",
    "Eq. (38) f_cc + |s|/2 + s/2": r"0\.5\s*\*\s*(np\.)?abs\(s\)",
}


def _sources():
    for pkg in ("planner", "controller"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = f.relative_to(ROOT).as_posix()
            if rel not in NOT_YET:
                yield rel, f.read_text()


@pytest.mark.parametrize("name", list(FORMULAS))
def test_grasp_formula_is_written_once_in_planner_grasp(name):
    pattern = re.compile(FORMULAS[name])
    hits = []
    for rel, text in _sources():
        for i, line in enumerate(text.splitlines(), 1):
            code = line.split("#")[0]
            if pattern.search(code) and not code.lstrip().startswith(('"', "'")):
                hits.append(f"{rel}:{i}: {line.strip()}")
    files = {h.split(":")[0] for h in hits}
    assert files == {"planner/grasp.py"}, "\n".join(hits)
