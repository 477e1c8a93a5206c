"""Headless Debian ``chromium`` for tests: dump a page's DOM or take a screenshot.

Installed by ``.ci/run`` (``apt-get install -y chromium``); a test that needs it
fails, never skips, when it is missing. Every run gets a fresh profile
directory and the flags that keep chromium off the network except for the
page asked for (no first-run, sync, component update or background traffic).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--hide-scrollbars",
)


def chromium() -> str:
    """Path of the chromium binary; AssertionError naming the package when it is missing."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    raise AssertionError("chromium is not installed: apt-get install -y chromium (see .ci/run)")


def run(url: str, *extra: str, budget_ms: int = 15000, timeout_s: float = 120) -> str:
    """Load ``url`` in headless chromium with ``extra`` flags; its stdout.

    ``budget_ms`` of virtual time lets the page's scripts run (fetch the spec, render)
    before the DOM is dumped or the screenshot taken.
    """
    with tempfile.TemporaryDirectory(prefix="chromium-") as profile:
        proc = subprocess.run(
            [chromium(), *FLAGS, f"--user-data-dir={profile}",
             f"--virtual-time-budget={budget_ms}", *extra, url],
            capture_output=True, text=True, timeout=timeout_s, check=False,
        )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def dump_dom(url: str, **kw) -> str:
    """The DOM of ``url`` after its scripts ran, as HTML."""
    return run(url, "--dump-dom", **kw)


def screenshot(url: str, path: Path, size: str = "1280,1600", **kw) -> Path:
    """A PNG screenshot of ``url`` at ``size`` (width,height) written to ``path``."""
    run(url, f"--screenshot={path}", f"--window-size={size}", **kw)
    assert path.exists() and path.stat().st_size > 0, f"no screenshot at {path}"
    return path
