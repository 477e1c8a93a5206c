"""Contact locations on a general smooth convex shape: Newton on Eqs. (31)-(33), minimax.

Newton's method on (31)-(33) for (phi_1, phi_2, |f_1|, |f_2|), vectorised
across samples from the circle closed form at the shape's mean radius, then
continuation along the trajectory (warm start from the neighbouring converged
sample) and a multi-start for samples the batch pass missed; where the root nearest
the circle guess changes branch along the trajectory, the branch the plan is on is
continued instead (the palms cannot jump). Where no root
exists, the contact pair that minimises the larger friction angle within a
bounded box is used and the sample is flagged ``no_exact_solution``. See
:mod:`planner.contact_location` for the equations.
"""

from __future__ import annotations

import numpy as np

from planner.contact_circle import ContactPlan, _branch, circle_closed_form
from planner.grasp import critical_force, e12, e12_rate, friction_angles
from planner.plane import perp, rotate, unit
from planner.shapes import Circle, SupportShape

NEWTON_TOL = 1e-13  # residual relative to the load scale [-]
NEWTON_MAX_ITER = 50
BRANCH_SLACK = 0.05  # a palm may step this much more than its circle guess and phi_O [rad]
BRANCH_BLOCK = 64  # samples continued at once along a branch


def contact_geometry(shape: SupportShape, phi, phi_o):
    """Inward normal n, contact offset rho = P - r_O and d rho / d phi, for palm angle phi."""
    psi = phi - phi_o + np.pi
    n = unit(phi)
    if isinstance(shape, Circle):  # rho = -R n, whatever the orientation (the same formula)
        return n, -shape.radius * n, -shape.radius * perp(n), psi
    b, db = shape.boundary_and_dpsi(psi)
    return n, rotate(b, phi_o), rotate(db, phi_o), psi


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def residual_and_jacobian(shape: SupportShape, z, f_r, m_r, f_cc, phi_o, critical,
                          jacobian: bool = True):
    """Residual of Eqs. (31)-(33) and its Jacobian in z = (phi_1, phi_2, F_1, F_2).

    Shapes: z (N, 4), f_r (N, 2), m_r, f_cc, phi_o (N,); ``critical`` (N,) of 0/1
    says which contact carries f_cc^d in Eq. (33). The paper designates P_1
    "without loss of generality"; for a non-circular object the load decides
    which contact is critical, so both designations are tried.
    Returns r (N, 4), J (N, 4, 4); J is None with ``jacobian=False`` (the line search
    of :func:`_newton` reads residuals only).
    """
    phi1, phi2, F1, F2 = z.T
    n1, rho1, drho1, psi1 = contact_geometry(shape, phi1, phi_o)
    n2, rho2, drho2, psi2 = contact_geometry(shape, phi2, phi_o)
    e = e12(rho1, rho2)  # the offsets differ from the contacts by the same centre
    c2 = np.asarray(critical) == 1
    r = np.empty((len(z), 4))
    r[:, :2] = F1[:, None] * n1 + F2[:, None] * n2 - f_r  # Eq. (31)
    k = 2 if jacobian else 1  # h' for Eq. (32), h'' for its Jacobian
    _, dh1, *d2h1 = shape.h_orders(psi1, k)
    _, dh2, *d2h2 = shape.h_orders(psi2, k)
    r[:, 2] = F1 * dh1 + F2 * dh2 - m_r  # Eq. (32): rho x n = h'(psi)
    r[:, 3] = np.where(c2, -F2 * _dot(n2, e), F1 * _dot(n1, e)) - f_cc  # Eq. (33)
    if not jacobian:
        return r, None

    J = np.zeros((len(z), 4, 4))
    J[:, :2, 0] = F1[:, None] * perp(n1)
    J[:, :2, 1] = F2[:, None] * perp(n2)
    J[:, :2, 2] = n1
    J[:, :2, 3] = n2
    J[:, 2, 0] = F1 * d2h1[0]
    J[:, 2, 1] = F2 * d2h2[0]
    J[:, 2, 2] = dh1
    J[:, 2, 3] = dh2

    zero2 = np.zeros_like(drho1)  # change of e for a change of contact 1, then of contact 2
    de1, de2 = e12_rate(rho1, rho2, drho1, zero2), e12_rate(rho1, rho2, zero2, drho2)
    zero = np.zeros(len(z))
    row1 = np.stack([F1 * (_dot(perp(n1), e) + _dot(n1, de1)), F1 * _dot(n1, de2),
                     _dot(n1, e), zero], axis=1)
    row2 = np.stack([-F2 * _dot(n2, de1), -F2 * (_dot(perp(n2), e) + _dot(n2, de2)),
                     zero, -_dot(n2, e)], axis=1)
    J[:, 3, :] = np.where(c2[:, None], row2, row1)
    return r, J


def residual_phi_o_rate(shape: SupportShape, z, phi_o, critical):
    """Return d r / d phi_O, the residual of Eqs. (31)-(33) differentiated in phi_O [N/rad, N m/rad].

    The body turns under fixed palm angles: psi_i = phi_i - phi_O + pi falls, and the
    contact offset rho_i = R(phi_O) b(psi_i) turns with the body, so
    d rho_i / d phi_O = perp(rho_i) - d rho_i / d phi. Eq. (31) does not depend on phi_O;
    Eq. (32) changes by -(F_1 h''(psi_1) + F_2 h''(psi_2)); Eq. (33) through e12. Exact,
    so the second derivative of the contacts does not difference a difference.
    """
    phi1, phi2, F1, F2 = z.T
    n1, rho1, drho1, psi1 = contact_geometry(shape, phi1, phi_o)
    n2, rho2, drho2, psi2 = contact_geometry(shape, phi2, phi_o)
    de = e12_rate(rho1, rho2, perp(rho1) - drho1, perp(rho2) - drho2)
    out = np.zeros((len(z), 4))
    out[:, 2] = -(F1 * shape.h(psi1, 2) + F2 * shape.h(psi2, 2))  # Eq. (32)
    out[:, 3] = np.where(np.asarray(critical) == 1, -F2 * _dot(n2, de), F1 * _dot(n1, de))  # Eq. (33)
    return out


def _newton(shape, z0, f_r, m_r, f_cc, phi_o, critical):
    """Damped Newton, vectorised over samples. Returns z and a converged mask.

    Tolerances are relative to the load scale |f_r| + f_cc^d + |m_r| / R_mean [N], so
    scaling the load and f_cc^d together scales nothing but the forces.
    """
    z = z0.copy()
    scale = np.linalg.norm(f_r, axis=1) + np.abs(f_cc) + np.abs(m_r) / shape.mean_radius
    r, J = residual_and_jacobian(shape, z, f_r, m_r, f_cc, phi_o, critical)
    res = np.linalg.norm(r, axis=1)
    for _ in range(NEWTON_MAX_ITER):
        active = np.flatnonzero(res > NEWTON_TOL * scale)
        if not len(active):
            break
        Ja, ra = J[active], r[active]
        ok = np.abs(np.linalg.det(Ja)) > 1e-300
        step = np.zeros_like(ra)
        if ok.any():
            step[ok] = np.linalg.solve(Ja[ok], -ra[ok][..., None])[..., 0]
        # Backtracking: halve the step until the residual decreases (vectorised).
        za = z[active]
        best_z, best_res = za.copy(), res[active].copy()
        alpha = np.ones(len(za))
        for _ls in range(12):
            trial = za + alpha[:, None] * step
            rt, _ = residual_and_jacobian(shape, trial, f_r[active], m_r[active], f_cc[active],
                                          phi_o[active], critical[active], jacobian=False)
            rn = np.linalg.norm(rt, axis=1)
            better = np.isfinite(rn) & (rn < best_res)
            best_z[better], best_res[better] = trial[better], rn[better]
            pending = ~better & (alpha > 1e-3)
            if not pending.any():
                break
            alpha = np.where(pending, alpha * 0.5, alpha)
        if np.all(best_res >= res[active]):
            break  # no sample made progress
        z[active] = best_z
        r, J = residual_and_jacobian(shape, z, f_r, m_r, f_cc, phi_o, critical)
        res = np.linalg.norm(r, axis=1)
    return z, (res <= 1e-10 * scale) & (z[:, 2] > 0) & (z[:, 3] > 0)


def _other_holds(shape, z, f_cc, phi_o, critical, rtol=1e-9):
    """Eq. (34) for the non-critical contact (sign restored): it carries >= f_cc^d along e12."""
    n1, rho1, *_ = contact_geometry(shape, z[:, 0], phi_o)
    n2, rho2, *_ = contact_geometry(shape, z[:, 1], phi_o)
    e = e12(rho1, rho2)
    other = np.where(critical == 1, z[:, 2] * _dot(n1, e), -z[:, 3] * _dot(n2, e))
    return other >= f_cc * (1.0 - rtol)


def _solve_exact(shape, z0, fr, mr, fc, po):
    """Newton with contact 1, then contact 2, as the critical contact. Returns z, ok, critical."""
    n = len(z0)
    z = np.full((n, 4), np.nan)
    ok = np.zeros(n, dtype=bool)
    crit = np.zeros(n, dtype=int)
    for c in (0, 1):
        todo = np.flatnonzero(~ok)
        if not len(todo):
            break
        cc = np.full(len(todo), c)
        zc, conv = _newton(shape, z0[todo], fr[todo], mr[todo], fc[todo], po[todo], cc)
        conv &= _other_holds(shape, zc, fc[todo], po[todo], cc)
        z[todo[conv]], ok[todo[conv]], crit[todo[conv]] = zc[conv], True, c
    return z, ok, crit


#: Friction coefficient of the cones the closed-form split is built with (89.94 deg): loose
#: enough that they never bind where the fallback can win, so the split is fixed by the
#: balance and the critical-force rows alone.
_SPLIT_MU = 1e3


def _split(shape, phi1, phi2, f_r, m_r, f_cc, phi_o):
    """Return the unique forces at given contacts, by the closed-form allocation (Section 3.1).

    Balance (29)-(30) about r_O at rho_1, rho_2 and min(f_1.e12, -f_2.e12) = f_cc^d
    (Eqs. (19), (33)-(34)): the planner's one two-contact split,
    :class:`planner.backends.closed_form.ClosedForm`, with cones too wide to bind.
    Returns f1, f2 (K, 2) [N] (nan where the split does not exist) and e12 (K, 2).
    """
    from planner.backends.closed_form import ClosedForm  # the fallback only
    from planner.force_problem import build_problem

    n1, rho1, *_ = contact_geometry(shape, phi1, phi_o)
    n2, rho2, *_ = contact_geometry(shape, phi2, phi_o)
    problem = build_problem(np.stack([rho1, rho2], axis=1), np.stack([n1, n2], axis=1),
                            np.full(2, _SPLIT_MU), f_r, np.asarray(m_r, dtype=float)[:, None],
                            critical_force=f_cc)
    x = ClosedForm().solve(problem).x
    return x[:, :2], x[:, 2:], e12(rho1, rho2)


def _minimax_objective(shape, P, f_r, m_r, f_cc, phi_o):
    """max(|alpha_1|, |alpha_2|) at candidate contact pairs P (K, 2), either contact critical.

    Infinite where the split has no positive normal forces with min(f_1.e12, -f_2.e12) = f_cc^d.
    """
    K = len(P)
    fr = np.ascontiguousarray(np.broadcast_to(f_r, (K, 2)), dtype=float)
    with np.errstate(all="ignore"):
        f1, f2, e = _split(shape, P[:, 0], P[:, 1], fr, np.full(K, m_r), np.full(K, f_cc),
                           np.full(K, phi_o))
        n1, n2 = unit(P[:, 0]), unit(P[:, 1])
        a = np.maximum(np.abs(friction_angles(f1, n1)), np.abs(friction_angles(f2, n2)))
        critical = critical_force(f1, f2, e)  # Eq. (19): the wide cones did not bind
        ok = (np.abs(critical - f_cc) <= 1e-9 * (1 + abs(f_cc))) & (_dot(f1, n1) > 0) & (
            _dot(f2, n2) > 0)
    return np.where(ok & np.isfinite(a), a, np.inf)


MINIMAX_BOX = 0.1  # [rad] how far the fallback contacts may roll from the moment-free plan


def minimax_contacts(shape, z0, f_r, m_r, f_cc, phi_o, box=MINIMAX_BOX, levels=8, points=9):
    """Contacts minimising max(|alpha_1|, |alpha_2|) where Eqs. (31)-(34) have no root.

    A bounded minimax: over contact pairs within +-``box`` [rad] of the moment-free plan
    ``z0`` (the circle closed form, Figure 6), by a zooming grid search (``points`` x
    ``points`` candidates clipped to the box, re-centred on the best and shrunk by 0.35
    per level; 8 levels resolve 2e-5 rad). Bounded because the unconstrained minimum
    need not exist near the plan: on a circle with m_r != 0 the larger friction angle
    keeps falling, slowly, as the whole grasp rolls round the ball (0.196 -> 0.182 deg
    over 0.4 rad in a test case), and a trajectory should not be sent there. The box
    centre moves with the plan, so the fallback is continuous along a trajectory.
    Returns (phi_1, phi_2) or None if no candidate meets (34) with positive normal forces.
    """
    centre = np.asarray(z0[:2], dtype=float)
    lo, hi = centre - box, centre + box
    offsets = np.linspace(-1.0, 1.0, points)
    grid = np.stack(np.meshgrid(offsets, offsets, indexing="ij"), axis=-1).reshape(-1, 2)
    best_val = _minimax_objective(shape, centre[None], f_r, m_r, f_cc, phi_o)[0]
    best = centre.copy()
    w = box
    for _ in range(levels):
        cand = np.clip(best + w * grid, lo, hi)
        val = _minimax_objective(shape, cand, f_r, m_r, f_cc, phi_o)
        k = int(np.argmin(val))
        if val[k] < best_val:
            best, best_val = cand[k], val[k]
        w *= 0.35
    if not np.isfinite(best_val):
        return None
    # Polish along the valley where alpha_1 = alpha_2 (a grid misses narrow oblique
    # valleys): SLSQP on (phi_1, phi_2, t), minimise t s.t. t >= |alpha_k|, within the same
    # box; the split meets Eq. (34) by construction (nan, a violation, where it has none).
    def cons(p):
        f1, f2, _ = _split(shape, p[:1], p[1:2], f_r[None], np.array([m_r]), np.array([f_cc]),
                           np.array([phi_o]))
        a1 = friction_angles(f1, unit(p[:1]))[0]
        a2 = friction_angles(f2, unit(p[1:2]))[0]
        return np.nan_to_num(np.array([p[2] - a1, p[2] + a1, p[2] - a2, p[2] + a2]), nan=-1.0)

    from scipy.optimize import minimize  # the minimax fallback only: kept off the import path

    try:
        sol = minimize(lambda p: p[2], np.r_[best, best_val],
                       jac=lambda p: np.array([0.0, 0.0, 1.0]), method="SLSQP",
                       bounds=[(lo[0], hi[0]), (lo[1], hi[1]), (0.0, np.pi / 2)],
                       constraints=[{"type": "ineq", "fun": cons}],
                       options={"ftol": 1e-12, "maxiter": 40})
    except (np.linalg.LinAlgError, ValueError):
        return best
    cand = np.clip(sol.x[:2], lo, hi)
    v = _minimax_objective(shape, cand[None], f_r, m_r, f_cc, phi_o)[0]
    return cand if v < best_val else best


def _wrapped(d):
    """Angle differences wrapped to [-pi, pi] [rad]."""
    return np.angle(np.exp(1j * d))


def _step(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per row, the larger of the two palm-angle changes from a to b, wrapped to [0, pi] [rad]."""
    return np.abs(_wrapped(b[..., :2] - a[..., :2])).max(axis=-1)


def _one_branch(shape, z, exact, crit, z0, fr, mr, fc, po) -> None:
    """Keep consecutive exact samples on one branch of roots (updates z and crit in place).

    The batch and the multi-start take at each sample the root nearest the circle guess.
    Where the object turns, the nearest root can change branch: an ellipse of 0.14 x 0.08 m
    turned by pi rad in 400 steps jumps 1.56 rad between two samples, although the branch it
    was on goes on through the whole turn. A sample that steps further from the one before
    than its circle guess does, plus the object's own turn and ``BRANCH_SLACK``, starts a
    continuation of the branch (:func:`_follow`).
    """
    n = len(z)
    allowed = _step(z0[:-1], z0[1:]) + np.abs(np.diff(po)) + BRANCH_SLACK
    i = 1
    while i < n:
        far = np.flatnonzero(exact[i - 1:-1] & exact[i:]
                             & (_step(z[i - 1:-1], z[i:]) > allowed[i - 1:]))
        if not len(far):
            return
        i = _follow(shape, z, exact, crit, allowed, i + int(far[0]), fr, mr, fc, po)


def _follow(shape, z, exact, crit, allowed, i, fr, mr, fc, po) -> int:
    """Continue the branch of sample i - 1 over i, i + 1, ...; return where to scan on.

    Newton runs on blocks of ``BRANCH_BLOCK`` samples at once, each started from the line
    through the branch's last two roots (a predictor), and a block's roots are kept while
    each steps no more than allowed from the one before. Where the prediction misses, one
    sample is continued from the root before it and kept if it is exact (Eqs. (31)-(34))
    and nearer than the batch root. The continuation ends where the batch root is back on
    the branch, at a sample with no exact root, or where the branch ends (that jump stays).
    """
    n = len(z)
    while i < n and exact[i] and _step(z[i - 1], z[i]) > allowed[i - 1]:
        m = min(BRANCH_BLOCK, n - i)
        # the predictor's slope; none at the first sample or after a sample with no root
        slope = z[i - 1] - z[i - 2] if i >= 2 and exact[i - 2] else np.zeros(4)
        slope[:2] = _wrapped(slope[:2])
        starts = z[i - 1] + np.arange(1, m + 1)[:, None] * slope
        s = slice(i, i + m)
        zb, okb, cb = _solve_exact(shape, starts, fr[s], mr[s], fc[s], po[s])
        for q in range(m):
            if not exact[i] or _step(z[i - 1], z[i]) <= allowed[i - 1]:
                return i  # no root here, or the batch root is back on the branch
            if okb[q] and _step(z[i - 1], zb[q]) <= allowed[i - 1]:
                z[i], crit[i] = zb[q], cb[q]
                i += 1
                continue
            s = slice(i, i + 1)
            zi, oi, ci = _solve_exact(shape, z[i - 1:i], fr[s], mr[s], fc[s], po[s])
            if not (oi[0] and _step(z[i - 1], zi[0]) < _step(z[i - 1], z[i])):
                return i + 1  # the branch ends: the jump stays
            z[i], crit[i] = zi[0], ci[0]
            i += 1
            break  # a new block, predicted from here
    return i


def general_shape(shape: SupportShape, f_r, m_r, f_cc, phi_o, t=None) -> ContactPlan:
    """Solve Eqs. (31)-(34) for every sample; see the module docstring.

    f_r, m_r, f_cc, phi_o are tuples (value, first, second derivative) of arrays.
    1. Newton on all samples at once from the circle closed form at the shape's
       mean radius, with contact 1 and then contact 2 as the critical contact.
    2. Continuation: samples the batch missed are retried in trajectory order
       from their converged neighbour.
    3. One branch: where an exact sample jumps from the one before, the branch before
       it is continued (:func:`_one_branch`).
    4. Samples with no root (flagged not exact): the bounded minimax contacts of
       :func:`minimax_contacts`. (A circle never comes here: :func:`plan_contacts`
       gives it the closed form.)
    Rates come from the implicit-function theorem, J_z z_dot = -(dr/dp) p_dot,
    and z_ddot from differentiating that identity once more (the derivative of
    J_z along the trajectory by a central difference of the analytic Jacobian,
    step 1e-6 s); at non-exact samples, by differentiating the planned phi.
    """
    fr, mr, fc, po = f_r[0], m_r[0], f_cc[0], phi_o[0]
    n = len(fc)
    guess = circle_closed_form(f_r, f_cc)
    z0 = np.column_stack([guess.phi1, guess.phi2, guess.force1, guess.force2])
    z, exact, crit = _solve_exact(shape, z0, fr, mr, fc, po)
    if exact.any() and not exact.all():
        for order in (range(n), range(n - 1, -1, -1)):
            last = None
            for i in order:
                if exact[i]:
                    last = i
                elif last is not None:
                    s = slice(i, i + 1)
                    zi, oi, ci = _solve_exact(shape, z[last:last + 1], fr[s], mr[s], fc[s], po[s])
                    if oi[0]:
                        z[i], exact[i], crit[i], last = zi[0], True, ci[0], i
    missing = np.flatnonzero(~exact)
    if len(missing):
        # Multi-start: on a tilted or very eccentric shape the root can lie half a radian
        # or more from the circle guess. Newton from a 7 x 7 grid of starts within
        # +-0.9 rad, keeping the root nearest the guess.
        off = np.linspace(-0.9, 0.9, 7)
        starts = np.stack(np.meshgrid(off, off, indexing="ij"), axis=-1).reshape(-1, 2)
        S = len(starts)
        idx = np.repeat(missing, S)
        zs = z0[idx].copy()
        zs[:, :2] += np.tile(starts, (len(missing), 1))
        zr, okr, cr = _solve_exact(shape, zs, fr[idx], mr[idx], fc[idx], po[idx])
        dist = np.where(okr, np.abs(_wrapped(zr[:, :2] - z0[idx, :2])).sum(1),
                        np.inf).reshape(len(missing), S)
        pick = np.argmin(dist, axis=1)
        got = np.isfinite(dist[np.arange(len(missing)), pick])
        rows = np.arange(len(missing)) * S + pick
        z[missing[got]] = zr[rows[got]]
        crit[missing[got]] = cr[rows[got]]
        exact[missing[got]] = True
        missing = np.flatnonzero(~exact)
    _one_branch(shape, z, exact, crit, z0, fr, mr, fc, po)
    for i in missing.tolist():  # bounded minimax around the moment-free plan
        p = minimax_contacts(shape, z0[i, :2], fr[i], mr[i], fc[i], po[i])
        z[i, :2] = p if p is not None else z0[i, :2]
    z[missing, 2:] = np.nan

    rates = np.zeros((n, 4))
    accel = np.zeros((n, 4))
    # Implicit differentiation where the Jacobian is regular. Where it is singular
    # (a rotationally symmetric shape: Eq. (32) holds for any contacts) and Newton
    # did not move from the circle guess, the guess's exact rates hold.
    _, Jz0 = residual_and_jacobian(shape, np.nan_to_num(z), fr, mr, fc, po, crit)
    regular = exact & (np.linalg.cond(Jz0) < 1e10)
    on_guess = ~regular & np.all(np.abs(z[:, :2] - z0[:, :2]) < 1e-12, axis=1) & exact
    guess_rates = np.column_stack([guess.phi1_dot, guess.phi2_dot, np.zeros((n, 2))])
    guess_accel = np.column_stack([guess.phi1_ddot, guess.phi2_ddot, np.zeros((n, 2))])
    rates[on_guess], accel[on_guess] = guess_rates[on_guess], guess_accel[on_guess]
    ex = np.flatnonzero(regular)
    if len(ex):
        def pvec(k):
            return np.column_stack([f_r[k][ex], m_r[k][ex], f_cc[k][ex], phi_o[k][ex]])

        def zdot_at(zz, p, pd):
            # dr/dp for p = (f_r (2), m_r, f_cc, phi_o): -I on the first four, phi_o exact
            _, Jz = residual_and_jacobian(shape, zz, p[:, :2], p[:, 2], p[:, 3], p[:, 4], crit[ex])
            rhs = pd[:, :4] - residual_phi_o_rate(shape, zz, p[:, 4], crit[ex]) * pd[:, 4:5]
            return np.linalg.solve(Jz, rhs[..., None])[..., 0]

        p0, p1, p2 = pvec(0), pvec(1), pvec(2)
        zd = zdot_at(z[ex], p0, p1)
        h = 1e-6  # z_ddot = d/dt z_dot along (z_dot, p_dot, p_ddot)
        zdp = zdot_at(z[ex] + h * zd, p0 + h * p1, p1 + h * p2)
        zdm = zdot_at(z[ex] - h * zd, p0 - h * p1, p1 - h * p2)
        rates[ex] = zd
        accel[ex] = (zdp - zdm) / (2 * h)
    phi1, phi2 = _branch(z[:, 0], z[:, 1])
    numeric = ~(regular | on_guess)
    if numeric.any() and t is not None and n > 2:
        for col, ph in ((0, phi1), (1, phi2)):
            g1 = np.gradient(ph, t, edge_order=2)
            g2 = np.gradient(g1, t, edge_order=2)
            rates[numeric, col] = g1[numeric]
            accel[numeric, col] = g2[numeric]
    return ContactPlan(phi1, phi2, rates[:, 0], rates[:, 1], accel[:, 0], accel[:, 1],
                       z[:, 2], z[:, 3], exact)
