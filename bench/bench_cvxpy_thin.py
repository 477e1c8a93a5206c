"""The cvxpy backends' thin path: structures kept, and Parameter values set, before and after.

1. How many problem structures a backend keeps canonicalised: 8 (before) against 32.

``CvxpyBackend`` keeps its parameterised cvxpy problem per structure (shapes, whether
there is a linear cost) and per thread, the ``CACHED_STRUCTURES`` most recently used
(planner/backends/cvxpy_.py); a structure that is not kept is canonicalised again
(about 10 ms). A sweep of mixed problems, such as bench/bench_agreement.py's (2D and
3D, 2-8 contacts, with and without a normal-force floor: 17 structures in the 40-problem
subset of tests/planner/test_agreement.py), cycles through more than 8 and kept
recanonicalising. Both limits are run here in one process, alternating, on the same
problems solved in the same order on a fresh backend; the answers must be bit for bit
the same (a kept problem is the problem that would be rebuilt).

"""

from __future__ import annotations

import copy
import time
import warnings

import numpy as np

from bench.bench_agreement import cases
from planner.backends import cvxpy_
from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend
from planner.models import PlanRequest
from planner.paper import paper_request
from planner.planning import prepare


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
    _assign_table()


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


def _setter(param, value) -> None:
    """The baseline: cvxpy's own value setter."""
    param.value = value


def _assign_problems():
    req = copy.deepcopy(paper_request())
    req["trajectory"].update(duration=1.0, rate=1000.0)
    out = {"paper, 1001 samples": prepare(PlanRequest.model_validate(req)).problem}
    for c in cases(40, 0, seed=3):
        key = f"3D, {c.contacts} contacts, 200"
        if c.dim == 3 and c.contacts in (3, 6) and key not in out:
            out[key] = c.problem("exact").subset(np.zeros(200, int))
    return out


def _assign_table(repeat: int = 3) -> None:
    print("\nParameter values per sample; ratio = setter / _assign (higher is better)")
    print(f"{'backend':14s} {'problem':24s} {'setter ms':>10s} {'_assign ms':>11s} {'ratio':>6s}"
          f" {'identical':>9s}")
    problems = _assign_problems()
    current = cvxpy_._assign
    for solver in sorted(SOLVERS):
        be = CvxpyBackend(solver)
        for name, prob in problems.items():
            if not SOLVERS[solver][0] and prob.C.shape[1]:
                continue  # OSQP takes no second-order cones
            be.solve(prob)  # canonicalised once, outside the timing
            times = {}
            sols = {}
            for label, fn in (("setter", _setter), ("assign", current)):
                cvxpy_._assign = fn
                try:
                    ts = []
                    for _ in range(repeat):
                        t = time.process_time()
                        sols[label] = be.solve(prob)
                        ts.append(time.process_time() - t)
                finally:
                    cvxpy_._assign = current
                times[label] = float(np.median(ts))
            same = _same([sols["setter"]], [sols["assign"]])
            print(f"cvxpy:{solver:8s} {name:24s} {times['setter'] * 1e3:10.1f}"
                  f" {times['assign'] * 1e3:11.1f} {times['setter'] / times['assign']:6.2f}"
                  f" {same!s:>9s}")


if __name__ == "__main__":
    main()
