"""Linear scaling to 10^6 samples: time and memory per sample, as ratios (issue 13, goal 4).

Goal: ``closed-form`` and the batched backends within **1.3x** per sample from 10^3
to 10^6 samples, and below **1 KB/sample** of memory beyond the output.

Two paths are measured:

- **allocation**: ``Backend.solve`` on the allocation problem of the paper request
  (``examples/paper.json``, 8 s) sampled at the rate that gives N samples
  (``planner.planning.prepare(...).problem``): the arithmetic of the backend alone;
- **plan**: the whole ``planner.plan`` of that request (trajectory, resultant,
  contact plan, allocation, the arms, assembly), for ``closed-form`` (its circle
  path) and, with ``--plan-backends``, others; "one pass" is the same plan with the
  arms in one pass (``planning.ARM_CHUNK = None``) and the backend unchunked.

``--backends ""`` skips the allocation path. Each backend runs chunked (its default ``chunk_size``) and unchunked
(``chunk_size=None``: every sample in one pass or one stacked solver problem, as
before chunking), side by side in one process, interleaved round by round. Times are
CPU times (``time.process_time``: the 2 shared cores are oversubscribed, and wall
time then measures the other processes), medians over rounds; small sizes repeat
inside a round to at least ``MIN_CPU_S``. Sizes above 10^4 run in 3 rounds and each
case's largest size once (a 10^6 batched solve takes about a minute of CPU). The unchunked batched stacks are not run
at 10^6 (7.5 KB/sample: some 8 GB).

Memory per sample, beyond the output: one extra run per (backend, size) under
``tracemalloc`` (numpy's and Python's allocations; peak minus the nbytes of the
returned arrays) and the rise of the peak resident set (``VmHWM`` after writing 5 to
``/proc/self/clear_refs``), which also sees the solvers' own C allocations, minus
the output.

    python -m bench.bench_scaling [--sizes 1e3,1e4,1e5,1e6] [--rounds 5]
"""

from __future__ import annotations

import argparse
import ctypes
import functools
import gc
import json
import statistics
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel

import planner
from planner import objectives, planning
from planner.backends import get_backend
from planner.backends.base import Backend
from planner.force_problem import ForceProblem
from planner.force_solution import ForceSolution
from planner.models import PlanRequest
from planner.planning import prepare

ROOT = Path(__file__).resolve().parent.parent
TIME_GOAL = 1.3
MEMORY_GOAL = 1024.0  # [B/sample] beyond the output
MIN_CPU_S = 0.2  # repeat small runs within a round to at least this CPU time
BACKENDS = ("closed-form", "batched:osqp", "batched:clarabel")
UNCHUNKED_BATCHED_MAX = 100_000  # the single stack beyond this needs gigabytes


def paper_request(samples: int) -> dict[str, Any]:
    """The paper request (8 s) at the rate that gives ``samples`` samples."""
    doc = json.loads((ROOT / "examples" / "paper.json").read_text())
    doc["trajectory"]["rate"] = (samples - 1) / doc["trajectory"]["duration"]
    return doc


def unchunked(name: str) -> Backend:
    """The backend ``name`` with every sample in one pass or one stacked problem."""
    be = get_backend(name)
    return type(be)(chunk_size=None)  # type: ignore[call-arg]


def output_nbytes(obj: Any) -> int:
    """Bytes of the numpy arrays a solution or plan returns (its output)."""
    if isinstance(obj, np.ndarray):
        return obj.nbytes
    if isinstance(obj, (tuple, list)):
        return sum(output_nbytes(v) for v in obj)
    if isinstance(obj, dict):
        return sum(output_nbytes(v) for v in obj.values())
    if isinstance(obj, (ForceSolution, BaseModel)):  # a solution, a plan and its parts
        return sum(output_nbytes(v) for v in vars(obj).values())
    return 0


def _vm(field: str) -> int:
    """A field of /proc/self/status in bytes (VmRSS, VmHWM)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise KeyError(field)


def memory_per_sample(fn: Callable[[], Any], n: int) -> tuple[float, float]:
    """(tracemalloc peak, peak-RSS rise) of one call beyond its output [B/sample]."""
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)  # freed heap back to the system first
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        pass
    Path("/proc/self/clear_refs").write_text("5")  # reset VmHWM to the current RSS
    base = _vm("VmRSS")
    tracemalloc.start()
    out = fn()
    peak = tracemalloc.get_traced_memory()[1]
    rss = _vm("VmHWM") - base
    tracemalloc.stop()
    size = output_nbytes(out)
    return (peak - size) / n, (rss - size) / n


def cpu_time(fn: Callable[[], Any], reps: int) -> float:
    """CPU time of ``reps`` calls [s], garbage collector paused."""
    gc.collect()
    gc.disable()
    try:
        t = time.process_time()
        for _ in range(reps):
            fn()
        return (time.process_time() - t) / reps
    finally:
        gc.enable()


def _one_pass(request: PlanRequest, name: str) -> Any:
    """``planner.plan`` with the arms in one pass and the backend unchunked (as before).

    The steps of ``planner.planning.plan`` (the circle's closed form on ``closed-form``)
    with ``ARM_CHUNK = None`` and ``chunk_size=None``.
    """
    be = unchunked(name)
    saved = planning.ARM_CHUNK
    planning.ARM_CHUNK = None
    try:
        ctx = planning.prepare(request)
        sol = None
        if name == "closed-form":
            sol = planning.circle_allocation(ctx, be.tol(request.backend_options), be.version())
        if sol is None:
            sol = objectives.solve(be, ctx.problem, request.objective, request.backend_options)
        return planning.assemble(ctx, sol, name)
    finally:
        planning.ARM_CHUNK = saved


def _report(title: str, cases: dict[tuple[str, str], dict[int, Callable[[], Any]]],
            sizes: list[int], rounds: int) -> None:
    """Time every (label, mode) case at every size, interleaved, then print the table."""
    reps: dict[tuple[str, str, int], int] = {}
    times: dict[tuple[str, str, int], list[float]] = {}
    for key, by_size in cases.items():  # warm-up, and the repetitions per round
        for n, fn in by_size.items():
            t = time.process_time()
            fn()
            once = time.process_time() - t
            reps[(*key, n)] = max(1, int(MIN_CPU_S / max(once, 1e-6)))
            # a case's largest size runs once: that first run is its time
            times[(*key, n)] = [once / n] if n == max(by_size) else []
    for r in range(rounds):
        for key, by_size in cases.items():
            for n, fn in by_size.items():
                if n != max(by_size) and r < (rounds if n <= 10_000 else 3):
                    times[(*key, n)].append(cpu_time(fn, reps[(*key, n)]) / n)
    print(f"\n{title}: CPU time per sample [us], medians of {rounds} rounds up to 1e4, 3 above, one run at each largest size; memory "
          "beyond the output [B/sample] (tracemalloc / peak RSS)")
    head = "".join(f"{n:>10.0e}" for n in sizes)
    print(f"{'backend':18s} {'mode':10s}{head}  {'ratio':>7s}  goal {TIME_GOAL}x   "
          f"memory at {max(sizes):.0e}")
    for key, by_size in cases.items():
        label, mode = key
        us = {n: statistics.median(times[(*key, n)]) * 1e6 for n in by_size}
        row = "".join(f"{us[n]:10.2f}" if n in us else f"{'-':>10s}" for n in sizes)
        lo, hi = min(by_size), max(by_size)
        ratio = us[hi] / us[lo]
        verdict = "met" if ratio <= TIME_GOAL else "NOT met"
        tm, rss = memory_per_sample(by_size[hi], hi)
        mem_ok = "met" if max(tm, rss) < MEMORY_GOAL else "NOT met"
        print(f"{label:18s} {mode:10s}{row}  {ratio:6.2f}x  {verdict:8s} "
              f"{tm:7.0f} / {rss:7.0f}  < {MEMORY_GOAL:.0f} {mem_ok}"
              + (f"  (ratio {hi:.0e}/{lo:.0e})" if (lo, hi) != (sizes[0], sizes[-1]) else ""))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e3,1e4,1e5,1e6", help="sample counts, comma-separated")
    ap.add_argument("--rounds", type=int, default=5, help="rounds per median (>= 5)")
    ap.add_argument("--backends", default=",".join(BACKENDS), help="allocation backends")
    ap.add_argument("--plan-backends", default="closed-form", help="backends of the plan path")
    args = ap.parse_args(argv)
    sizes = sorted(int(float(s)) for s in args.sizes.split(","))

    names = [b for b in args.backends.split(",") if b]
    if names:
        problems: dict[int, ForceProblem] = {
            n: prepare(PlanRequest.model_validate(paper_request(n))).problem for n in sizes}
        cases: dict[tuple[str, str], dict[int, Callable[[], Any]]] = {}
        for name in names:
            for mode, be in (("chunked", get_backend(name)), ("unchunked", unchunked(name))):
                keep = [n for n in sizes if mode == "chunked" or name == "closed-form"
                        or n <= UNCHUNKED_BATCHED_MAX]
                cases[(name, mode)] = {n: (lambda be=be, p=problems[n]: be.solve(p))
                                       for n in keep}
        print("paper allocation problem sampled at N samples over 8 s; chunks: "
              + ", ".join(f"{n} {get_backend(n).chunk_size}"  # type: ignore[attr-defined]
                          for n in names))
        _report("allocation path (Backend.solve)", cases, sizes, args.rounds)
        del cases, problems
        gc.collect()

    plans = {n: PlanRequest.model_validate(paper_request(n)) for n in sizes}
    plan_cases: dict[tuple[str, str], dict[int, Callable[[], Any]]] = {}
    for name in (b for b in args.plan_backends.split(",") if b):
        plan_cases[(name, "plan")] = {n: functools.partial(planner.plan, plans[n], backend=name)
                                      for n in sizes}
        plan_cases[(name, "one pass")] = {
            n: functools.partial(_one_pass, plans[n], name) for n in sizes
            if name == "closed-form" or n <= UNCHUNKED_BATCHED_MAX}
    _report("plan path (planner.plan, the paper request at a high rate)", plan_cases, sizes,
            args.rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
