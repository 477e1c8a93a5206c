"""Planning speed on the paper's trajectory (8 s at 1 kHz, 8001 samples), as ratios.

Baseline: the same plan with force allocation by ``cvxpy:CLARABEL`` (a
parameterised problem built once and re-solved per sample), timed in the same
process. Each contender plans the whole trajectory through ``planner.plan``
(resultant, contact planning, allocation, plan assembly); the allocation alone
is also timed on the identical ForceProblem, since that is where the backends
differ. Medians of repeated runs; the baseline runs once (it takes seconds).

    python -m bench.bench_planner [--quick]
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import time
from pathlib import Path

import planner
from planner.backends import get_backend
from planner.models import PlanRequest
from planner.planning import prepare

ROOT = Path(__file__).resolve().parent.parent


def _median_time(fn, repeat: int) -> float:
    """Median wall time of ``repeat`` calls after one warm-up, with the garbage collector
    paused (the baseline's seconds of allocations otherwise land in the fast runs)."""
    fn()
    gc.collect()
    gc.disable()
    try:
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
    finally:
        gc.enable()
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 2 s trajectory instead of 8 s")
    args = ap.parse_args(argv)
    request = json.loads((ROOT / "examples" / "paper.json").read_text())
    if args.quick:
        request["trajectory"]["duration"] = 2.0
    req = PlanRequest.model_validate(request)
    n = req.trajectory.sample_count()
    planner.plan(req)  # imports, caches
    ctx = prepare(req)

    contenders = ["closed-form", "batched:osqp", "batched:clarabel", "qpsolvers:daqp",
                  "qpsolvers:quadprog"]
    baseline = "cvxpy:CLARABEL"
    print(f"paper trajectory: {n} samples; baseline {baseline} per-sample loop, same process")
    be = get_backend(baseline)
    t = time.perf_counter()
    planner.plan(req, backend=baseline)
    t_base_plan = time.perf_counter() - t
    t = time.perf_counter()
    be.solve(ctx.problem, req.backend_options)
    t_base_alloc = time.perf_counter() - t
    print(f"{'backend':22s} {'plan [ms]':>12s} {'speed-up':>10s} {'allocation [ms]':>16s} {'speed-up':>10s}")
    print(f"{baseline:22s} {1e3 * t_base_plan:12.1f} {'1x':>10s} {1e3 * t_base_alloc:16.1f} {'1x':>10s}")
    for name in contenders:
        b = get_backend(name)
        repeat = 50 if name == "closed-form" else 3
        t_plan = _median_time(lambda: planner.plan(req, backend=name), repeat)
        t_alloc = _median_time(lambda: b.solve(ctx.problem, req.backend_options), repeat)
        print(f"{name:22s} {1e3 * t_plan:12.2f} {t_base_plan / t_plan:9.0f}x "
              f"{1e3 * t_alloc:16.2f} {t_base_alloc / t_alloc:9.0f}x")
    # the circle's fast path (planner.planning.circle_allocation) vs the general allocation
    # (build the ForceProblem, solve it with closed-form) on the same plan
    from planner.planning import assemble

    cf = get_backend("closed-form")

    def general() -> None:
        c = prepare(req)
        assemble(c, cf.solve(c.problem, req.backend_options), cf.name)

    t_fast = _median_time(lambda: planner.plan(req), 20)
    t_general = _median_time(general, 20)
    print(f"closed-form plan: circle fast path {1e3 * t_fast:.2f} ms, general allocation "
          f"{1e3 * t_general:.2f} ms ({t_general / t_fast:.2f}x)")
    print("targets: closed-form >= 1000x, a batched backend >= 20x (whole plan)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
