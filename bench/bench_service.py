"""Benchmark of the HTTP service: ``python -m bench.bench_service [--repeat N] [--scenario S]``.

Scenarios (``--scenario``, default ``latency``; ``all`` runs every one), each against
servers it starts on loopback ports, with bounded request counts:

- ``latency``: items 1 and 2 below;
- ``cheap``: small allocations from one keep-alive client, req/s and p50 (with
  ``--before DIR``, a server from that tree is timed in alternating batches);
- ``load``: 1, 8 and 32 clients on 1 and 2 uvicorn workers, small allocations:
  throughput, p50, p99, errors; then the RSS of server + solver processes over
  1000 mixed requests;
- ``starvation``: a small allocation's p50/p99 idle, then while four clients flood
  the paper plan on ``qpsolvers:osqp``: the ratio p99 / idle p99, threads and RSS after;
- ``abandonment``: requests that hit the time limit (504) and clients that give up:
  CPU seconds used and RSS of all server processes 0.5, 1 and 2 s after, threads;
- ``failures``: the issue's list, re-run: each check prints what happened;
- ``plan_source``: the controller's ``HttpPlanSource`` (one keep-alive client) against
  one ``httpx.post`` per plan, for a short plan, in alternating batches;
- ``pool_start``: the CPU of starting a solver pool (its forkserver, which preloads the
  worker and the solver registry, and one solver process) in a fresh interpreter; with
  ``--before DIR``, against the same from that tree, in alternating runs.

``--pin`` (latency) gives the solver processes and the in-process baseline CPU 0 and
the servers and clients CPU 1: on a shared machine the scheduler otherwise tends to
put a streaming worker and the server it wakes on one CPU.

``--python-path DIR`` runs the servers from another source tree (e.g. the code before
a change, from ``git archive``), for before/after figures; ``--before DIR`` (latency,
cheap) runs one server from that tree next to one from this tree, timed alternately.

1. Latency of POST /v1/plans for the paper scenario (examples/paper.json, 8001
   samples) in each format (JSON, npz, Arrow) from one client against a
   ``rolling-contacts serve`` on a loopback port, median over N calls (the full
   response body is read, not parsed), against ``planner.plan`` + ``encode_plan``
   of the same format in this process, timed alternately with the requests.
   Issue 13 asks for a ratio within 1.3x.
2. JSON encoding of the resulting plan: ``dump_plan_json`` (orjson on the numpy
   columns) against pydantic's ``model_dump_json`` and FastAPI's
   ``jsonable_encoder`` + ``json.dumps``.

Prints ratios measured side by side; never fails on a slow machine.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parent.parent


class _StdlibClient:
    """One keep-alive ``http.client`` connection with httpx's ``post``/``close`` subset."""

    def __init__(self, url: str) -> None:
        import http.client
        from urllib.parse import urlsplit

        u = urlsplit(url)
        self._conn = http.client.HTTPConnection(u.hostname, u.port, timeout=60)

    def post(self, path: str, content: bytes, headers: dict[str, str]):
        self._conn.request("POST", path, body=content, headers=headers)
        r = self._conn.getresponse()
        data = r.read()  # the whole body, as httpx's r.read()
        return SimpleNamespace(status_code=r.status, content=data, read=lambda: data,
                               text=data[:300].decode("latin-1"))

    def close(self) -> None:
        self._conn.close()


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


PYTHON_PATH: str | None = None

# An editable install's import hook comes before PYTHONPATH: this sitecustomize (imported
# after the .pth files) drops it, so a server run with --python-path / --before really
# imports that tree, in its solver processes too.
_SHIM = """import sys
sys.meta_path[:] = [f for f in sys.meta_path
                    if not getattr(f, "__module__", "").startswith("__editable__")]
"""


def _shim() -> str:
    import tempfile

    d = Path(tempfile.gettempdir()) / "rolling-contacts-bench-shim"
    d.mkdir(exist_ok=True)
    (d / "sitecustomize.py").write_text(_SHIM)
    return str(d)


def start_server(port: int, env: dict[str, str] | None = None,
                 workers: int = 1, wait: bool = True) -> subprocess.Popen:
    exe = Path(sys.executable).parent / "rolling-contacts"
    full = {**os.environ, **(env or {})}
    if PYTHON_PATH:
        full["PYTHONPATH"] = os.pathsep.join([_shim(), PYTHON_PATH])
    proc = subprocess.Popen(
        [str(exe), "serve", "--port", str(port), "--log-level", "warning",
         "--workers", str(workers)],
        env=full, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
        # the forkserver of the solver processes imports from its working directory first
        cwd=PYTHON_PATH or ROOT,
    )
    deadline = time.monotonic() + (120 if wait else -1)
    if not wait:
        return proc
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise SystemExit("bench_service: the server did not become ready")


def _tree_cpu(proc) -> float:
    """CPU seconds (user + system) of a process and its living children."""
    total = 0.0
    for p in [proc, *proc.children(recursive=True)]:
        with contextlib.suppress(Exception):  # gone meanwhile
            t = p.cpu_times()
            total += t.user + t.system
    return total


def _pin(proc: subprocess.Popen) -> None:
    """``--pin``: the server process on CPU 1, its forkserver and solver processes on CPU 0."""
    import psutil

    server = psutil.Process(proc.pid)
    server.cpu_affinity([1])
    for child in server.children(recursive=True):  # later solver processes inherit it
        child.cpu_affinity([0])


def latency(args) -> None:
    """Items 1 and 2 of the module docstring."""
    from fastapi.encoders import jsonable_encoder

    import planner
    from planner.encoding import MEDIA_TYPES, encode_plan
    from planner.models import dump_plan_json

    request = json.loads((ROOT / "examples" / "paper.json").read_text())
    body = json.dumps(request).encode()

    servers: dict[str, str] = {}
    procs = []
    global PYTHON_PATH
    try:
        if args.url is not None:
            servers["server"] = args.url
        else:
            trees = [("this tree", PYTHON_PATH)]
            if args.before:
                trees.insert(0, ("before", args.before))
            for label, tree in trees:
                PYTHON_PATH, kept = tree, PYTHON_PATH
                port = _free_port()
                procs.append(start_server(port))
                if args.pin:
                    _pin(procs[-1])
                PYTHON_PATH = kept
                servers[label] = f"http://127.0.0.1:{port}"
        clients: dict[str, Any] = {k: httpx.Client(base_url=u, timeout=60)
                                   for k, u in servers.items()}
        last = list(servers)[-1]
        import psutil

        ps = {label: psutil.Process(proc.pid) for label, proc in zip(servers, procs)}
        for label in list(servers):  # each server also through the standard library's client
            clients[f"{label} http.client"] = _StdlibClient(servers[label])
            servers[f"{label} http.client"] = servers[label]
            if label in ps:
                ps[f"{label} http.client"] = ps[label]
        cpu: dict[tuple[str, str], list[float]] = {}
        formats = ["json", "npz", "arrow"]
        planner.plan(request)  # warm: imports, spline set-up
        times: dict[tuple[str, str], list[float]] = {}
        size: dict[str, int] = {}
        print(f"POST /v1/plans, paper scenario, one client, median of {args.repeat}; baseline: "
              "planner.plan + encode in this process, timed alternately with each server's "
              "request (goal: <= 1.3x)", flush=True)
        for fmt in formats:
            headers = {"content-type": "application/json", "accept": MEDIA_TYPES[fmt],
                       "accept-encoding": "identity"}

            def call(client, headers=headers):
                r = client.post("/v1/plans", content=body, headers=headers)
                r.read()
                assert r.status_code == 200, r.text[:300]
                return r

            def local(fmt=fmt):
                return encode_plan(planner.plan(request), fmt)

            for client in clients.values():  # warm the server's caches and the connection
                size[fmt] = len(call(client).content)
                for _ in range(2):
                    call(client)
            order = ["local", *clients]
            for k in range(args.repeat):
                for who in order[k % len(order):] + order[:k % len(order)]:
                    if args.pin:  # in-process on the solvers' CPU, a client on the servers'
                        os.sched_setaffinity(0, {0} if who == "local" else {1})
                    c0 = time.process_time() + (_tree_cpu(ps[who]) if who in ps else 0.0)
                    t0 = time.perf_counter()
                    local() if who == "local" else call(clients[who])
                    times.setdefault((fmt, who), []).append(time.perf_counter() - t0)
                    c1 = time.process_time() + (_tree_cpu(ps[who]) if who in ps else 0.0)
                    cpu.setdefault((fmt, who), []).append(c1 - c0)
        for c in clients.values():
            c.close()
    finally:
        for proc in procs:
            proc.terminate()
            proc.wait(timeout=10)

    med = {k: statistics.median(v) for k, v in times.items()}
    head = "".join(f" {label + ' ms':>16s} {'ratio':>6s}" for label in servers)
    print(f"  {'format':6s} {'reply MB':>8s} {'in-process ms':>14s}{head}")
    for fmt in formats:
        local_t = med[(fmt, "local")]
        row = "".join(f" {med[(fmt, s)] * 1e3:16.2f} {med[(fmt, s)] / local_t:5.2f}x"
                      for s in servers)
        best = min(med[(fmt, s)] for s in servers if s.startswith(last)) / local_t
        print(f"  {fmt:6s} {size[fmt] / 1e6:8.2f} {local_t * 1e3:14.2f}{row}  "
              f"{'ok' if best <= 1.3 else 'over the goal'}")
    print(f"  ('{last}' and '{last} http.client' are one server, read by httpx and by the "
          "standard library's http.client; a client's own read of the reply is in both)")
    print("  CPU time per request (client + server + solver processes; mean), against the "
          "in-process CPU time of plan + encode:")
    for fmt in formats:
        local_c = statistics.mean(cpu[(fmt, "local")])
        row = "".join(f"   {s}: {statistics.mean(cpu[(fmt, s)]) * 1e3:.1f} ms "
                      f"({statistics.mean(cpu[(fmt, s)]) / local_c:.2f}x)"
                      for s in servers if (fmt, s) in cpu)
        print(f"  {fmt:6s} in-process {local_c * 1e3:.1f} ms{row}")
    compute = _median_time(lambda: planner.plan(request), args.repeat)
    plan = planner.plan(request)
    print(f"  planner.plan alone: {compute * 1e3:.2f} ms")

    fast = _median_time(lambda: dump_plan_json(plan), args.repeat)
    pyd = _median_time(lambda: plan.model_dump_json(), args.repeat)
    enc = _median_time(lambda: json.dumps(jsonable_encoder(plan)).encode(),
                       max(3, args.repeat // 10))
    assert dump_plan_json(plan) == plan.model_dump_json().encode()
    print("JSON encoding of that plan, median:")
    print(f"  dump_plan_json (orjson, numpy)   {fast * 1e3:8.2f} ms")
    print(f"  model_dump_json (pydantic)       {pyd * 1e3:8.2f} ms   ({pyd / fast:5.1f}x slower)")
    print(f"  jsonable_encoder + json.dumps    {enc * 1e3:8.2f} ms   ({enc / fast:5.1f}x slower)")


# ============================================================================ scenarios

HOLD = {
    "contacts": [
        {"point": [-0.11, 0.0], "normal": [1.0, 0.0], "friction_coefficient": 0.5},
        {"point": [0.11, 0.0], "normal": [-1.0, 0.0], "friction_coefficient": 0.5},
    ],
    "force": [0.0, 4.2183], "moment": 0.0, "critical_force": 10.0, "backend": "closed-form",
}


def _paper() -> dict:
    return json.loads((ROOT / "examples" / "paper.json").read_text())


class Server:
    """A ``rolling-contacts serve`` on a free loopback port, measured with psutil."""

    def __init__(self, env: dict[str, str] | None = None, workers: int = 1,
                 wait: bool = True):
        import psutil

        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.t0 = time.perf_counter()
        self.proc = start_server(self.port, env, workers, wait)
        self.ps = psutil.Process(self.proc.pid)

    def procs(self):
        import psutil

        out = [self.ps]
        for p in self.ps.children(recursive=True):
            with contextlib.suppress(psutil.NoSuchProcess):
                if p.status() != psutil.STATUS_ZOMBIE:
                    out.append(p)
        return out

    def rss_mb(self) -> float:
        total = 0
        for p in self.procs():
            with contextlib.suppress(Exception):  # gone meanwhile
                total += p.memory_info().rss
        return total / 1e6

    def cpu_s(self) -> float:
        total = 0.0
        for p in self.procs():
            with contextlib.suppress(Exception):  # gone meanwhile
                t = p.cpu_times()
                total += t.user + t.system
        return total

    def threads(self) -> int:
        return sum(p.num_threads() for p in self.procs())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        t0 = time.perf_counter()
        self.proc.terminate()
        try:
            self.exit_code = self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.exit_code = self.proc.wait()
        self.stop_s = time.perf_counter() - t0


def _pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, round(q / 100 * (len(v) - 1)))]


def _load(url: str, clients: int, total: int, body: dict, path: str = "/v1/allocations"):
    """``total`` POSTs from ``clients`` concurrent keep-alive clients; latencies, errors, s."""
    import asyncio

    async def run():
        lat, errors = [], 0
        left = total
        limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
        async with httpx.AsyncClient(base_url=url, timeout=120, limits=limits) as c:
            async def one():
                nonlocal left, errors
                while left > 0:
                    left -= 1
                    t0 = time.perf_counter()
                    try:
                        r = await c.post(path, json=body)
                        ok = r.status_code == 200
                    except httpx.HTTPError:
                        ok = False
                    lat.append(time.perf_counter() - t0)
                    errors += not ok
            t0 = time.perf_counter()
            await asyncio.gather(*(one() for _ in range(clients)))
            return lat, errors, time.perf_counter() - t0

    return asyncio.run(run())


def scenario_load(args) -> None:
    """1, 8, 32 clients on 1 and 2 workers; then memory over 1000 requests."""
    print("small allocation (closed-form, 2 contacts), keep-alive clients, loopback")
    print(f"{'workers':>7} {'clients':>7} {'requests':>8} {'req/s':>8} {'p50 ms':>8} "
          f"{'p99 ms':>8} {'errors':>6}")
    for workers in (1, 2):
        with Server({"ROLLING_CONTACTS_SMALL_QUEUE": "64"}, workers=workers) as srv:
            _load(srv.url, 4, 40, HOLD)  # warm
            for clients in (1, 8, 32):
                n = 300 if clients == 1 else 600
                lat, errors, wall = _load(srv.url, clients, n, HOLD)
                print(f"{workers:7d} {clients:7d} {n:8d} {n / wall:8.1f} "
                      f"{_pct(lat, 50) * 1e3:8.2f} {_pct(lat, 99) * 1e3:8.2f} {errors:6d}",
                      flush=True)
    short = _paper()
    short["trajectory"] = {**short["trajectory"], "duration": 0.5, "rate": 100.0}
    with Server() as srv:
        _load(srv.url, 4, 40, HOLD)
        rss0 = srv.rss_mb()
        marks = []
        for k in range(10):  # 1000 requests: 500 allocations and 500 short plans
            _load(srv.url, 8, 50, HOLD)
            _load(srv.url, 8, 50, short, "/v1/plans")
            marks.append(srv.rss_mb())
        print(f"memory over 1000 requests (1 worker): RSS of server + solver processes "
              f"{rss0:.0f} MB before, after each 100: "
              f"{', '.join(f'{m:.0f}' for m in marks)} MB; growth {marks[-1] - rss0:+.1f} MB")


def scenario_starvation(args) -> None:
    """Small allocations while four clients flood the paper plan on qpsolvers:osqp."""
    import threading

    flood_body = {**_paper(), "backend": "qpsolvers:osqp"}
    with Server({"ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S": "60"}) as srv:
        _load(srv.url, 1, 20, HOLD)
        base, _, _ = _load(srv.url, 1, 100, HOLD)
        stop = threading.Event()
        statuses: dict[int, int] = {}

        def flood():
            with httpx.Client(base_url=srv.url, timeout=120) as c:
                while not stop.is_set():
                    try:
                        code = c.post("/v1/plans", json=flood_body).status_code
                    except httpx.HTTPError:
                        code = -1
                    statuses[code] = statuses.get(code, 0) + 1
                    if code == 503:
                        time.sleep(0.2)

        threads = [threading.Thread(target=flood, daemon=True) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(3)  # the flood is under way
        victim, errors, _ = _load(srv.url, 1, args.victims, HOLD)
        stop.set()
        print(f"victim (small allocation): idle p50 {_pct(base, 50) * 1e3:.2f} ms, "
              f"p99 {_pct(base, 99) * 1e3:.2f} ms; under the flood p50 "
              f"{_pct(victim, 50) * 1e3:.2f} ms, p99 {_pct(victim, 99) * 1e3:.2f} ms, "
              f"errors {errors}; p99 / idle p99 = {_pct(victim, 99) / _pct(base, 99):.2f}",
              flush=True)
        for t in threads:
            t.join(150)
        print(f"flood answers so far: {dict(sorted(statuses.items()))}")
        time.sleep(2)
        print(f"after the flood: {srv.threads()} threads in all server processes, "
              f"RSS {srv.rss_mb():.0f} MB")


def _watch(srv: Server, label: str, idle_rss: float) -> None:
    c0, t0 = srv.cpu_s(), time.perf_counter()
    out = []
    for at in (0.5, 1.0, 2.0):
        time.sleep(max(0.0, t0 + at - time.perf_counter()))
        c1 = srv.cpu_s()
        out.append(f"t+{at:g}s: CPU {c1 - c0:.2f} s used, RSS {srv.rss_mb() - idle_rss:+.0f} MB")
    print(f"  {label}: " + "; ".join(out) + f"; threads {srv.threads()}", flush=True)


def scenario_abandonment(args) -> None:
    """504s and clients that give up: does the work stop?"""
    slow = {**_paper(), "backend": "cvxpy:ECOS"}
    with Server({"ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S": "2"}) as srv:
        _load(srv.url, 1, 5, HOLD)
        time.sleep(1)
        rss0, thr0 = srv.rss_mb(), srv.threads()
        print(f"idle: RSS {rss0:.0f} MB, {thr0} threads (server + solver processes)")
        for k in range(3):
            t = time.perf_counter()
            r = httpx.post(f"{srv.url}/v1/plans", json=slow, timeout=120)
            print(f"  504 #{k + 1}: {r.status_code} after {time.perf_counter() - t:.2f} s")
            _watch(srv, "after the 504", rss0)
        for k in range(3):
            try:
                httpx.post(f"{srv.url}/v1/plans", json=slow, timeout=0.7)
            except httpx.HTTPError as exc:
                print(f"  abandoned #{k + 1}: client gave up ({type(exc).__name__})")
            _watch(srv, "after the client left", rss0)


def scenario_failures(args) -> None:
    """The issue's failure list, re-run one by one."""
    paper = _paper()
    with Server({"ROLLING_CONTACTS_SOLVER_TIME_LIMIT_S": "10"}) as srv:
        url = srv.url
        n = args.contacts
        big = {"contacts": [{"point": [float(k % 7) * 0.01, 0.0, 0.001 * k],
                             "normal": [0.0, 0.0, 1.0]} for k in range(n)],
               "force": [0.0, 0.0, 1.0], "moment": [0.0, 0.0, 0.0], "backend": "cvxpy:ECOS"}
        t = time.perf_counter()
        r = httpx.post(f"{url}/v1/allocations", json=big, timeout=120)
        print(f"{n}-contact 3D allocation on cvxpy:ECOS: {r.status_code}, RSS "
              f"{srv.rss_mb():.0f} MB, in "
              f"{(time.perf_counter() - t) * 1e3:.0f} ms: {r.text[:160]}")
        t = time.perf_counter()
        r = httpx.post(f"{url}/v1/comparisons", json={"plan": paper}, timeout=120)
        print(f"comparison without backends on 8001 samples: {r.status_code} in "
              f"{(time.perf_counter() - t) * 1e3:.0f} ms: {r.text[:200]}")
        r = httpx.post(f"{url}/v1/plans", json={**paper, "backend": "x" * 1_000_000},
                       timeout=60)
        print(f"1 MB backend name: {r.status_code}, error body {len(r.content)} bytes")
        r = httpx.get(f"{url}/healthz")
        sec = [h for h in ("content-security-policy", "x-content-type-options",
                           "x-frame-options", "referrer-policy", "x-request-id")
               if h in r.headers]
        print(f"security headers / request id on /healthz: {sec or 'none'}")
        for body in ({**paper, "external_wrench": []},
                     {"allocation": HOLD, "plan": paper},
                     {**HOLD, "reference_point": [0.0, 0.0, 0.0]}):
            path = "/v1/comparisons" if "allocation" in body else (
                "/v1/allocations" if "contacts" in body else "/v1/plans")
            r = httpx.post(f"{url}{path}", json=body, timeout=60)
            print(f"  {path} {list(body)[:3]}...: {r.status_code}")
        spec = httpx.get(f"{url}/openapi.json").json()["components"]["schemas"]
        print(f"spec: AllocationRequest oneOf: {'oneOf' in spec['AllocationRequest']}, "
              f"ComparisonRequest oneOf: {'oneOf' in spec['ComparisonRequest']}")
        # slow headers and stalled bodies
        socks = []
        for _ in range(20):
            s = socket.create_connection(("127.0.0.1", srv.port))
            s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
            socks.append(s)
        for _ in range(20):
            s = socket.create_connection(("127.0.0.1", srv.port))
            s.sendall(b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                      b"Content-Length: 8000000\r\n\r\n{" + b" " * 1_000_000)
            socks.append(s)
        time.sleep(1)
        rss_stalled = srv.rss_mb()
        t0 = time.perf_counter()
        closed = 0
        for s in socks:
            s.settimeout(max(0.1, 45 - (time.perf_counter() - t0)))
            with contextlib.suppress(TimeoutError, OSError):
                s.recv(100)  # an answer, or b"" when the server closed the connection
                closed += 1
            s.close()
        print(f"20 slow-header + 20 stalled 8 MB-body connections: RSS {rss_stalled:.0f} MB "
              f"while held; {closed} of 40 answered/closed by the server within "
              f"{time.perf_counter() - t0:.1f} s")
        t = time.perf_counter()
        srv.__exit__()
        print(f"SIGTERM: exit status {srv.exit_code} after {time.perf_counter() - t:.1f} s")
    # start-up: /healthz while the first POSTs arrive
    import threading

    srv = Server(wait=False)
    worst, stop = 0.0, threading.Event()

    def poster():
        while not stop.is_set():
            try:
                httpx.post(f"{srv.url}/v1/allocations", json=HOLD, timeout=30)
            except httpx.HTTPError:
                time.sleep(0.05)

    ts = [threading.Thread(target=poster, daemon=True) for _ in range(4)]
    for t in ts:
        t.start()
    ready_at = None
    t_start = time.perf_counter()
    answered = 0
    while time.perf_counter() - t_start < 60:
        t = time.perf_counter()
        try:
            httpx.get(f"{srv.url}/healthz", timeout=30)
            worst = max(worst, time.perf_counter() - t)
            answered += 1
            if ready_at is None and httpx.get(f"{srv.url}/readyz").status_code == 200:
                ready_at = time.perf_counter() - t_start
                break
        except httpx.HTTPError:
            time.sleep(0.05)
    stop.set()
    print(f"start-up under 4 clients POSTing: slowest of {answered} /healthz "
          f"{worst * 1e3:.0f} ms; /readyz 200 after "
          f"{ready_at if ready_at is None else round(ready_at, 1)} s from launch")
    srv.__exit__()


def scenario_cheap(args) -> None:
    """Cheap requests from one keep-alive client: req/s and p50, alternately per server."""
    global PYTHON_PATH
    trees = [("this tree", PYTHON_PATH)]
    if args.before:
        trees.insert(0, ("before", args.before))
    servers = {}
    try:
        for label, tree in trees:
            PYTHON_PATH, kept = tree, PYTHON_PATH
            servers[label] = Server({"ROLLING_CONTACTS_SMALL_QUEUE": "64"})
            PYTHON_PATH = kept
        lat: dict[str, list[float]] = {k: [] for k in servers}
        wall = dict.fromkeys(servers, 0.0)
        cpu = dict.fromkeys(servers, 0.0)  # CPU of the server process alone (not its solvers)

        def server_cpu(srv: Server) -> float:
            t = srv.ps.cpu_times()
            return t.user + t.system

        for srv in servers.values():
            _load(srv.url, 1, 30, HOLD)  # warm
        for k in range(args.batches):  # alternate batches of 50, so load drifts hit both
            for label in (list(servers) if k % 2 == 0 else list(servers)[::-1]):
                c0 = server_cpu(servers[label])
                got, errors, seconds = _load(servers[label].url, 1, 50, HOLD)
                cpu[label] += server_cpu(servers[label]) - c0
                assert errors == 0
                lat[label] += got
                wall[label] += seconds
    finally:
        for srv in servers.values():
            srv.__exit__()
    print(f"small allocation (closed-form, 2 contacts), 1 keep-alive client, "
          f"{args.batches} alternating batches of 50 per server")
    for label in servers:
        n = len(lat[label])
        print(f"  {label:10s} {n / wall[label]:7.1f} req/s   p50 {_pct(lat[label], 50) * 1e3:6.2f} ms"
              f"   p99 {_pct(lat[label], 99) * 1e3:6.2f} ms   server-process CPU "
              f"{cpu[label] / n * 1e3:5.2f} ms/request")


def scenario_plan_source(args) -> None:
    """The controller's HttpPlanSource against one httpx.post of JSON per plan (its old way)."""
    from controller.plan_source import HttpPlanSource
    from controller.simulate import PAPER_REQUEST
    from planner.models import Plan

    short = json.loads(json.dumps(PAPER_REQUEST))
    short["trajectory"]["duration"] = 0.3  # 31 samples: the client's share of the cost shows
    cases = [("a 0.3 s plan (31 samples)", short, 20), ("the paper plan (8001 samples)",
                                                       _paper(), 4)]
    with (Server() as srv, HttpPlanSource(srv.url, fmt="json") as as_json,
          HttpPlanSource(srv.url) as as_npz):
        for title, req, n in cases:
            def per_request(req=req) -> Plan:  # what HttpPlanSource did before it kept a client
                r = httpx.post(f"{srv.url}/v1/plans", json=req, timeout=120)
                return Plan.model_validate(r.json())

            ways = {"httpx.post per plan": per_request,
                    "HttpPlanSource json": lambda req=req: as_json.get_plan(req),
                    "HttpPlanSource npz": lambda req=req: as_npz.get_plan(req)}
            wall: dict[str, list[float]] = {k: [] for k in ways}
            cpu: dict[str, list[float]] = {k: [] for k in ways}
            for f in ways.values():
                f()  # warm
            for k in range(args.batches):  # alternate batches of n
                for name in (list(ways) if k % 2 == 0 else list(ways)[::-1]):
                    t, c = time.perf_counter(), time.process_time()
                    for _ in range(n):
                        ways[name]()
                    wall[name].append((time.perf_counter() - t) / n)
                    cpu[name].append((time.process_time() - c) / n)
            print(f"{title} over loopback, {args.batches} alternating batches of {n} "
                  "(medians per plan; client CPU is this process's)")
            base = statistics.median(wall["httpx.post per plan"])
            for name in ways:
                w, c = statistics.median(wall[name]), statistics.median(cpu[name])
                print(f"  {name:20s} wall {w * 1e3:7.2f} ms ({base / w:5.2f}x)   "
                      f"client CPU {c * 1e3:7.2f} ms")


_POOL_START = """
import json, psutil
from service.pool import Pool
if __name__ == "__main__":
    pool = Pool("small", 1, 1)
    pool.start()
    me = psutil.Process()
    cpu = {"forkserver": 0.0, "solver process": 0.0}
    for p in me.children(recursive=True):
        kind = ("forkserver" if "forkserver" in " ".join(p.cmdline()) else
                "solver process" if p.ppid() != me.pid else "")
        if kind:
            cpu[kind] += sum(p.cpu_times()[:2])
    pool.stop()
    print(json.dumps(cpu))
"""


def scenario_pool_start(args) -> None:
    """CPU of a solver pool's start-up (forkserver + one solver process), fresh interpreters."""
    import tempfile

    trees = {"this tree": None, **({"before": args.before} if args.before else {})}
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "pool_start.py"
        script.write_text(_POOL_START)
        for k in range(args.runs + 1):  # alternating; the first round warms the .pyc files
            for name in (list(trees) if k % 2 == 0 else list(trees)[::-1]):
                env = dict(os.environ)
                if trees[name]:
                    env["PYTHONPATH"] = os.pathsep.join([_shim(), trees[name]])
                out = subprocess.run([sys.executable, str(script)], env=env, cwd=tmp,
                                     capture_output=True, text=True, check=True).stdout
                if k:
                    runs[name].append(json.loads(out.splitlines()[-1]))
    print(f"solver pool start-up, CPU [s], median of {args.runs} alternating runs")
    base = runs["before" if args.before else "this tree"]
    for name, rows in runs.items():
        line = f"  {name:10s}"
        for kind in rows[0]:
            med = statistics.median(r[kind] for r in rows)
            ref = statistics.median(r[kind] for r in base)
            line += f"   {kind} {med:5.3f}" + (f" ({med / ref:4.2f}x)" if ref else "")
        print(line)


SCENARIOS = {"cheap": scenario_cheap, "pool_start": scenario_pool_start,
             "plan_source": scenario_plan_source, "load": scenario_load,
             "starvation": scenario_starvation,
             "abandonment": scenario_abandonment, "failures": scenario_failures}


def main(argv: list[str] | None = None) -> int:
    global PYTHON_PATH
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=30, help="calls per measurement (default 30)")
    p.add_argument("--url", help="latency: use a server already running there")
    p.add_argument("--scenario", default="latency",
                   choices=["latency", "all", *SCENARIOS], help="what to measure")
    p.add_argument("--python-path", help="run the servers from this source tree")
    p.add_argument("--before", metavar="DIR",
                   help="latency, pool_start: also run a server (a pool) from this source "
                        "tree (e.g. the code before a change, from git archive), timed "
                        "alternately with the other")
    p.add_argument("--pin", action="store_true",
                   help="latency: solver processes and the in-process baseline on CPU 0, "
                        "server processes and clients on CPU 1 (a quiet two-core machine "
                        "on a shared one, where the scheduler may put a producer and its "
                        "consumer on one CPU)")
    p.add_argument("--batches", type=int, default=6,
                   help="cheap: batches of 50 requests per server (default 6)")
    p.add_argument("--runs", type=int, default=7,
                   help="pool_start: alternating runs per tree (default 7)")
    p.add_argument("--victims", type=int, default=200,
                   help="starvation: small requests sent during the flood (default 200)")
    p.add_argument("--contacts", type=int, default=3000,
                   help="failures: contacts of the large allocation (default 3000)")
    args = p.parse_args(argv)
    PYTHON_PATH = args.python_path
    names = ["latency", *SCENARIOS] if args.scenario == "all" else [args.scenario]
    for name in names:
        print(f"== {name}", flush=True)
        latency(args) if name == "latency" else SCENARIOS[name](args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
