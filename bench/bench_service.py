"""Benchmark of the HTTP service: ``python -m bench.bench_service [--repeat N]``.

1. Latency of POST /v1/plans for the paper scenario (examples/paper.json, 8001
   samples) from one client against a running ``rolling-contacts serve`` on a
   loopback port, median over N calls (the full response body is read, not
   parsed), next to the planner's own compute time ``planner.plan`` measured in
   this process. Issue 4 asks for a median within 2x the compute time + 5 ms.
2. JSON encoding of the resulting plan: ``dump_plan_json`` (orjson on the numpy
   columns) against pydantic's ``model_dump_json`` and FastAPI's
   ``jsonable_encoder`` + ``json.dumps``.

Prints ratios measured side by side; never fails on a slow machine.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent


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


def start_server(port: int) -> subprocess.Popen:
    exe = Path(sys.executable).parent / "rolling-contacts"
    proc = subprocess.Popen(
        [str(exe), "serve", "--port", str(port), "--log-level", "warning"],
        env=os.environ.copy(), stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise SystemExit("bench_service: the server did not become ready")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=30, help="calls per measurement (default 30)")
    p.add_argument("--url", help="use a server already running there instead of starting one")
    args = p.parse_args(argv)

    from fastapi.encoders import jsonable_encoder

    import planner
    from planner.models import dump_plan_json

    request = json.loads((ROOT / "examples" / "paper.json").read_text())
    body = json.dumps(request).encode()

    proc = None
    url = args.url
    if url is None:
        port = _free_port()
        proc = start_server(port)
        url = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=url, timeout=60) as client:
            def call():
                r = client.post("/v1/plans", content=body,
                                headers={"content-type": "application/json"})
                r.read()
                assert r.status_code == 200, r.text[:300]
                return r

            size = len(call().content)
            for _ in range(3):  # warm the server's caches and the connection
                call()
            http = _median_time(call, args.repeat)
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=10)

    planner.plan(request)  # warm: imports, spline set-up
    compute = _median_time(lambda: planner.plan(request), args.repeat)
    plan = planner.plan(request)
    budget = 2 * compute + 0.005
    print(f"POST /v1/plans, paper scenario ({len(plan.t)} samples, {size / 1e6:.2f} MB reply), "
          f"median of {args.repeat}:")
    print(f"  HTTP round trip, one client      {http * 1e3:8.2f} ms")
    print(f"  planner.plan in process          {compute * 1e3:8.2f} ms")
    print(f"  ratio HTTP / compute             {http / compute:8.2f}x")
    print(f"  within 2x + 5 ms ({budget * 1e3:.2f} ms):  {'yes' if http <= budget else 'NO'}")

    fast = _median_time(lambda: dump_plan_json(plan), args.repeat)
    pyd = _median_time(lambda: plan.model_dump_json(), args.repeat)
    enc = _median_time(lambda: json.dumps(jsonable_encoder(plan)).encode(),
                       max(3, args.repeat // 10))
    assert dump_plan_json(plan) == plan.model_dump_json().encode()
    print("JSON encoding of that plan, median:")
    print(f"  dump_plan_json (orjson, numpy)   {fast * 1e3:8.2f} ms")
    print(f"  model_dump_json (pydantic)       {pyd * 1e3:8.2f} ms   ({pyd / fast:5.1f}x slower)")
    print(f"  jsonable_encoder + json.dumps    {enc * 1e3:8.2f} ms   ({enc / fast:5.1f}x slower)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
