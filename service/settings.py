"""Service settings, read from ``ROLLING_CONTACTS_*`` environment variables (pydantic-settings).

| variable | default | meaning |
|---|---|---|
| ``ROLLING_CONTACTS_HOST`` | ``127.0.0.1`` | interface ``rolling-contacts serve`` binds |
| ``ROLLING_CONTACTS_PORT`` | ``8000`` | its TCP port |
| ``ROLLING_CONTACTS_WORKERS`` | ``1`` | uvicorn worker processes |
| ``ROLLING_CONTACTS_MAX_BODY_BYTES`` | ``8388608`` (8 MiB) | larger request bodies get 413 |
| ``ROLLING_CONTACTS_MAX_SAMPLES`` | ``50001`` | longer trajectories get 413 (the paper's is 8001) |
| ``ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S`` | ``60`` | wall-clock limit of one solve [s]; over it, 504 |
| ``ROLLING_CONTACTS_MAX_CONCURRENT_SOLVES`` | ``4`` | solves running at once per worker; the rest wait |
"""

from __future__ import annotations

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Limits and run options of the HTTP service (see the module docstring for the table)."""

    model_config = SettingsConfigDict(env_prefix="ROLLING_CONTACTS_", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface to bind.")
    port: int = Field(8000, ge=0, le=65535, description="TCP port to bind.")
    workers: int = Field(1, ge=1, description="uvicorn worker processes.")
    max_body_bytes: int = Field(8 * 1024 * 1024, gt=0, description="Largest request body [bytes].")
    max_samples: int = Field(
        50_001, ge=6, description="Most trajectory samples in one plan (8 s at 1 kHz is 8001)."
    )
    solver_time_limit_s: float = Field(
        60.0, gt=0, description="Wall-clock limit of one plan, allocation or comparison [s]."
    )
    max_concurrent_solves: int = Field(
        4, ge=1, description="Solves running at once in one worker process; others queue."
    )
