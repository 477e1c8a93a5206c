"""Each formula of the grasp physics is written once, in planner/grasp.py (issue 7).

A search of planner/ and controller/ for the shape of each formula finds it in
planner.grasp only; every other module calls it. Strings and comments are not
searched (docstrings and figure captions may quote a formula).
"""

from __future__ import annotations

import functools
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOT_YET: set[str] = set()  # modules allowed to keep a copy, with the reason: none
# one worker tokenizes the sources (_sources, cached), not each of the two
pytestmark = pytest.mark.xdist_group("planner-grasp-once")

FORMULAS = {
    "e12 = (P2 - P1) / |P2 - P1|": r"/\s*np\.linalg\.norm\((\w+\s*-\s*\w+|d)\b[^)]*\)",
    "Eq. (18) f_I = (f1 - f2).e12":
        r"\(\s*(np\.asarray\()?(f1|forces\[0\])\)?\s*-\s*(np\.asarray\()?(f2|forces\[1\])\b",
    "Eq. (19) f_cc = min(e12.f1, -e12.f2)": r"\bmin(imum)?\(.*(e12|_dot\(f1|a1, a2)",
    "friction angle atan2(n x f, n.f)": r"arctan2\((cross|_cross|self\.tangential|ft|np\.linalg)",
    "Eq. (17) force closure": r"arccos\(.*(e12|_dot\(e,)",
    "Eq. (29) f_r = m (r'' - g) - w_f": r"mass\s*\*\s*\(.*-\s*(g|np\.asarray\(gravity\))\)",
    "Eq. (38) f_cc + |s|/2 + s/2": r"0\.5\s*\*\s*(np\.)?abs\(s\)",
}


def _code_only(text: str) -> str:
    """The source with strings (docstrings included) and comments blanked, lines kept."""
    lines = text.splitlines()
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type in (tokenize.STRING, tokenize.COMMENT):
            (r0, c0), (r1, c1) = tok.start, tok.end
            for r in range(r0, r1 + 1):
                line = lines[r - 1]
                a = c0 if r == r0 else 0
                b = c1 if r == r1 else len(line)
                lines[r - 1] = line[:a] + " " * (b - a) + line[b:]
    return "\n".join(lines)


@functools.cache
def _sources() -> tuple[tuple[str, str], ...]:
    """(path, code without strings and comments) of every module, tokenized once."""
    return tuple((f.relative_to(ROOT).as_posix(), _code_only(f.read_text()))
                 for pkg in ("planner", "controller")
                 for f in sorted((ROOT / pkg).rglob("*.py"))
                 if f.relative_to(ROOT).as_posix() not in NOT_YET)


@pytest.mark.parametrize("name", list(FORMULAS))
def test_grasp_formula_is_written_once_in_planner_grasp(name):
    pattern = re.compile(FORMULAS[name])
    hits = []
    for rel, text in _sources():
        for i, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{rel}:{i}: {line.strip()}")
    files = {h.split(":")[0] for h in hits}
    assert files == {"planner/grasp.py"}, "\n".join(hits)
