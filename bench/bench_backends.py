"""Per-sample backends against their solver called directly on the same data, as ratios.

Issue 13, goal 3: a per-sample backend within 3x of its solver driven directly
(set up once, updated per sample where the solver allows), ``qpsolvers:daqp``
under 39 us/sample (Drake's ``MathematicalProgram`` with OSQP and
``UpdateCoefficients``, the peer figure of the issue), and the cvxpy backends within
1.5x of cvxpy's own per-solve floor.

The problem is the paper plan's allocation (``planner.planning.prepare`` on
``examples/paper.json``), its first ``--samples`` samples (``--slow-samples`` for HiGHS,
SCS, ECOS and cvxpy). Each backend's time is the whole ``Backend.solve`` (statuses,
accuracy checks included); the direct solver's is the loop of its own calls on data
stacked beforehand, with the backend's settings (``direct_*``): daqp ``daqp.solve``;
OSQP, ProxQP, PIQP set up once and updated per sample; quadprog ``solve_qp``; Clarabel
a ``DefaultSolver`` per sample (its update was no faster); SCS ``scs.SCS`` per sample
(it cannot update A); ECOS ``ecos.solve`` on the SOCP qpsolvers builds, in load units;
HiGHS one ``Highs`` and ``passModel`` of prepared models.

qpsolvers rows: the thin path (the default backend), the generic path
(``QpsolversBackend(solver, thin=False)``, every sample through
``qpsolvers.solve_problem``, the "before") and the direct solver. cvxpy rows: the
backend, the old path (``CvxpyBackend(solver, thin=False)``), cvxpy's floor (a
hand-written loop of ``param.value = ...; Problem.solve`` on one parameterised problem,
:func:`cvxpy_floor`), the floor's parameter update and canonicalisation alone, and the
solver called directly (for context). All of a row run side by side in one process, in
alternation; medians of ``--repeat`` (>= 5) rounds, each ratio the median of the
rounds' ratios, printed against its goal.

    python -m bench.bench_backends [--samples 1000] [--slow-samples 200] [--repeat 5]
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
CVXPY_GOAL = 1.5
DRAKE_US = 39.0


def _rounds(fns: list[Callable[[], object]], repeat: int) -> tuple[list[float], list[float]]:
    """Return the median wall time [s] of each of ``fns`` and its median ratio to the last one.

    One warm-up each, then ``repeat`` rounds of all of them in turn, garbage collector
    paused: the load of the shared machine falls on all alike, and the ratios are taken
    round by round.
    """
    for f in fns:
        f()
    gc.collect()
    gc.disable()
    try:
        times: list[list[float]] = [[] for _ in fns]
        for _ in range(repeat):
            for f, ts in zip(fns, times, strict=True):
                t = time.perf_counter()
                f()
                ts.append(time.perf_counter() - t)
    finally:
        gc.enable()
    ref = times[-1]
    return ([statistics.median(ts) for ts in times],
            [statistics.median(a / b for a, b in zip(ts, ref, strict=True)) for ts in times])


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


def _stacked(problem: ForceProblem) -> tuple[np.ndarray, np.ndarray]:
    """[A; G] (N, m + p, n) and [b; h] (N, m + p), C-contiguous."""
    M = np.ascontiguousarray(np.concatenate([problem.A, problem.G], axis=1))
    return M, np.ascontiguousarray(np.concatenate([problem.b, problem.h], axis=1))


def direct_quadprog(problem: ForceProblem) -> Callable[[], np.ndarray]:
    """``quadprog.solve_qp(I, 0, -[A; G]^T, -[b; h], m)`` per sample (no set-up to keep)."""
    import quadprog

    n, m = problem.n, problem.A.shape[1]
    M, rhs = _stacked(problem)
    C = np.ascontiguousarray(-M.transpose(0, 2, 1))
    bb = -rhs
    P, a = np.eye(n), np.zeros(n)

    def run() -> np.ndarray:
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            out[i] = quadprog.solve_qp(P, a, C[i], bb[i], m)[0]
        return out

    return run


def direct_proxqp(problem: ForceProblem, settings: dict) -> Callable[[], np.ndarray]:
    """One ``proxqp.dense.QP``: ``init`` once, ``update`` (preconditioner too) + ``solve``."""
    from proxsuite import proxqp

    n, m, p = problem.n, problem.A.shape[1], problem.G.shape[1]
    lower, g = np.full(p, -1e20), np.zeros(n)

    def run() -> np.ndarray:
        qp = proxqp.dense.QP(n, m, p)
        for key, value in settings.items():
            setattr(qp.settings, key, value)
        qp.init(np.eye(n), g, problem.A[0], problem.b[0], problem.G[0], lower, problem.h[0])
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            if i:
                qp.update(A=problem.A[i], b=problem.b[i], C=problem.G[i], u=problem.h[i],
                          update_preconditioner=True)
            qp.solve()
            out[i] = qp.results.x
        return out

    return run


def direct_piqp(problem: ForceProblem, settings: dict) -> Callable[[], np.ndarray]:
    """One ``piqp.DenseSolver``: ``setup`` once, ``update`` + ``solve`` per sample."""
    import piqp

    n = problem.n
    A = [np.asfortranarray(a) for a in problem.A]
    G = [np.asfortranarray(g) for g in problem.G]
    c = np.zeros(n)

    def run() -> np.ndarray:
        solver = piqp.DenseSolver()
        for key, value in settings.items():
            setattr(solver.settings, key, value)
        solver.setup(np.eye(n), c, A[0], problem.b[0], G[0], None, problem.h[0], None, None)
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            if i:
                solver.update(A=A[i], b=problem.b[i], G=G[i], h_u=problem.h[i])
            solver.solve()
            out[i] = solver.result.x
        return out

    return run


def direct_clarabel(problem: ForceProblem, settings: dict) -> Callable[[], np.ndarray]:
    """``clarabel.DefaultSolver(I, 0, [A; G], [b; h], zero + nonnegative cones).solve()``.

    A new solver per sample: Clarabel's own ``update`` of A and b was no faster here
    (157 vs 134 us/sample), it re-equilibrates and refactors as a new solver does.
    """
    import clarabel
    import scipy.sparse as sp

    n, m, p = problem.n, problem.A.shape[1], problem.G.shape[1]
    M, rhs = _stacked(problem)
    mats = [sp.csc_matrix(M[i]) for i in range(problem.size)]
    cones = [clarabel.ZeroConeT(m), clarabel.NonnegativeConeT(p)]
    P, q = sp.eye(n, format="csc"), np.zeros(n)
    opts = clarabel.DefaultSettings()
    opts.verbose = False
    for key, value in settings.items():
        setattr(opts, key, value)

    def run() -> np.ndarray:
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            out[i] = clarabel.DefaultSolver(P, q, mats[i], rhs[i], cones, opts).solve().x
        return out

    return run


def direct_scs(problem: ForceProblem, settings: dict) -> Callable[[], np.ndarray]:
    """``scs.SCS({P: I, A: [A; G], b: [b; h], c: 0}, {z: m, l: p}).solve()`` per sample.

    SCS can update only b and c of a workspace; A changes from sample to sample here.
    """
    import scipy.sparse as sp
    import scs

    n, m, p = problem.n, problem.A.shape[1], problem.G.shape[1]
    M, rhs = _stacked(problem)
    data = [{"P": sp.eye(n, format="csc"), "A": sp.csc_matrix(M[i]), "b": rhs[i],
             "c": np.zeros(n)} for i in range(problem.size)]
    cone = {"z": m, "l": p}

    def run() -> np.ndarray:
        out = np.empty((problem.size, n))
        for i in range(problem.size):
            out[i] = scs.SCS(data[i], cone, verbose=False, **settings).solve()["x"]
        return out

    return run


def direct_ecos(problem: ForceProblem, settings: dict) -> Callable[[], np.ndarray]:
    """``ecos.solve`` per sample on the SOCP qpsolvers builds (``socp_from_qp``), load-scaled.

    ECOS has no workspace to keep; the SOCP data of every sample are built beforehand,
    in units of the load s (planner.backends.ecos_.load_scale), tolerances divided by s.
    """
    import ecos
    import scipy.sparse as sp
    from qpsolvers.solvers.ecos_ import socp_from_qp

    from planner.backends.ecos_ import load_scale, scaled_settings

    n = problem.n
    data = []
    for i in range(problem.size):
        s = load_scale(problem.b[i], problem.h[i])
        c, G, h, dims = socp_from_qp(np.eye(n), np.zeros(n), problem.G[i], problem.h[i] / s)
        A = sp.hstack([sp.csc_matrix(problem.A[i]), sp.csc_matrix((problem.A.shape[1], 1))],
                      format="csc")
        data.append((s, c, G, h, dims, A, problem.b[i] / s, scaled_settings(settings, s)))

    def run() -> np.ndarray:
        out = np.empty((problem.size, n))
        for i, (s, c, G, h, dims, A, b, opts) in enumerate(data):
            out[i] = s * ecos.solve(c, G, h, dims, A, b, verbose=False, **opts)["x"][:-1]
        return out

    return run


def direct_highs(problem: ForceProblem, settings: dict) -> Callable[[], np.ndarray]:
    """One ``highspy.Highs``: ``passModel`` of each sample's QP (built beforehand) + ``run``.

    HiGHS can change costs, bounds and coefficients in place, but ``passModel`` of a
    prepared model is its direct way to swap a whole QP; either way it refactors. Every
    sample is given its time limit anew (HiGHS's clock runs over all runs of one Highs).
    """
    import highspy

    from planner.backends.qpsolvers_ import _highs_model

    n = problem.n
    models = [_highs_model(highspy, np.eye(n), np.zeros(n), problem.G[i], problem.h[i],
                           problem.A[i], problem.b[i]) for i in range(problem.size)]
    h = highspy.Highs()
    for key, value in settings.items():
        h.setOptionValue(key, value)

    def run() -> np.ndarray:
        out = np.empty((problem.size, n))
        for i, model in enumerate(models):
            h.passModel(model)
            # HiGHS's clock runs over all runs of one Highs: the limit per sample, as the backend
            h.setOptionValue("time_limit", h.getRunTime() + settings["time_limit"])
            h.run()
            out[i] = h.getSolution().col_value
        return out

    return run


def cvxpy_floor(problem: ForceProblem, solver: str, options: BackendOptions,
                canonicalise_only: bool = False) -> Callable[[], np.ndarray]:
    """cvxpy's own per-solve floor: a hand-written loop on one parameterised problem.

    The problem the backend builds (``CvxpyBackend._build``: A x = b, G x <= h as
    Parameters, DPP), built and canonicalised once; per sample only ``param.value = ...``
    and ``Problem.solve`` with the backend's settings, warm start and (ECOS) load units.
    With ``canonicalise_only`` the solve is ``Problem.get_problem_data`` instead: the
    parameter update and canonicalisation part of the floor, without the solver.
    """
    from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend
    from planner.backends.ecos_ import load_scale, scaled_settings

    _, warm_ok, _, table = SOLVERS[solver]
    settings = table.build(options.tolerance or 1e-9, options, "cvxpy")
    prob, x, A, b, G, h, _, _, _ = CvxpyBackend(solver, thin=False)._build(problem)
    scale = [load_scale(problem.b[i], problem.h[i]) if solver == "ECOS" else 1.0
             for i in range(problem.size)]
    opts = [scaled_settings(settings, s) if s != 1.0 else settings for s in scale]
    warm = bool(options.warm_start and warm_ok)

    def run() -> np.ndarray:
        out = np.empty((problem.size, problem.n))
        for i in range(problem.size):
            s = scale[i]
            A.value, b.value = problem.A[i], problem.b[i] / s
            G.value, h.value = problem.G[i], problem.h[i] / s
            if canonicalise_only:
                prob.get_problem_data(solver, solver_opts=opts[i])
                continue
            prob.solve(solver=solver, warm_start=warm and i > 0, **opts[i])
            out[i] = x.value * s
        return out

    return run


def _directs(problem: ForceProblem, options: BackendOptions) -> dict[str, tuple[str, Callable]]:
    """Each installed solver driven directly: (label, loop over the samples)."""
    import qpsolvers

    from planner.backends.qpsolvers_ import SETTINGS

    tol = options.tolerance or 1e-9

    def native(name: str) -> dict:
        return SETTINGS[name].build(tol, options, "qpsolvers")

    makers = {
        "daqp": ("daqp.solve", lambda: direct_daqp(problem)),
        "osqp": ("OSQP setup once + update", lambda: direct_osqp(problem, options)),
        "quadprog": ("quadprog.solve_qp", lambda: direct_quadprog(problem)),
        "proxqp": ("proxqp init once + update", lambda: direct_proxqp(problem, native("proxqp"))),
        "piqp": ("piqp setup once + update", lambda: direct_piqp(problem, native("piqp"))),
        "clarabel": ("clarabel.DefaultSolver", lambda: direct_clarabel(problem,
                                                                      native("clarabel"))),
        "scs": ("scs.SCS + solve", lambda: direct_scs(problem, native("scs"))),
        "ecos": ("ecos.solve (load units)", lambda: direct_ecos(problem, native("ecos"))),
        "highs": ("Highs passModel + run", lambda: direct_highs(problem, native("highs"))),
    }
    return {k: (label, make()) for k, (label, make) in makers.items()
            if k in qpsolvers.available_solvers}


def main(argv: list[str] | None = None) -> int:
    import cvxpy as cp

    from planner.backends.cvxpy_ import SOLVERS, CvxpyBackend
    from planner.backends.qpsolvers_ import THIN

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000, help="samples for the fast solvers")
    ap.add_argument("--slow-samples", type=int, default=200,
                    help="samples for HiGHS, SCS, ECOS and the cvxpy backends")
    ap.add_argument("--repeat", type=int, default=5, help="runs per median (>= 5)")
    args = ap.parse_args(argv)
    req = PlanRequest.model_validate(json.loads((ROOT / "examples" / "paper.json").read_text()))
    full = prepare(req).problem
    options = req.backend_options
    fast = full.subset(slice(0, min(args.samples, full.size)))
    slow = full.subset(slice(0, min(args.slow_samples, full.size)))
    directs = {"fast": _directs(fast, options), "slow": _directs(slow, options)}
    print(f"paper allocation, n = {full.n}; {fast.size} samples (daqp, OSQP, quadprog, ProxQP, "
          f"PIQP, Clarabel), {slow.size} (HiGHS, SCS, ECOS, cvxpy); medians of {args.repeat} "
          "alternating rounds")
    print("\nqpsolvers backends vs the solver driven directly (goal: thin <= 3x)")
    print(f"{'backend':18s} {'thin':>8s} {'generic':>8s} {'direct':>8s} us/sample   "
          f"{'thin/direct':>11s} {'generic/direct':>14s}  direct = ")
    for solver, (label, direct) in directs["fast"].items():
        problem = fast
        if solver in ("highs", "scs", "ecos"):
            problem, (label, direct) = slow, directs["slow"][solver]
        N = problem.size
        generic = QpsolversBackend(solver, thin=False)
        fns: list[Callable[[], object]] = [lambda g=generic, pb=problem: g.solve(pb, options)]
        if solver in THIN:
            thin = get_backend(f"qpsolvers:{solver}")
            fns.insert(0, lambda t=thin, pb=problem: t.solve(pb, options))
            gap = float(np.nanmax(np.abs(thin.solve(problem, options).x - direct())))
        else:
            gap = float(np.nanmax(np.abs(generic.solve(problem, options).x - direct())))
        times, ratios = _rounds([*fns, direct], args.repeat)
        us = [t / N * 1e6 for t in times]
        if solver in THIN:
            t_thin, r_thin = f"{us[0]:8.1f}", ratios[0]
            verdict = f"{r_thin:10.2f}x {'met' if r_thin <= GOAL else 'NOT met':7s}"
        else:
            t_thin, verdict = f"{'-':>8s}", f"{'(no thin)':>18s}"
        r_gen = ratios[-2]
        print(f"qpsolvers:{solver:8s} {t_thin} {us[-2]:8.1f} {us[-1]:8.1f}            {verdict} "
              f"{r_gen:13.2f}x {'met' if r_gen <= GOAL else '   '}  {label}  "
              f"(max |dx| {gap:.1e} N)")
        if solver == "daqp":
            print(f"{'':18s} vs the Drake peer {DRAKE_US:.0f} us/sample: {us[0] / DRAKE_US:.2f}x "
                  f"({'met' if us[0] < DRAKE_US else 'NOT met'})")
    print(f"\ncvxpy backends vs cvxpy's own floor (goal: backend <= {CVXPY_GOAL}x the floor: "
          "param.value = ...; Problem.solve, one parameterised problem)")
    print(f"{'backend':16s} {'backend':>8s} {'old':>8s} {'floor':>8s} {'canon':>8s} "
          f"{'direct':>8s} us/sample  {'backend/floor':>13s} {'old/floor':>9s} "
          f"{'canon/floor':>11s} {'backend/direct':>14s}")
    installed = set(cp.installed_solvers())
    for solver in (s for s in SOLVERS if s in installed):
        label, direct = directs["slow"][solver.lower()]
        N = slow.size
        be, old = get_backend(f"cvxpy:{solver}"), CvxpyBackend(solver, thin=False)
        floor = cvxpy_floor(slow, solver, options)
        canon = cvxpy_floor(slow, solver, options, canonicalise_only=True)
        gap = float(np.nanmax(np.abs(be.solve(slow, options).x - floor())))
        times, ratios = _rounds([lambda be=be: be.solve(slow, options),
                                 lambda old=old: old.solve(slow, options), canon, direct, floor],
                                args.repeat)
        b_us, o_us, c_us, d_us, f_us = (t / N * 1e6 for t in times)
        r_be, r_old, r_canon, _, _ = ratios
        print(f"cvxpy:{solver:10s} {b_us:8.1f} {o_us:8.1f} {f_us:8.1f} {c_us:8.1f} {d_us:8.1f}"
              f"            {r_be:12.2f}x {'met' if r_be <= CVXPY_GOAL else 'NOT met'} "
              f"{r_old:8.2f}x {r_canon:10.2f}x {b_us / d_us:13.1f}x  direct = {label} "
              f"(max |dx| vs floor {gap:.1e} N)")
    print("old = CvxpyBackend(thin=False): a new problem per call (built and canonicalised "
          "again), each sample checked as solved;\ncanon = the floor's parameter update and "
          "canonicalisation alone (Problem.get_problem_data per sample).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
