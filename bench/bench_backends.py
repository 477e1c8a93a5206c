"""Per-sample backends against their solver called directly on the same data, as ratios.

Issue 13, goal 3: a per-sample backend within 3x of its solver driven directly
(set up once, updated per sample where the solver allows), and ``qpsolvers:daqp``
under 39 us/sample (Drake's ``MathematicalProgram`` with OSQP and
``UpdateCoefficients``, the peer figure of the issue).

The problem is the paper plan's allocation (``planner.planning.prepare`` on
``examples/paper.json``), its first ``--samples`` samples. Each backend's time is the
whole ``Backend.solve`` (statuses, accuracy checks included); the direct solver's
is the loop of its own calls on data stacked beforehand:

- daqp: ``daqp.solve(H, f, [G; A], [h; b], -1e30, sense)`` per sample;
- OSQP: one ``osqp.OSQP().setup`` on the union sparsity pattern of ``[G; A]``, then
  ``update(q, l, u, Ax)`` and ``solve`` per sample, with the backend's settings.

Both run side by side in one process, in alternation; medians of ``--repeat`` (>= 5)
rounds, the ratio being the median of the rounds' ratios. The rows
``(qpsolvers)`` are the same backends with ``thin=False`` (every sample through
``qpsolvers.solve_problem``, as before the thin paths), for the before/after ratio.

    python -m bench.bench_backends [--samples 2000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import time
from collections.abc import Callable
from ctypes import c_int
from pathlib import Path

import numpy as np

from planner.backends import get_backend
from planner.backends.osqp_ import SETTINGS as OSQP_SETTINGS
from planner.backends.qpsolvers_ import QpsolversBackend
from planner.force_problem import ForceProblem
from planner.models import BackendOptions, PlanRequest
from planner.planning import prepare

ROOT = Path(__file__).resolve().parent.parent
GOAL = 3.0
DRAKE_US = 39.0


def _paired_medians(a: Callable[[], object], b: Callable[[], object], repeat: int
                    ) -> tuple[float, float, float]:
    """Medians of a's and b's wall times [s] and of their ratio, timed in alternation.

    One warm-up each, then ``repeat`` rounds of a then b, garbage collector paused: the
    load of the shared machine falls on both alike, and the ratio is taken round by round.
    """
    a()
    b()
    gc.collect()
    gc.disable()
    try:
        ta, tb = [], []
        for _ in range(repeat):
            t = time.perf_counter()
            a()
            ta.append(time.perf_counter() - t)
            t = time.perf_counter()
            b()
            tb.append(time.perf_counter() - t)
    finally:
        gc.enable()
    return (statistics.median(ta), statistics.median(tb),
            statistics.median(x / y for x, y in zip(ta, tb, strict=True)))


def direct_daqp(problem: ForceProblem) -> Callable[[], np.ndarray]:
    """daqp's own ``solve`` per sample on [G; A] x <= [h; b] (equalities by sense 5)."""
    import daqp

    n, p, m = problem.n, problem.G.shape[1], problem.A.shape[1]
    H = np.eye(n)
    f = np.zeros(n)
    M = np.ascontiguousarray(np.concatenate([problem.G, problem.A], axis=1))
    bu = np.ascontiguousarray(np.concatenate([problem.h, problem.b], axis=1))
    bl = np.full(p + m, -1e30)
    sense = np.zeros(p + m, dtype=c_int)
    sense[p:] = 5

    def run() -> np.ndarray:
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            x, _, _, _ = daqp.solve(H, f, M[i], bu[i], bl, sense.copy())
            out[i] = x
        return out

    return run


def direct_osqp(problem: ForceProblem, options: BackendOptions) -> Callable[[], np.ndarray]:
    """OSQP set up once on the union sparsity pattern of [G; A], updated per sample."""
    import osqp
    import scipy.sparse as sp

    n, p, m = problem.n, problem.G.shape[1], problem.A.shape[1]
    M = np.concatenate([problem.G, problem.A], axis=1)  # (N, p + m, n)
    mask = np.any(M != 0.0, axis=0)
    rows, cols = np.nonzero(mask.T)  # column-major: CSC order
    cols, rows = rows, cols
    # (N, nnz) in CSC order; C-contiguous rows: OSQP reads update(Ax=...) as raw memory
    values = np.ascontiguousarray(M[:, rows, cols])
    rows = rows.astype(np.int32)
    indptr = np.r_[0, np.cumsum(np.bincount(cols, minlength=n))].astype(np.int32)
    l_all = np.concatenate([np.full((problem.size, p), -np.inf), problem.b], axis=1)
    u_all = np.concatenate([problem.h, problem.b], axis=1)
    settings = OSQP_SETTINGS.build(options.tolerance or 1e-9, options, "native")

    def run() -> np.ndarray:
        s = osqp.OSQP()
        # a copy: OSQP scales the matrix it is given in place
        A0 = sp.csc_matrix((values[0].copy(), rows, indptr), shape=(p + m, n))
        s.setup(P=sp.eye(n, format="csc"), q=np.zeros(n), A=A0, l=l_all[0], u=u_all[0],
                **settings)
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            s.update(l=l_all[i], u=u_all[i], Ax=values[i])
            out[i] = s.solve().x
        return out

    return run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000, help="samples of the paper plan")
    ap.add_argument("--repeat", type=int, default=5, help="runs per median (>= 5)")
    args = ap.parse_args(argv)
    req = PlanRequest.model_validate(json.loads((ROOT / "examples" / "paper.json").read_text()))
    problem = prepare(req).problem
    problem = problem.subset(slice(0, min(args.samples, problem.size)))
    N, options = problem.size, req.backend_options
    pairs = [("qpsolvers:daqp", "daqp.solve", direct_daqp(problem)),
             ("qpsolvers:osqp", "OSQP setup once + update", direct_osqp(problem, options))]
    print(f"paper allocation, {N} samples, n = {problem.n}, medians of {args.repeat}")
    print(f"{'backend':30s} {'us/sample':>10s} {'direct':>28s} {'us/sample':>10s} "
          f"{'ratio':>7s}  goal")
    rows = [(name, get_backend(name), label, direct) for name, label, direct in pairs]
    # before the thin paths: the same backends with every sample through qpsolvers
    rows += [(f"{name} (qpsolvers)", QpsolversBackend(name.split(":")[1], thin=False), label,
              direct) for name, label, direct in pairs]
    for name, be, label, direct in rows:
        ref = direct()
        sol = be.solve(problem, options)
        gap = float(np.nanmax(np.abs(sol.x - ref)))
        t_be, t_direct, ratio = _paired_medians(lambda be=be: be.solve(problem, options),
                                                direct, args.repeat)
        t_be, t_direct = t_be / N * 1e6, t_direct / N * 1e6
        print(f"{name:30s} {t_be:10.1f} {label:>28s} {t_direct:10.1f} {ratio:6.2f}x  "
              f"<= {GOAL:.0f}x {'met' if ratio <= GOAL else 'NOT met'}  (max |dx| {gap:.1e} N)")
        if name == "qpsolvers:daqp":
            print(f"{'':30s} vs the Drake peer {DRAKE_US:.0f} us/sample: "
                  f"{t_be / DRAKE_US:.2f}x ({'met' if t_be < DRAKE_US else 'NOT met'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
