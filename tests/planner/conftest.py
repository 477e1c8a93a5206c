import copy
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def paper_request() -> dict:
    return json.loads((ROOT / "examples" / "paper.json").read_text())


@pytest.fixture
def short_request(paper_request) -> dict:
    """The paper's request cut to 0.5 s at 100 Hz (51 samples): enough for per-sample backends."""
    req = copy.deepcopy(paper_request)
    req["trajectory"]["duration"] = 0.5
    req["trajectory"]["rate"] = 100.0
    return req


@pytest.fixture(scope="session")
def paper_plan(paper_request):
    import planner

    return planner.plan(paper_request)
