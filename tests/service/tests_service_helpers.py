"""Helpers of the service tests (imported as a plain module, like tests/controller's)."""

from __future__ import annotations

from service.app import create_app, warm_up
from service.settings import Settings

CONTRACT_SEED = 19920101
CONTRACT_EXAMPLES = 300
# Trajectories of more than 60 samples get 413, so a comparison on all 16 backends stays < 1 s.
CONTRACT_SETTINGS = {"max_samples": 60, "max_body_bytes": 200_000, "solver_time_limit_s": 30.0}


def make_contract_app():
    app = create_app(Settings(**CONTRACT_SETTINGS))
    warm_up(app)
    return app
