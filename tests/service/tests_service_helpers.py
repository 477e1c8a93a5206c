"""Helpers of the service tests (imported as a plain module, like tests/controller's)."""

from __future__ import annotations

import os

from service.app import create_app, warm_up
from service.settings import Settings

# Small enough that generated trajectories stay cheap, large enough for the paper at 100 Hz.
TEST_SETTINGS = {"max_samples": 1001, "max_body_bytes": 1_000_000, "solver_time_limit_s": 60.0}


def make_app(**overrides):
    """An app with the test settings and its solver pools started (shut it down after)."""
    app = create_app(Settings(**{**TEST_SETTINGS, **overrides}))
    warm_up(app)
    return app


# Three seeds; the suite runs few examples per operation and seed, `make contract` 200
# (CONTRACT_EXAMPLES=200).
CONTRACT_SEEDS = (1, 2, 3)
CONTRACT_EXAMPLES = int(os.environ.get("CONTRACT_EXAMPLES", "10"))
CONTRACT_FULL = CONTRACT_EXAMPLES >= 200
# Trajectories of more than 60 samples get 413, so a comparison on all 16 backends stays < 1 s.
CONTRACT_SETTINGS = {"max_samples": 60, "max_body_bytes": 200_000, "solver_time_limit_s": 30.0,
                     "max_cost": 10e6, "small_queue": 64}


def make_contract_app(start: bool = True):
    """An app with the contract settings, its solver pools started unless ``start`` is False."""
    app = create_app(Settings(**CONTRACT_SETTINGS))
    if start:
        warm_up(app)
    return app


# ----------------------------------------------------------------------------- a real server

from tests.live_server import BIN, free_port, serve  # noqa: F401 - shared with other suites
