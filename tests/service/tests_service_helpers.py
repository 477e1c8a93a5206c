"""Helpers of the service tests (imported as a plain module, like tests/controller's)."""

from __future__ import annotations

import os

from service.app import create_app, warm_up
from service.settings import Settings

# Three seeds; the suite runs few examples per operation and seed, `make contract` 200
# (CONTRACT_EXAMPLES=200).
CONTRACT_SEEDS = (1, 2, 3)
CONTRACT_EXAMPLES = int(os.environ.get("CONTRACT_EXAMPLES", "10"))
CONTRACT_FULL = CONTRACT_EXAMPLES >= 200
# Trajectories of more than 60 samples get 413, so a comparison on all 16 backends stays < 1 s.
CONTRACT_SETTINGS = {"max_samples": 60, "max_body_bytes": 200_000, "solver_time_limit_s": 30.0,
                     "max_cost": 10e6, "small_queue": 64}


def make_contract_app():
    """An app with the contract settings, its solver pools started."""
    app = create_app(Settings(**CONTRACT_SETTINGS))
    warm_up(app)
    return app


# ----------------------------------------------------------------------------- a real server

import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import httpx

BIN = Path(sys.executable).parent


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def serve(env: dict[str, str] | None = None, workers: int = 1, log_level: str = "warning"):
    """``rolling-contacts serve`` on a free loopback port until it is ready.

    Yields ``(url, proc, log_path)``; on exit sends SIGTERM and waits for the exit (bounded).
    """
    port = free_port()
    log = Path(tempfile.mkstemp(prefix="rolling-contacts-serve-", suffix=".log")[1])
    full_env = {**os.environ, **(env or {})}
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [str(BIN / "rolling-contacts"), "serve", "--host", "127.0.0.1", "--port", str(port),
             "--workers", str(workers), "--log-level", log_level],
            env=full_env, stdout=out, stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(1200):  # bounded wait for start-up (not a timing assertion)
            assert proc.poll() is None, f"server exited: {log.read_text()[-3000:]}"
            try:
                if httpx.get(f"{url}/readyz", timeout=5).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        else:
            raise AssertionError(f"server not ready: {log.read_text()[-3000:]}")
        yield url, proc, log
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
