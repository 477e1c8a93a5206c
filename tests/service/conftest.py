"""Fixtures for the service tests: an app with small limits and started solver pools."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from tests_service_helpers import make_app

from service.app import shut_down

ROOT = Path(__file__).resolve().parents[2]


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
