"""Fixtures shared by every suite."""

from __future__ import annotations

import pytest

# The modules that use `live_server` carry this xdist group, so they run on one worker
# and share its one server (xdist's --dist loadgroup).
LIVE_SERVER_GROUP = "live-server"


@pytest.fixture(scope="session")
def live_server():
    """One real ``rolling-contacts serve`` (uvicorn, default settings) on a loopback port.

    Shared by the tests that only talk to a default server over HTTP (service end to end,
    simulation over HTTP, the viewer in headless chromium): none changes its state.
    """
    from tests.live_server import serve

    with serve() as (url, _, _):
        yield url
