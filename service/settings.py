"""Service settings, read from ``ROLLING_CONTACTS_*`` environment variables (pydantic-settings).

| variable | default | meaning |
|---|---|---|
| ``ROLLING_CONTACTS_HOST`` | ``127.0.0.1`` | interface ``rolling-contacts serve`` binds |
| ``ROLLING_CONTACTS_PORT`` | ``8000`` | its TCP port |
| ``ROLLING_CONTACTS_WORKERS`` | ``1`` | uvicorn worker processes (each has its own solver pools) |
| ``ROLLING_CONTACTS_MAX_BODY_BYTES`` | ``8388608`` (8 MiB) | larger request bodies get 413 |
| ``ROLLING_CONTACTS_MAX_SAMPLES`` | ``50001`` | longer trajectories get 413 (the paper's is 8001) |
| ``ROLLING_CONTACTS_MAX_CONTACTS`` | ``64`` | allocations with more contacts get 413 |
| ``ROLLING_CONTACTS_MAX_COMPARISON_BACKENDS`` | ``16`` | comparisons with more backends get 413 |
| ``ROLLING_CONTACTS_MAX_COST`` | ``40000000`` | estimated work [us] (samples x backend cost) over it gets 413 |
| ``ROLLING_CONTACTS_SMALL_COST`` | ``2000000`` | estimated work [us] up to which a request is "small" |
| ``ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S`` | ``60`` | limit of one request (queue + solve) [s]; over it 504 and the worker is killed |
| ``ROLLING_CONTACTS_SMALL_WORKERS`` | ``1`` | solver processes for small requests |
| ``ROLLING_CONTACTS_LARGE_WORKERS`` | ``1`` | solver processes for large requests |
| ``ROLLING_CONTACTS_SMALL_QUEUE`` | ``32`` | small requests waiting at most; beyond, 503 + Retry-After |
| ``ROLLING_CONTACTS_LARGE_QUEUE`` | ``2`` | large requests waiting at most; beyond, 503 + Retry-After |
| ``ROLLING_CONTACTS_WORKER_MEMORY_BYTES`` | ``4294967296`` (4 GiB) | address-space limit of each solver process (0: none) |
| ``ROLLING_CONTACTS_STREAM_PART_BYTES`` | ``524288`` (512 KiB) | a large plan is sent in parts of at least this while it is encoded (chunked); 0: whole, with ``Content-Length`` |
| ``ROLLING_CONTACTS_HEADER_TIMEOUT_S`` | ``10`` | request line and headers must arrive within this [s], else 408 |
| ``ROLLING_CONTACTS_BODY_TIMEOUT_S`` | ``30`` | the body must arrive within this after the headers [s], else 408 |
| ``ROLLING_CONTACTS_MAX_HEADER_BYTES`` | ``16384`` | request line + headers larger than this get 431 |
| ``ROLLING_CONTACTS_KEEP_ALIVE_S`` | ``5`` | idle keep-alive connections are closed after this [s] |
| ``ROLLING_CONTACTS_MAX_CONNECTIONS`` | ``256`` | connections + requests at once per worker; beyond, 503 |
| ``ROLLING_CONTACTS_SHUTDOWN_TIMEOUT_S`` | ``10`` | on SIGTERM, wait this long for requests in flight [s] |
"""

from __future__ import annotations

from functools import lru_cache

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Limits and run options of the HTTP service (see the module docstring for the table)."""

    model_config = SettingsConfigDict(env_prefix="ROLLING_CONTACTS_", extra="ignore")

    host: str = Field(default="127.0.0.1", description="Interface to bind.")
    port: int = Field(default=8000, ge=0, le=65535, description="TCP port to bind.")
    workers: int = Field(default=1, ge=1, description="uvicorn worker processes.")
    max_body_bytes: int = Field(default=8 * 1024 * 1024, gt=0, description="Largest request body [bytes].")
    max_samples: int = Field(
        default=50_001, ge=6, description="Most trajectory samples in one plan (8 s at 1 kHz is 8001)."
    )
    max_contacts: int = Field(default=64, ge=2, le=100_000, description="Most contacts in one allocation.")
    max_comparison_backends: int = Field(
        default=16, ge=1, le=64, description="Most backends in one comparison."
    )
    max_cost: float = Field(
        default=40e6, gt=0, description="Most estimated work of one request [us]: samples x backend cost."
    )
    small_cost: float = Field(
        default=2e6, gt=0, description="Requests estimated at most this [us] run in the small pool."
    )
    solver_time_limit_s: float = Field(
        default=60.0, gt=0, description="Limit of one plan, allocation or comparison, queue included [s]."
    )
    small_workers: int = Field(default=1, ge=1, description="Solver processes for small requests.")
    large_workers: int = Field(default=1, ge=1, description="Solver processes for large requests.")
    small_queue: int = Field(default=32, ge=0, description="Small requests that may wait for a process.")
    large_queue: int = Field(default=2, ge=0, description="Large requests that may wait for a process.")
    worker_memory_bytes: int = Field(
        default=4 * 1024**3, ge=0, description="Address-space limit of a solver process (0: none)."
    )
    stream_part_bytes: int = Field(
        default=512 * 1024, ge=0,
        description="Large plans are streamed in parts of at least this [bytes]; 0: never.")
    header_timeout_s: float = Field(default=10.0, gt=0, description="Time to send the headers [s].")
    body_timeout_s: float = Field(default=30.0, gt=0, description="Time to send the body [s].")
    max_header_bytes: int = Field(default=16384, ge=1024, description="Largest request head [bytes].")
    keep_alive_s: float = Field(default=5.0, gt=0, description="Idle keep-alive timeout [s].")
    max_connections: int = Field(default=256, ge=1, description="Connections at once per worker.")
    shutdown_timeout_s: float = Field(
        default=10.0, gt=0, description="Grace period for requests in flight on SIGTERM [s]."
    )


def default_settings() -> Settings:
    """Return the documented defaults, ignoring the environment (as the committed OpenAPI)."""
    return Settings.model_construct()


@lru_cache(maxsize=1)
def env_settings() -> Settings:
    """Read the settings from the environment, once per process."""
    return Settings()
