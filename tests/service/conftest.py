"""Fixtures for the service tests: an app with small limits and started solver pools."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from service.app import create_app, shut_down, warm_up
from service.settings import Settings

ROOT = Path(__file__).resolve().parents[2]

# Small enough that generated trajectories stay cheap, large enough for the paper at 100 Hz.
TEST_SETTINGS = {"max_samples": 1001, "max_body_bytes": 1_000_000, "solver_time_limit_s": 60.0}


def make_app(**overrides):
    """An app with the test settings and its solver pools started (shut it down after)."""
    app = create_app(Settings(**{**TEST_SETTINGS, **overrides}))
    warm_up(app)
    return app


# Session scope: one app (and its solver pools) per worker for the modules that only send
# it requests; a test that needs other settings or kills workers makes its own (make_app).
@pytest.fixture(scope="session")
def app():
    app = make_app()
    yield app
    shut_down(app)


@pytest.fixture(scope="session")
def client(app):
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


@pytest.fixture(scope="session")
def paper_request() -> dict:
    return json.loads((ROOT / "examples" / "paper.json").read_text())
