"""docs/equations.md stays true: every function it names imports, every test it names exists."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "equations.md").read_text()
TEST_SOURCES = "".join(p.read_text() for p in (ROOT / "tests").rglob("test_*.py"))


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):  # the longest importable module prefix, then attributes
        try:
            obj: object = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for name in parts[k:]:
            obj = getattr(obj, name)
        return obj
    raise ImportError(dotted)


FUNCTIONS = sorted(set(re.findall(r"`((?:planner|controller)\.[A-Za-z_][A-Za-z0-9_.]*)`", DOC)))
TESTS = sorted(set(re.findall(r"\b(test_[a-z0-9_]+)\b(?!\.py)", DOC)))


def test_the_map_names_functions_and_tests():
    assert len(FUNCTIONS) > 20 and len(TESTS) > 30


@pytest.mark.parametrize("dotted", FUNCTIONS)
def test_named_function_exists(dotted):
    assert callable(_resolve(dotted)) or _resolve(dotted) is not None


@pytest.mark.parametrize("name", TESTS)
def test_named_test_exists(name):
    assert f"def {name}(" in TEST_SOURCES, f"docs/equations.md names {name}, which no test defines"
