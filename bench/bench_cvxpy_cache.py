"""How many problem structures a cvxpy backend keeps canonicalised: 8 (before) against 32.

``CvxpyBackend`` keeps its parameterised cvxpy problem per structure (shapes, whether
there is a linear cost) and per thread, the ``CACHED_STRUCTURES`` most recently used
(planner/backends/cvxpy_.py); a structure that is not kept is canonicalised again
(about 10 ms). A sweep of mixed problems, such as bench/bench_agreement.py's (2D and
3D, 2-8 contacts, with and without a normal-force floor: 17 structures in the 40-problem
subset of tests/planner/test_agreement.py), cycles through more than 8 and kept
recanonicalising. Both limits are run here in one process, alternating, on the same
problems solved in the same order on a fresh backend; the answers must be bit for bit
the same (a kept problem is the problem that would be rebuilt).

    python -m bench.bench_cvxpy_cache
"""

from __future__ import annotations

import time
import warnings

from bench.bench_agreement import cases
from planner.backends import cvxpy_
from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend


def _sweep(solver: str, limit: int, problems, passes: int):
    """Solve ``problems`` ``passes`` times on a fresh backend keeping ``limit`` structures."""
    saved = cvxpy_.CACHED_STRUCTURES
    cvxpy_.CACHED_STRUCTURES = limit
    try:
        be = CvxpyBackend(solver)
        t = time.process_time()
        out = [be.solve(p) for _ in range(passes) for p in problems]
        return time.process_time() - t, out
    finally:
        cvxpy_.CACHED_STRUCTURES = saved


def _same(a, b) -> bool:
    return all(x.x.tobytes() == y.x.tobytes() and list(x.status) == list(y.status)
               for x, y in zip(a, b, strict=True))


def main() -> None:
    warnings.simplefilter("ignore")  # cvxpy's "solution may be inaccurate" on hard cases
    case_list = cases(20, 20, seed=7)
    for passes in (1, 2):
        _table(case_list, passes)


def _table(case_list, passes: int) -> None:
    print(f"{len(case_list)} problems (tests/planner/test_agreement.py's subset), {passes} passes;"
          " ratio = 8 kept / 32 kept (higher is better)")
    print(f"{'backend':14s} {'8: ms/problem':>14s} {'32: ms/problem':>15s} {'ratio':>6s}"
          f" {'identical':>9s}")
    for solver in sorted(SOLVERS):
        socp = SOLVERS[solver][0]
        problems = [c.problem("exact" if (c.dim == 2 or socp) else "pyramid") for c in case_list]
        t8, a = _sweep(solver, 8, problems, passes)
        t32, b = _sweep(solver, 32, problems, passes)
        n = len(problems) * passes
        print(f"cvxpy:{solver:8s} {t8 / n * 1e3:14.2f} {t32 / n * 1e3:15.2f} {t8 / t32:6.2f}"
              f" {_same(a, b)!s:>9s}")


if __name__ == "__main__":
    main()
