"""The real server (``rolling-contacts serve``, uvicorn) under abuse, measured with psutil.

Work that really stops (504 and abandoned requests kill the solver process; the
server's threads, memory and CPU go back to idle), the bounded queue (503 with
Retry-After) with separate capacity for small requests, the connection layer
(header and body timeouts, header size limit, 500 with ``Connection: close``),
request ids in responses and logs, a graceful SIGTERM with exit status 0, and
solver processes that run the installed ``service.worker`` although the server
was started from a directory holding a ``service/`` package of its own.
No assertion here is about wall-clock time: waits are bounded loops on observable
state.
"""

from __future__ import annotations

import contextlib
import signal
import socket
import threading
import time
from pathlib import Path

import httpx
import psutil
import pytest
from tests_service_helpers import serve

from service.errors import ErrorResponse
from service.pool import process_name
from service.routes.examples import HOLD, PAPER_PLAN
from tests.live_server import gone, http_get, http_post

pytestmark = pytest.mark.xdist_group("service-server")  # one server per module

ENV = {
    "ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S": "1.5",
    "ROLLING_CONTACTS_HEADER_TIMEOUT_S": "0.5",
    "ROLLING_CONTACTS_BODY_TIMEOUT_S": "0.5",
    "ROLLING_CONTACTS_MAX_HEADER_BYTES": "4096",
    "ROLLING_CONTACTS_LARGE_QUEUE": "1",
    "ROLLING_CONTACTS_SHUTDOWN_TIMEOUT_S": "0.5",
}
# The paper's 8001 samples on a per-sample conic backend: about 20 s of solving, so "large".
SLOW = {**PAPER_PLAN, "backend": "cvxpy:ECOS"}


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    """A user's project directory holding a ``service/`` package whose worker must not run.

    Its ``service/worker.py`` leaves a marker file (``project / "imported-the-wrong-worker"``)
    and exits, so a server that preloaded and forked it would never have become ready.
    """
    here = tmp_path_factory.mktemp("project")
    fake = here / "service"
    fake.mkdir()
    (fake / "__init__.py").write_text("")
    marker = here / "imported-the-wrong-worker"
    (fake / "worker.py").write_text(f"open({str(marker)!r}, 'w').close()\n"
                                    "raise SystemExit('the working directory worker ran')\n")
    return here


@pytest.fixture(scope="module")
def server(project):
    """The console script, started with the project as its working directory, as a user would."""
    marker = project / "imported-the-wrong-worker"
    with serve(ENV, log_level="info", cwd=project,
               failed=lambda: "the project's service.worker ran" if marker.exists() else ""
               ) as (url, proc, log):
        yield url, psutil.Process(proc.pid), log


@pytest.fixture(autouse=True)
def _idle_pools(request):
    """Each test starts with both pools idle (replacements of killed workers are up)."""
    if "server" in request.fixturenames:
        url = request.getfixturevalue("server")[0]
        idle = {"workers": 1, "busy": 0, "queued": 0}
        _wait(lambda: _pools(url) == {"small": idle, "large": idle}, "idle pools", tries=2400)


def _workers(server_proc: psutil.Process) -> dict[str, list[psutil.Process]]:
    """The solver processes by pool, by their process names."""
    out: dict[str, list[psutil.Process]] = {"small": [], "large": []}
    for fs in server_proc.children():  # the workers are the children of the forkserver
        if "forkserver" not in " ".join(fs.cmdline()):
            continue
        for p in fs.children():
            try:
                if p.status() != psutil.STATUS_ZOMBIE:
                    out["large" if p.name() == process_name("large") else "small"].append(p)
            except psutil.NoSuchProcess:
                continue
    return out


def _pools(url: str) -> dict:
    return http_get(f"{url}/readyz", timeout=10).json()["pools"]


def _wait(predicate, what: str, tries: int = 600):
    for _ in range(tries):  # bounded wait on state, not a timing assertion
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"never happened: {what}")


def _footprint(server_proc: psutil.Process) -> tuple[int, float]:
    """(server threads, RSS of server and solver processes [MB])."""
    procs = [server_proc, *server_proc.children(recursive=True)]
    return server_proc.num_threads(), sum(p.memory_info().rss for p in procs) / 1e6


def _cpu_in_300_ms(server_proc: psutil.Process) -> float:
    """CPU seconds that the server and its solver processes use in 0.3 s."""
    procs = [server_proc, *server_proc.children(recursive=True)]
    cpu0 = sum(sum(p.cpu_times()[:2]) for p in procs)
    time.sleep(0.3)
    return sum(sum(p.cpu_times()[:2]) for p in procs if p.is_running()) - cpu0


def _stop_mid_solve(worker: psutil.Process) -> None:
    """SIGSTOP a solver process once it is solving (it has used CPU since it was idle).

    A stopped solve holds its worker exactly as a running one does: the server sees a busy
    worker that has not answered, and the time limit, a kill or a shutdown ends it with the
    same SIGKILL. It only burns no CPU while the test waits for that (a running one burnt
    the whole 1.5 s limit). Called before the solve can have ended (it takes about 20 s).
    """
    cpu0 = sum(worker.cpu_times()[:2])
    _wait(lambda: sum(worker.cpu_times()[:2]) > cpu0 + 0.015, "the solve running", tries=1200)
    worker.send_signal(signal.SIGSTOP)


def _post_in_thread(url: str, body: dict, timeout: float = 60, client=None) -> dict:
    out: dict = {}

    def go():
        try:
            out["r"] = (client.post if client else http_post)(f"{url}/v1/plans", json=body,
                                                               timeout=timeout)
        except httpx.HTTPError as exc:
            out["exc"] = exc

    out["thread"] = threading.Thread(target=go, daemon=True)
    out["thread"].start()
    return out


def test_workers_ignore_a_service_package_in_the_working_directory(server, project):
    """Python 3.11's forkserver puts the working directory first on its path unless
    ``PYTHONSAFEPATH`` is set (service.pool._ensure_forkserver): the solver processes of a
    server started in the project run the installed ``service.worker``, not the project's."""
    url, proc, _ = server
    assert proc.cwd() == str(project)
    assert not (project / "imported-the-wrong-worker").exists()
    backends = http_get(f"{url}/v1/backends", timeout=10).json()
    assert "closed-form" in [b["name"] for b in backends]  # described by the installed worker
    assert len(_workers(proc)["small"]) == len(_workers(proc)["large"]) == 1


def test_504_kills_the_solver_and_the_server_returns_to_idle(server):
    url, proc, _ = server
    threads0, rss0 = _footprint(proc)
    workers = _workers(proc)
    [old], [small] = workers["large"], workers["small"]
    assert old.nice() == min(19, small.nice() + 10)  # the large pool runs at lower priority
    job = _post_in_thread(url, SLOW)
    _stop_mid_solve(old)  # stopped mid-solve: the limit is reached as when it runs
    job["thread"].join(60)
    r = job["r"]
    assert r.status_code == 504 and r.json()["error"]["code"] == "solver_time_limit"
    assert gone(old)  # gone before the 504
    _wait(lambda: _pools(url)["large"]["busy"] == 0, "replacement worker ready")
    [new] = _workers(proc)["large"]
    assert new.pid != old.pid
    (threads1, rss1), cpu1 = _footprint(proc), _cpu_in_300_ms(proc)
    assert threads1 <= threads0 + 1, (threads0, threads1)
    assert rss1 < rss0 + 100, (rss0, rss1)  # MB: the killed solve's memory is back
    assert cpu1 < 0.15, cpu1  # CPU seconds used by all processes in 0.3 s: idle


def test_abandoned_request_stops_its_work(server):
    url, proc, _ = server
    [old] = _workers(proc)["large"]
    job = _post_in_thread(url, SLOW, timeout=1.0)
    with contextlib.suppress(psutil.NoSuchProcess):  # gone already if the client was quicker
        _stop_mid_solve(old)  # stopped mid-solve: abandoned as when it runs
    job["thread"].join(60)
    assert isinstance(job.get("exc"), httpx.ReadTimeout)  # the client gave up and closed
    _wait(lambda: gone(old), "the abandoned solve's process killed")
    _wait(lambda: _pools(url)["large"] == {"workers": 1, "busy": 0, "queued": 0},
          "replacement worker ready")
    cpu = _cpu_in_300_ms(proc)
    assert cpu < 0.15, cpu


def test_full_queue_is_503_and_small_requests_still_run(server):
    url, proc, _ = server
    [worker] = _workers(proc)["large"]
    first = _post_in_thread(url, SLOW)
    _wait(lambda: _pools(url)["large"]["busy"] == 1, "first large request running")
    _stop_mid_solve(worker)  # holds the only large worker until the limit, as when it runs
    second = _post_in_thread(url, SLOW)
    _wait(lambda: _pools(url)["large"]["queued"] == 1, "second large request queued")
    r = http_post(f"{url}/v1/plans", json=SLOW, timeout=60)
    assert r.status_code == 503, r.text
    assert r.json()["error"]["code"] == "overloaded" and int(r.headers["retry-after"]) >= 1
    assert "ROLLING_CONTACTS_LARGE_QUEUE" in r.json()["error"]["message"]
    # small requests have their own process: answered while the large pool is saturated
    for _ in range(5):
        assert http_post(f"{url}/v1/allocations", json=HOLD, timeout=60).status_code == 200
    assert _pools(url)["large"]["queued"] == 1
    for job in (first, second):
        job["thread"].join(120)
        assert job["r"].status_code == 504  # both stopped at the limit (queue time included)


def test_500_says_connection_close_and_the_client_carries_on(server):
    """A solver process killed from outside (as by the OOM killer): 500 with Connection: close;
    the keep-alive client then opens a new connection instead of meeting a reset."""
    url, proc, _ = server
    with httpx.Client(timeout=60) as client:
        assert client.get(f"{url}/healthz").status_code == 200  # a pooled connection
        job = _post_in_thread(url, SLOW, client=client)
        _wait(lambda: _pools(url)["large"]["busy"] == 1, "large request running")
        [victim] = _workers(proc)["large"]
        victim.send_signal(signal.SIGKILL)
        job["thread"].join(60)
        r = job["r"]
        assert r.status_code == 500 and r.json()["error"]["code"] == "internal_error"
        assert r.headers["connection"] == "close"
        assert client.post(f"{url}/v1/allocations", json=HOLD).status_code == 200
    _wait(lambda: _pools(url)["large"] == {"workers": 1, "busy": 0, "queued": 0},
          "replacement worker ready")


def _raw(url: str) -> socket.socket:
    host, port = url.removeprefix("http://").split(":")
    s = socket.create_connection((host, int(port)), timeout=30)
    return s


def _read_all(s: socket.socket) -> bytes:
    chunks = []
    while True:
        chunk = s.recv(65536)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def _error_of(reply: bytes) -> tuple[dict[str, str], dict]:
    """Headers (lower-case names) and the parsed error of a raw HTTP answer."""
    head, _, body = reply.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")[1:]
    headers = {k.strip().lower(): v.strip() for k, _, v in (h.partition(":") for h in lines)}
    assert int(headers["content-length"]) == len(body)
    return headers, ErrorResponse.model_validate_json(body).model_dump()["error"]


def test_slow_headers_get_408_and_the_connection_closed(server):
    url, _, _ = server
    with _raw(url) as s:
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")  # ... and never the blank line
        reply = _read_all(s)  # returns once the server has closed the connection
    assert reply.startswith(b"HTTP/1.1 408"), reply[:200]
    headers, err = _error_of(reply)  # the service's error shape, not uvicorn's plain text
    assert headers["content-type"] == "application/json" and headers["connection"] == "close"
    assert headers["x-content-type-options"] == "nosniff"
    assert err["code"] == "request_timeout" and "HEADER_TIMEOUT_S" in err["message"]


def test_oversized_headers_get_431(server):
    url, _, _ = server
    with _raw(url) as s:
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 8000 + b"\r\n\r\n")
        reply = _read_all(s)
    assert reply.startswith(b"HTTP/1.1 431"), reply[:200]
    headers, err = _error_of(reply)
    assert headers["content-type"] == "application/json"
    assert err["code"] == "headers_too_large" and "4096 bytes" in err["message"]
    assert err["details"][0]["type"] == "headers_too_large"


def test_stalled_body_gets_408(server):
    url, _, _ = server
    with _raw(url) as s:
        s.sendall(b"POST /v1/allocations HTTP/1.1\r\nHost: x\r\nContent-Type: application/json"
                  b"\r\nContent-Length: 1000\r\n\r\n{\"contacts\": [")
        reply = _read_all(s)
    assert reply.startswith(b"HTTP/1.1 408"), reply[:200]
    assert b"request_timeout" in reply and b"connection: close" in reply.lower()


def test_request_id_on_every_response_and_in_the_log(server):
    url, _, log = server
    r = http_get(f"{url}/v2/nothing", headers={"X-Request-ID": "issue9-test-42"}, timeout=10)
    assert r.status_code == 404 and r.headers["x-request-id"] == "issue9-test-42"
    for path in ("/healthz", "/readyz", "/v1/backends", "/openapi.json", "/docs"):
        r = http_get(f"{url}{path}", timeout=10)
        assert len(r.headers["x-request-id"]) == 32  # generated
        assert r.headers["x-content-type-options"] == "nosniff"
        assert r.headers["x-frame-options"] == "DENY"
        assert "frame-ancestors 'none'" in r.headers["content-security-policy"]
    bad = http_get(f"{url}/healthz", headers={"X-Request-ID": "no spaces; " + "x" * 100})
    assert bad.headers["x-request-id"] != "no spaces; " + "x" * 100
    _wait(lambda: "[issue9-test-42]" in log.read_text(), "request id in the log")
    line = next(x for x in log.read_text().splitlines() if "[issue9-test-42]" in x)
    assert "GET /v2/nothing 404" in line


@pytest.mark.last_in_module  # it stops the module's server
def test_sigterm_is_graceful_and_exits_0(server):
    url, server_proc, log = server
    children = server_proc.children(recursive=True)
    [worker] = _workers(server_proc)["large"]
    job = _post_in_thread(url, SLOW)  # in flight when SIGTERM comes
    _wait(lambda: _pools(url)["large"]["busy"] == 1, "large request running")
    _stop_mid_solve(worker)  # in flight until the grace period ends, as when it runs
    server_proc.send_signal(signal.SIGTERM)
    assert server_proc.wait(timeout=60) == 0, log.read_text()[-3000:]
    job["thread"].join(60)
    # exited, though maybe not yet reaped: the forkserver and the resource tracker are
    # orphans once the server has gone, and PID 1 reaps orphans when it gets round to it
    for _ in range(200):  # bounded wait on state, as _wait
        if not (left := [c for c in children if not gone(c)]):
            break
        time.sleep(0.05)
    assert not left, f"solver processes left behind: {left}"
