"""What an allocation optimises among the balanced forces in the cones: three objectives.

All three keep the constraints of :mod:`planner.force_problem`: balance (Eqs. (29)-(30)),
the cones (Eqs. (15)-(16)), the lower bound on each normal force and, for two contacts,
f_cc >= f_cc^d (Eqs. (19), (33)-(34)). They differ in which of those forces they pick.

``min_norm``
    minimise 1/2 sum_k |f_k|^2: the smallest internal force that meets the bounds
    (Eq. (18); see :mod:`planner.force_problem`). The forces sit on a cone edge whenever
    a cone binds.

``max_margin``
    maximise the smallest friction margin, with the margin of contact k the angle left
    between its force and the edge of its cone:

        margin_k = atan(mu_k) - alpha_k,   alpha_k = atan(|f_k - (f_k.n_k) n_k| / f_k.n_k)

    [rad], the friction angle alpha_k of Section 4 and Figure 9(b) (``friction_margin``
    of a plan is the same quantity). Among the forces that reach the largest smallest
    margin, the one of least norm is returned (a unique answer on every backend).

    Why this margin. Section 4: "in order to minimize the tendency to slip it is
    necessary to minimize the maximum frictional angle ... when the two friction
    angles are equal, and further, made equal to zero. In other words, f_i should be
    along the normal n_i". The angle is scale-free: squeezing harder does not change
    it. A margin in newtons (the distance mu f_n - |f_t| to the cone's surface) grows
    without bound with the squeeze of any force-closure grasp; it needs upper bounds
    on the normal forces and then pushes them onto those bounds. In the planar
    two-contact case at the planned contacts of Eqs. (31)-(34) that would squeeze to
    the bound instead of returning the paper's forces, f_i along n_i with
    f_1.e12 = f_cc^d; the angle margin returns exactly those (both margins equal
    atan(mu), the largest possible, and no other squeeze reaches it).

    How it is solved. The margin is quasi-concave, not concave: the problem is a
    quasi-convex program (cvxpy's DQCP class, solved there by bisection too). For a
    fixed m, "every margin >= m" is alpha_k <= atan(mu_k) - m, i.e. the cone of
    Eq. (16) with mu_k replaced by

        mu_k(m) = tan(atan(mu_k) - m),

    so the forces with every margin >= m are the feasible set of the same problem with
    shrunk cones: a second-order-cone program for exact 3D cones, an LP/QP for the 2D
    edges and the pyramid (the inscribed pyramid of the shrunk cone, so a QP-only
    backend's margin is measured against the exact cone and is conservative). The
    largest feasible m is found by bisection on [0, min_k atan(mu_k)), each step a
    minimum-norm solve on the chosen backend; the lower end is always the margin
    actually achieved by a returned, balanced answer, so the bisection never claims
    more than it has. It stops when the bracket is below ``MARGIN_TOL`` [rad]; the
    bracketing solves run at ``BISECTION_TOL``, and the answer is the min-norm solve at
    the bracket's lower end (backed off by 1e-7 rad, or up to 1e-5 rad if the solver cannot meet
    its tolerance on that thin set) at the requested tolerance.

    Bounded or not. The supremum is attained whenever the forces can line up with
    the normals (the paper's planned contacts) or the cones bind; it is approached
    only by squeezing without limit when an internal force pushes every contact
    more centrally than any finite answer does (palms facing each other under a
    weight, Figure 5(a); most three- and four-contact spatial grasps). Then
    ``max_normal_force`` (f_k.n_k <= f_max, rows added to G) bounds the squeeze and
    the maximum is attained at the bound; without it the bisection's answer grows as
    1 / MARGIN_TOL and :class:`UnboundedMargin` says to give the bound.

``weighted``
    minimise 1/2 sum_k w_k |f_k - f_k^0|^2 with weights w_k > 0 and target forces
    f_k^0 (given, or f^0 = (f_I^d/2 e12, -f_I^d/2 e12) for a chosen internal force
    f_I^d of Eq. (18) with two contacts). Without binding bounds the answer is the
    W-orthogonal split f = f_m + P_N f^0: the manipulation forces plus the internal
    part of the target, so f^0 chooses the internal force. Solved as the problem's
    own QP in scaled variables y_k = sqrt(w_k) f_k (the cones are invariant under a
    positive scaling of each contact's force) with the linear cost -sqrt(w_k) f_k^0;
    it needs a backend that takes a linear cost.
"""

from __future__ import annotations

import numpy as np

from planner import grasp
from planner.backends import available_backends, get_backend
from planner.backends.base import Backend
from planner.errors import ProblemError
from planner.force_problem import ForceProblem, residuals
from planner.force_solution import ForceSolution
from planner.models import BackendOptions, Objective
from planner.status import Status

OBJECTIVES = ("min_norm", "max_margin", "weighted")
MARGIN_TOL = 1e-7  # [rad] bisection bracket at which max_margin stops
FEASIBLE_TOL = 1e-6  # relative residual at which a bisection step counts as feasible
BISECTION_TOL = 1e-7  # solver tolerance of the bracketing steps of max_margin
BISECTION_MAX_ITER = 20_000  # iteration limit of each max_margin solve, unless one is requested
POLISH_BACKOFFS = (1e-7, 1e-6, 1e-5)  # [rad] below the bracket for the final, exact solve


class UnsupportedObjective(ProblemError):
    """The backend does not take the requested objective; names the backends that do.

    Attributes
    ----------
    objective : str
        The requested objective.
    backend : str
        The backend that refused it.
    supported_by : list of str
        Installed backends that take it.
    """

    def __init__(self, objective: str, backend: str, supported_by: list[str]) -> None:
        self.objective = objective
        self.backend = backend
        self.supported_by = supported_by
        super().__init__(
            "objective",
            f"backend {backend!r} does not take the objective {objective!r}; "
            f"backends that do: {', '.join(supported_by)}",
        )


class UnboundedMargin(ProblemError):
    """max_margin without ``max_normal_force`` where the margin rises with the squeeze forever."""

    def __init__(self, normal_force: float) -> None:
        super().__init__(
            "objective.max_normal_force",
            "the smallest friction margin keeps rising as the contacts squeeze harder "
            f"(normal forces reached {normal_force:.3g} N; palms facing each other, Figure 5(a)): "
            "give objective.max_normal_force [N] to bound the squeeze",
        )


UNBOUNDED_FACTOR = 1e4  # normal forces beyond this many load scales: the squeeze ran away


def as_objective(objective: Objective | str | None) -> Objective:
    """Return an :class:`~planner.models.Objective` from a model, a name or None (min_norm)."""
    if objective is None:
        return Objective()
    if isinstance(objective, str):
        if objective not in OBJECTIVES:
            raise ProblemError("objective", f"unknown objective {objective!r}; "
                                            f"one of {', '.join(OBJECTIVES)}")
        return Objective(kind=objective)
    return objective


def check_supported(backend: Backend, objective: Objective | str | None) -> Objective:
    """Return the objective, or raise :class:`UnsupportedObjective` if ``backend`` cannot take it."""
    obj = as_objective(objective)
    if obj.kind not in backend.capabilities.objectives:
        able = [n for n in available_backends()
                if obj.kind in get_backend(n).capabilities.objectives]
        raise UnsupportedObjective(obj.kind, backend.name, able)
    return obj


def solve(backend: Backend, problem: ForceProblem, objective: Objective | str | None = None,
          options: BackendOptions | None = None) -> ForceSolution:
    """Solve ``problem`` for ``objective`` on ``backend``.

    ``min_norm`` is exactly ``backend.solve(problem, options)``.

    Raises
    ------
    UnsupportedObjective
        The backend does not take the objective.
    ProblemError
        Objective options that do not fit the problem (weights of the wrong length, ...).
    """
    obj = check_supported(backend, objective)
    options = options or BackendOptions()
    if obj.kind == "min_norm":
        return backend.solve(problem, options)
    if obj.kind == "weighted":
        return _weighted(backend, problem, obj, options)
    return _max_margin(backend, problem, obj, options)


def friction_margins(problem: ForceProblem, x: np.ndarray) -> np.ndarray:
    """Return the (N, l) margins atan(mu_k) - alpha_k [rad] of forces x (N, n); NaN where x is.

    alpha_k is the angle between f_k and n_k (Section 4); a force on the wrong side of
    the contact has alpha_k > pi/2 and a negative margin.
    """
    if problem.normals is None or problem.mu is None:
        raise ProblemError("objective", "the problem carries no contact geometry")
    N, l, d = problem.normals.shape
    f = x.reshape(N, l, d)
    return np.arctan(problem.mu) - grasp.cone_angles(f, problem.normals)  # Eq. (16)


def _feasible(problem: ForceProblem, sol: ForceSolution) -> np.ndarray:
    """Flag the samples whose answer is balanced and inside the (shrunk) cones to FEASIBLE_TOL."""
    found = np.all(np.isfinite(sol.x), axis=1) & np.isin(
        sol.status, [Status.optimal.value, Status.inaccurate.value])
    bal, viol = residuals(problem, np.nan_to_num(sol.x))
    scale = 1.0 + np.abs(problem.b).max(axis=1) + np.abs(problem.h).max(axis=1, initial=0.0)
    return found & (bal <= FEASIBLE_TOL * scale) & (viol <= FEASIBLE_TOL * scale)


def with_normal_force_bound(problem: ForceProblem, fmax: float) -> ForceProblem:
    """Return the problem with the rows f_k . n_k <= fmax [N] appended to G, h."""
    assert problem.normals is not None
    N, l, d = problem.normals.shape
    rows = np.zeros((N, l, problem.n))
    for k in range(l):
        rows[:, k, k * d:(k + 1) * d] = problem.normals[:, k]
    out = problem.subset(slice(None))
    out.G = np.concatenate([problem.G, rows], axis=1)
    out.h = np.concatenate([problem.h, np.full((N, l), float(fmax))], axis=1)
    out.row_labels = problem.row_labels + [(k, "max normal force") for k in range(l)]
    return out


def _max_margin(backend: Backend, problem: ForceProblem, obj: Objective,
                options: BackendOptions) -> ForceSolution:
    """Bisection on the smallest margin m; see the module docstring."""
    if obj.max_normal_force is not None:
        problem = with_normal_force_bound(problem, obj.max_normal_force)
    assert problem.mu is not None and problem.normals is not None
    sol = backend.solve(problem, options)  # m = 0: the problem itself
    ok = _feasible(problem, sol)
    atan_mu = np.arctan(problem.mu)
    lo = np.where(ok, np.clip(np.nanmin(friction_margins(problem, np.nan_to_num(sol.x)),
                                        axis=1), 0.0, None), 0.0)
    hi = atan_mu.min(axis=1)
    x, status, iters = sol.x.copy(), sol.status.copy(), sol.iterations.copy()
    times = [sol.build_time_s, sol.solve_time_s]
    steps = 0
    # Bracketing steps need only a verdict: solved to BISECTION_TOL (or the request's, if
    # looser); the answer returned is re-solved at the requested tolerance below.
    # A step that hits BISECTION_MAX_ITER counts as infeasible: the margin claimed is still
    # one achieved, short of the optimum by at most the bracket at that step (first-order
    # solvers crawl only on the thin sets next to the optimum).
    loose = options.model_copy(update={
        "tolerance": max(Backend.tol(options), BISECTION_TOL),
        "max_iterations": options.max_iterations or BISECTION_MAX_ITER})
    capped = options.model_copy(update={
        "max_iterations": options.max_iterations or BISECTION_MAX_ITER})

    def attempt(idx: np.ndarray, m: np.ndarray, opts: BackendOptions
                ) -> tuple[np.ndarray, np.ndarray, ForceSolution]:
        nonlocal steps
        sub = problem.subset(idx)
        shrunk = sub.with_friction(np.tan(atan_mu[idx] - m[:, None]))  # alpha_k <= atan mu_k - m
        s = backend.solve(shrunk, opts)
        steps += 1
        times[0] += s.build_time_s
        times[1] += s.solve_time_s
        iters[idx] += s.iterations
        achieved = np.nanmin(friction_margins(sub, np.nan_to_num(s.x)), axis=1)
        return _feasible(shrunk, s), achieved, s

    active = np.flatnonzero(ok & (hi - lo > MARGIN_TOL))
    moved = np.zeros(problem.size, dtype=bool)
    while active.size:
        m = 0.5 * (lo[active] + hi[active])
        good, achieved, s = attempt(active, m, loose)
        win, lose = active[good], active[~good]
        lo[win] = np.maximum(m[good], np.minimum(achieved[good], hi[win]))
        x[win], status[win] = s.x[good], s.status[good]
        moved[win] = True
        hi[lose] = m[~good]
        active = active[hi[active] - lo[active] > MARGIN_TOL]
    # The answer: the least-norm forces with every margin >= lo - backoff, at the requested
    # tolerance; the first backoff whose solve is optimal wins (a thinner set is harder).
    todo = np.flatnonzero(moved)
    for backoff in POLISH_BACKOFFS:
        if not todo.size:
            break
        good, achieved, s = attempt(todo, np.clip(lo[todo] - backoff, 0.0, None), capped)
        best = good & (s.status == Status.optimal.value)
        x[todo[best]], status[todo[best]] = s.x[best], s.status[best]
        lo[todo[best]] = np.minimum(lo[todo[best]], achieved[best])
        todo = todo[~best]
    if obj.max_normal_force is None and ok.any():
        N, l, d = problem.normals.shape
        fn = np.einsum("nkd,nkd->nk", np.nan_to_num(x).reshape(N, l, d), problem.normals)
        scale = 1.0 + np.abs(problem.b).max(axis=1) + np.abs(problem.h).max(axis=1, initial=0.0)
        runaway = ok & (fn.max(axis=1) > UNBOUNDED_FACTOR * scale)
        if runaway.any():
            raise UnboundedMargin(float(fn[runaway].max()))
    extras = {"objective": "max_margin", "margin": np.where(ok, lo, np.nan),
              "bisection_steps": steps}
    return ForceSolution(x, status, iters, times[0], times[1], sol.solver, sol.solver_version,
                         extras)


def _weighted(backend: Backend, problem: ForceProblem, obj: Objective, options: BackendOptions
              ) -> ForceSolution:
    """Build the weighted objective in scaled variables y = sqrt(W) f; see the module docstring."""
    N, l, d = problem.size, problem.contacts, problem.dim
    w = np.ones(l) if obj.weights is None else np.asarray(obj.weights, dtype=float)
    if w.shape != (l,):
        raise ProblemError("objective.weights", f"needs one weight per contact ({l}), got {w.size}")
    f0 = _target(problem, obj)  # (N, n)
    sw = np.repeat(np.sqrt(w), d)  # (n,)
    D = 1.0 / sw  # f = D y
    scaled = problem.subset(slice(None))
    scaled.A = problem.A * D
    scaled.G = problem.G * D
    scaled.C = problem.C * D
    scaled.c = problem.c * D
    q0 = np.zeros((N, problem.n)) if problem.q is None else problem.q * D
    scaled.q = q0 - sw * f0  # 1/2 |y|^2 - (sqrt(W) f0) . y
    sol = backend.solve(scaled, options)
    x = sol.x * D
    status = sol.status.copy()
    # The backend's accuracy check ran on the scaled rows; check the forces themselves.
    from planner.backends.base import accuracy_status

    found = np.all(np.isfinite(x), axis=1)
    if found.any():
        acc = accuracy_status(problem.subset(np.flatnonzero(found)), x[found],
                              Backend.tol(options))
        was_opt = status[found] == Status.optimal.value
        status[found] = np.where(was_opt, acc, status[found])
    extras = {k: v for k, v in sol.extras.items() if k != "residuals"}
    extras["objective"] = "weighted"
    return ForceSolution(x, status, sol.iterations, sol.build_time_s, sol.solve_time_s,
                         sol.solver, sol.solver_version, extras)


def _target(problem: ForceProblem, obj: Objective) -> np.ndarray:
    """Return the (N, n) target forces f^0 of the weighted objective [N]."""
    N, l, d = problem.size, problem.contacts, problem.dim
    if obj.target_forces is not None:
        f0 = np.asarray(obj.target_forces, dtype=float)
        if f0.shape != (l, d):
            raise ProblemError("objective.target_forces",
                               f"needs {l} forces of {d} components, got shape {f0.shape}")
        return np.broadcast_to(f0.reshape(-1), (N, l * d)).copy()
    if obj.internal_force is not None:
        if l != 2 or problem.points is None:
            raise ProblemError("objective.internal_force", "defined for exactly two contacts "
                                                           "(Eq. (18))")
        e12 = problem.points[:, 1] - problem.points[:, 0]
        e12 = e12 / np.linalg.norm(e12, axis=1, keepdims=True)
        half = 0.5 * obj.internal_force * e12
        return np.concatenate([half, -half], axis=1)  # (f_1 - f_2) . e12 = f_I^d, Eq. (18)
    return np.zeros((N, l * d))
