"""Large replies stream from the solver process as it encodes them, unchanged (issue 13).

A body over ``service.worker.INLINE_BYTES`` is written by the worker into its
memfd piece by piece (:class:`service.worker.ReplySink`,
:func:`planner.encoding.write_plan`); the server sends each final part as it is
announced, chunked (:mod:`service.stream`). These tests hold that the HTTP body
is then byte for byte the in-process encoding of the same plan in every format,
with and without gzip; that the piecewise writers write exactly the one-call
encodings; and that a stream that cannot finish ends the connection (an error
for the client, never a truncated success) with the worker replaced.
"""

from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
import os
import signal
import socket
import time
from urllib.parse import urlsplit

import h11
import numpy as np
import psutil
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import planner
from planner.encoding import (
    MEDIA_TYPES,
    decode_plan,
    encode_plan,
    write_arrow,
    write_json,
    write_npz,
)
from planner.models import Plan, dump_plan_json
from service.app import shut_down
from service.pool import process_name, read_reply
from service.routes.examples import HOLD, PAPER_PLAN
from service.worker import INLINE_BYTES, PART_BYTES, ReplySink, reply_buffer
from tests.conftest import LIVE_SERVER_GROUP
from tests.live_server import gone, http_get, http_post

pytestmark = pytest.mark.xdist_group(LIVE_SERVER_GROUP)

# 1001 samples (the test server's limit): every format is over INLINE_BYTES and PART_BYTES.
LONG = {"trajectory": {"kind": "sinusoid", "duration": 1.0, "rate": 1000.0}}


@pytest.fixture(scope="module")
def reference() -> Plan:
    return planner.plan(LONG)


def _app(**settings):
    """An app of the test settings (``tests/service/conftest.py``) with ``settings``, started."""
    from service.app import create_app, warm_up
    from service.settings import Settings

    app = create_app(Settings(**{"max_samples": 1001, "max_body_bytes": 1_000_000,
                                 "solver_time_limit_s": 60.0, **settings}))
    warm_up(app)
    return app


def _with_solve_time(plan: Plan, seconds: float) -> Plan:
    """``plan`` with the solver's wall time replaced (the one field that differs per run)."""
    return plan.model_copy(update={"solver": plan.solver.model_copy(
        update={"solve_time_s": seconds})})


@pytest.mark.parametrize("encoding", ["identity", "gzip"])
@pytest.mark.parametrize("fmt", ["json", "npz", "arrow"])
def test_streamed_reply_is_the_in_process_encoding_byte_for_byte(client, reference, fmt,
                                                                  encoding):
    r = client.post("/v1/plans", json=LONG, headers={"Accept": MEDIA_TYPES[fmt],
                                                     "Accept-Encoding": encoding})
    assert r.status_code == 200, r.text
    assert "content-length" not in r.headers  # streamed: sent before its length was known
    assert r.headers.get("content-encoding") == (None if encoding == "identity" else "gzip")
    assert len(r.content) > PART_BYTES
    got = decode_plan(r.content, fmt)
    for name in Plan.model_fields:
        a, b = getattr(got, name), getattr(reference, name)
        if isinstance(a, np.ndarray):
            assert a.dtype.kind == b.dtype.kind and a.shape == b.shape, name
            if a.dtype.kind == "f":
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)
            else:
                assert np.array_equal(a, b), name
    # apart from the solver's own wall time, the bytes are the in-process encoding's
    assert r.content == encode_plan(_with_solve_time(reference, got.solver.solve_time_s), fmt)


def test_streaming_off_sends_the_same_bytes_whole(reference):
    from fastapi.testclient import TestClient

    app = _app(stream_part_bytes=0)
    try:
        with TestClient(app) as c:
            r = c.post("/v1/plans", json=LONG, headers={"Accept-Encoding": "identity"})
    finally:
        shut_down(app)
    assert r.status_code == 200 and int(r.headers["content-length"]) == len(r.content)
    got = decode_plan(r.content, "json")
    assert r.content == encode_plan(_with_solve_time(reference, got.solver.solve_time_s), "json")


def test_small_replies_keep_their_content_length(client):
    plain = {"Accept-Encoding": "identity"}
    r = client.post("/v1/plans", headers=plain, json={"trajectory": {
        "kind": "sinusoid", "duration": 0.1, "rate": 100.0}})
    assert r.status_code == 200 and int(r.headers["content-length"]) == len(r.content)
    bad = client.post("/v1/plans", headers=plain, json={**LONG, "backend": "no-such-backend"})
    assert bad.status_code == 422 and int(bad.headers["content-length"]) == len(bad.content)


# --------------------------------------------------------------------------- the writers

_PLANS = st.builds(
    lambda duration, rate, fc: {"trajectory": {"kind": "sinusoid", "duration": duration,
                                               "rate": rate}, "critical_force": fc},
    st.sampled_from([0.05, 0.2, 0.5]), st.sampled_from([20.0, 100.0]),
    st.floats(0.5, 40.0))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(request=_PLANS)
def test_piecewise_writers_write_the_one_call_encodings(request):
    plan = planner.plan(request)  # feasible or not: an infeasible plan has a diagnosis
    expected = {"json": dump_plan_json(plan), "npz": encode_plan(plan, "npz"),
                "arrow": encode_plan(plan, "arrow")}
    assert expected["json"] == plan.model_dump_json().encode()
    for fmt, writer in (("json", write_json), ("npz", write_npz), ("arrow", write_arrow)):
        buf = io.BytesIO()
        writer(plan, buf)
        assert buf.getvalue() == expected[fmt], fmt


def _drain(conn) -> list[tuple]:
    out = []
    while conn.poll():
        out.append(conn.recv())
    return out


def test_reply_sink_parts_tile_the_body_and_are_never_rewritten(reference):
    """Through a real memfd and pipe: the parts and the end cover the body in order, once."""
    fd = reply_buffer()
    assert fd is not None, "os.memfd_create is expected on Linux"
    ours, theirs = multiprocessing.Pipe()
    sink = ReplySink(fd, ours)
    try:
        for fmt in ("json", "npz", "arrow", "json"):  # reused: no stale tail is read
            sink.reset()
            {"json": write_json, "npz": write_npz, "arrow": write_arrow}[fmt](reference, sink)
            last = sink.finish()
            messages = [*_drain(theirs), last]
            assert [m[0] for m in messages] == ["part"] * (len(messages) - 1) + ["end"]
            assert len(messages) >= 2, "a 1001-sample plan streams in more than one piece"
            at, body = 0, b""
            for _, offset, size in messages:
                assert offset == at and (size >= PART_BYTES or _ == "end")
                body += read_reply(fd, size, offset)
                at += size
            assert body == encode_plan(reference, fmt)
        sink.reset()  # a small body: inline, nothing announced
        sink.write(b"x" * 10)
        assert sink.finish() == ("ok", b"x" * 10) and not theirs.poll()
        sink.reset()  # bytes already announced cannot be rewritten
        sink.write(b"y" * PART_BYTES)
        sink.commit()
        sink.seek(0)
        with pytest.raises(ValueError, match="already sent"):
            sink.write(b"z")
    finally:
        ours.close()
        theirs.close()
        os.close(fd)


def test_reply_buffer_keeps_its_pages_but_not_a_far_larger_tail(monkeypatch):
    monkeypatch.setattr("service.worker.KEEP_BYTES", KEEP_BYTES := 4 * INLINE_BYTES)
    fd = reply_buffer()
    ours, theirs = multiprocessing.Pipe()
    sink = ReplySink(fd, ours)
    try:
        for size, kept in ((3 * INLINE_BYTES, 3 * INLINE_BYTES), (INLINE_BYTES + 1, 3 * INLINE_BYTES),
                           (2 * KEEP_BYTES + 8, 2 * KEEP_BYTES + 8), (INLINE_BYTES + 1, INLINE_BYTES + 1)):
            sink.reset()
            sink.write(os.urandom(16) * (size // 16) + b"!" * (size % 16))
            kind, offset, n = sink.finish()
            assert (kind, offset, n) == ("end", 0, size)
            assert os.fstat(fd).st_size == kept
            _drain(theirs)
    finally:
        ours.close()
        theirs.close()
        os.close(fd)


# --------------------------------------------------------------------------- on a real server


def _server_process(url: str) -> psutil.Process:
    port = str(urlsplit(url).port)
    for p in psutil.process_iter(["cmdline"]):
        cmd = p.info["cmdline"] or []
        if "serve" in cmd and port in cmd:
            return p
    raise AssertionError(f"no server process on port {port}")


def _small_worker(server: psutil.Process) -> psutil.Process:
    """The small pool's solver process (by its process name) of a one-worker-per-pool server."""
    for fs in server.children():
        if "forkserver" in " ".join(fs.cmdline()):
            for p in fs.children():
                if p.status() != psutil.STATUS_ZOMBIE and p.name() == process_name("small"):
                    return p
    raise AssertionError("no small solver process")


def _pools(url: str) -> dict:
    return http_get(f"{url}/readyz", timeout=10).json()["pools"]


def _wait(predicate, what: str, tries: int = 600):
    for _ in range(tries):  # bounded wait on state, not a timing assertion
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"never happened: {what}")


def _request(url: str) -> socket.socket:
    u = urlsplit(url)
    s = socket.create_connection((u.hostname, u.port), timeout=30)
    body = json.dumps(PAPER_PLAN).encode()
    s.sendall(b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
              b"Accept-Encoding: identity\r\nContent-Length: %d\r\n\r\n%s" % (len(body), body))
    return s


def _read_until_quiet(s: socket.socket, data: bytearray, quiet_s: float) -> bool:
    """Read into ``data`` until the peer closes (False) or sends nothing for ``quiet_s`` (True)."""
    s.settimeout(quiet_s)
    while True:
        try:
            chunk = s.recv(1 << 20)
        except TimeoutError:
            return True
        if not chunk:
            return False
        data += chunk


def _h11_verdict(data: bytes) -> str:
    """What a real HTTP client library makes of ``data`` followed by the end of the connection."""
    conn = h11.Connection(h11.CLIENT)
    conn.send(h11.Request(method="POST", target="/v1/plans", headers=[("Host", "x"),
                                                                       ("Content-Length", "0")]))
    conn.send(h11.EndOfMessage())
    conn.receive_data(data)
    conn.receive_data(b"")
    try:
        while True:
            event = conn.next_event()
            if isinstance(event, h11.EndOfMessage):
                return "complete"
            if event is h11.NEED_DATA:
                return "incomplete"
    except h11.RemoteProtocolError as exc:
        return f"error: {exc}"


def _stalled_mid_stream(url: str, worker: psutil.Process) -> tuple[socket.socket, bytearray]:
    """A paper plan whose solver process is stopped (SIGSTOP) after its first part went out.

    Retries when the worker had already sent its last part (nothing left to interrupt).
    """
    for _ in range(8):
        s = _request(url)
        data = bytearray()
        s.settimeout(30)
        while b"\r\n\r\n" not in data:  # the headers go out with the first part
            data += s.recv(1 << 16)
        worker.send_signal(signal.SIGSTOP)
        head = bytes(data).split(b"\r\n\r\n", 1)[0].lower()
        assert head.startswith(b"http/1.1 200") and b"transfer-encoding: chunked" in head
        if _read_until_quiet(s, data, 0.5) and not data.endswith(b"\r\n0\r\n\r\n"):
            return s, data
        worker.send_signal(signal.SIGCONT)  # it had finished: drain the reply and try again
        if not data.endswith(b"\r\n0\r\n\r\n"):
            _read_until_quiet(s, data, 10.0)
        s.close()
        _wait(lambda: _pools(url)["small"]["busy"] == 0, "the small worker free")
    raise AssertionError("the solver process always finished before it could be stopped")


@contextlib.contextmanager
def _stalled(url: str, worker: psutil.Process):
    """:func:`_stalled_mid_stream`, the worker resumed (SIGCONT) however the test ends."""
    try:
        yield _stalled_mid_stream(url, worker)
    finally:
        with contextlib.suppress(psutil.NoSuchProcess):
            worker.send_signal(signal.SIGCONT)


def test_worker_killed_mid_stream_is_an_error_for_the_client(live_server):
    server = _server_process(live_server)
    worker = _small_worker(server)
    with _stalled(live_server, worker) as (s, data):
        worker.send_signal(signal.SIGKILL)
        assert not _read_until_quiet(s, data, 30.0)  # the server ends the connection
        s.close()
    assert _h11_verdict(bytes(data)).startswith(("incomplete", "error"))
    _wait(lambda: _pools(live_server)["small"] == {"workers": 1, "busy": 0, "queued": 0},
          "replacement worker ready")
    assert _small_worker(server).pid != worker.pid
    r = http_post(f"{live_server}/v1/plans", json=LONG, timeout=60)  # and it serves again
    assert r.status_code == 200 and Plan.model_validate_json(r.content).status.value == "optimal"


def test_client_leaving_mid_stream_gets_its_worker_killed(live_server):
    server = _server_process(live_server)
    worker = _small_worker(server)
    with _stalled(live_server, worker) as (s, _):
        s.close()  # the client goes away while the worker is still writing the reply
        _wait(lambda: gone(worker), "the abandoned stream's solver process killed")
    _wait(lambda: _pools(live_server)["small"] == {"workers": 1, "busy": 0, "queued": 0},
          "replacement worker ready")
    assert _small_worker(server).pid != worker.pid


def test_worker_dying_after_its_last_part_is_replaced_and_the_reply_is_whole(live_server):
    """The client reads slowly, so the server is still sending when the worker has finished
    and is killed: the body is whole (the server holds the buffer) and the dead process is
    replaced, not handed to the next request."""
    server = _server_process(live_server)
    worker = _small_worker(server)
    u = urlsplit(live_server)
    s = socket.socket()
    # a reader that waits: 256 KB of window, so most of the 9.3 MB stays with the server
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 256 * 1024)
    s.connect((u.hostname, u.port))
    body = json.dumps(PAPER_PLAN).encode()
    s.sendall(b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
              b"Accept-Encoding: identity\r\nContent-Length: %d\r\n\r\n%s" % (len(body), body))
    data = bytearray()
    while b"\r\n\r\n" not in data:  # the headers go out with the first part
        data += s.recv(1 << 16)
    asleep = [0]

    def idle() -> bool:  # waiting for its next job (not running or runnable) a few times over
        asleep[0] = asleep[0] + 1 if worker.status() == psutil.STATUS_SLEEPING else 0
        return asleep[0] >= 5

    _wait(idle, "the worker done with the reply")
    worker.send_signal(signal.SIGKILL)
    s.settimeout(30.0)
    while not data.endswith(b"\r\n0\r\n\r\n"):  # to the last chunk (kept alive after it)
        chunk = s.recv(1 << 20)
        assert chunk, "the server ended the connection before the last chunk"
        data += chunk
    s.close()
    assert _h11_verdict(bytes(data)) == "complete"
    head, _, chunked = bytes(data).partition(b"\r\n\r\n")
    assert b"transfer-encoding: chunked" in head.lower() and len(chunked) > 9_000_000
    # the next request finds a live worker: replaced when the stream ended, or, if the
    # server had sent the whole body into its buffers before the kill, when next taken
    assert http_post(f"{live_server}/v1/allocations", timeout=60, json=HOLD).status_code == 200
    assert _small_worker(server).pid != worker.pid


def test_idle_worker_killed_from_outside_is_replaced_not_handed_to_the_next_request(live_server):
    """As by the OOM killer: the next request is answered by a fresh process, not a 500."""
    server = _server_process(live_server)
    worker = _small_worker(server)
    worker.send_signal(signal.SIGKILL)
    _wait(lambda: gone(worker), "the idle solver process gone")
    r = http_post(f"{live_server}/v1/allocations", timeout=60, json=HOLD)
    assert r.status_code == 200, r.text
    assert _small_worker(server).pid != worker.pid
    _wait(lambda: _pools(live_server)["small"] == {"workers": 1, "busy": 0, "queued": 0},
          "one idle worker again")


def test_chunked_reply_on_the_wire_decodes_as_gzip(live_server, reference):
    """Real HTTP: a chunked, gzip-encoded stream that httpx decodes to the in-process bytes."""
    r = http_post(f"{live_server}/v1/plans", json=LONG, timeout=60,
                   headers={"Accept": MEDIA_TYPES["npz"], "Accept-Encoding": "gzip"})
    assert r.status_code == 200
    assert r.headers["transfer-encoding"] == "chunked" and r.headers["content-encoding"] == "gzip"
    got = decode_plan(r.content, "npz")
    assert r.content == encode_plan(_with_solve_time(reference, got.solver.solve_time_s), "npz")


@pytest.fixture
def short_limit_server():
    """uvicorn in a thread of this process serving an app with a 2 s solver time limit."""
    import threading

    import uvicorn

    from tests.live_server import free_port

    app = _app(solver_time_limit_s=2.0, max_samples=8001)
    config = uvicorn.Config(app, host="127.0.0.1", port=free_port(), log_level="warning",
                            lifespan="off")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        _wait(lambda: server.started, "uvicorn started")
        yield f"http://127.0.0.1:{config.port}", app
    finally:
        server.should_exit = True
        thread.join(30)
        shut_down(app)


def test_time_limit_mid_stream_ends_the_connection_and_replaces_the_worker(
        short_limit_server, caplog):
    url, app = short_limit_server
    pool = app.state.pools["small"]
    [worker] = pool.workers
    proc = psutil.Process(worker.pid)
    caplog.set_level("INFO", logger="service")
    with _stalled(url, proc) as (s, data):  # the limit runs out while it is stopped
        assert not _read_until_quiet(s, data, 30.0)  # the server ends the connection
        s.close()
    assert _h11_verdict(bytes(data)).startswith(("incomplete", "error"))
    _wait(lambda: pool.stats() == {"workers": 1, "busy": 0, "queued": 0} and
          worker not in pool.workers, "replacement worker ready")
    assert any("time limit of 2 s reached while streaming" in r.getMessage()
               for r in caplog.records)
