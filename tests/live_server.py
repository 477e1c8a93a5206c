"""A real ``rolling-contacts serve`` (uvicorn) on a free loopback port, for any suite's tests.

Shared by the service, controller (simulate over HTTP) and viewer (headless browser) tests.
"""

from __future__ import annotations

import os
import socket
import ssl
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import httpx

BIN = Path(sys.executable).parent

# One TLS context for every request the tests send. A module-level ``httpx.get``/``post``
# builds a fresh one per call and loads the CA bundle into it (about 30 ms of CPU), although
# the servers here are plain HTTP on loopback; ``trust_env=False`` keeps proxy variables away.
_TLS = ssl.create_default_context()


def http_get(url: str, **kwargs) -> httpx.Response:
    """``httpx.get`` on a new connection, without building a TLS context each time."""
    return httpx.get(url, verify=_TLS, trust_env=False, **kwargs)


def http_post(url: str, **kwargs) -> httpx.Response:
    """``httpx.post`` on a new connection, without building a TLS context each time."""
    return httpx.post(url, verify=_TLS, trust_env=False, **kwargs)


def gone(proc) -> bool:
    """Whether a ``psutil.Process`` has exited: no longer running, a zombie, or already reaped.

    Asking ``status()`` after ``is_running()`` races the parent reaping the process in between,
    so a reaped process (``NoSuchProcess``) counts as gone.
    """
    import psutil

    try:
        return not proc.is_running() or proc.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def free_port() -> int:
    """A free TCP port on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def serve(env: dict[str, str] | None = None, workers: int = 1, log_level: str = "warning",
          cwd: Path | None = None, failed: Callable[[], str] | None = None):
    """``rolling-contacts serve`` on a free loopback port until it is ready, run in ``cwd``.

    ``failed``, if given, is asked while waiting: a non-empty answer says why the server
    will never be ready (the wait ends at once with it). Yields ``(url, proc, log_path)``; on exit sends SIGTERM and waits for the exit (bounded).
    """
    port = free_port()
    log = Path(tempfile.mkstemp(prefix="rolling-contacts-serve-", suffix=".log")[1])
    full_env = {**os.environ, **(env or {})}
    with log.open("wb") as out:
        proc = subprocess.Popen(
            [str(BIN / "rolling-contacts"), "serve", "--host", "127.0.0.1", "--port", str(port),
             "--workers", str(workers), "--log-level", log_level],
            env=full_env, stdout=out, stderr=subprocess.STDOUT, cwd=cwd,
        )
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(1200):  # bounded wait for start-up (not a timing assertion)
            assert proc.poll() is None, f"server exited: {log.read_text()[-3000:]}"
            assert not (failed and failed()), f"{failed and failed()}: {log.read_text()[-3000:]}"
            try:
                if http_get(f"{url}/readyz", timeout=5).status_code == 200:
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
