"""The yardstick for ``planner.plan``: the paper plan's columns as bare vectorised numpy.

Goal 1 of issue 13: the whole ``planner.plan`` of examples/paper.json (8001
samples, ``closed-form``) within 3x of this. :func:`bare_plan` computes the same
columns, rates included, for a circle on a sinusoid (Eq. (35)) with the paper's
arms, in straight-line numpy: the pose and its derivatives, f_r and m_r
(Eqs. (29)-(30)), the Figure 6 contacts (f_i = f_r / 2 +- f_cc u), phi_i with
rates, contact points, e12, forces, f_cc (Eq. (19)), normal forces, friction
angles, force closure (Eq. (17)), the friction margin, and for each arm the
palm centre by rolling (Section 2.3), theta with rates, tau (Eq. (5)), the reach
margin and the link clearance. The arms' kinematics and Newton-Euler dynamics
are :mod:`planner.arms`' functions, which are plain numpy arithmetic on arrays
(no per-sample Python); no validation, statuses, diagnosis or plan object.

Both are timed side by side in one process, interleaved, CPU time
(``time.process_time``), median of the runs; the columns are checked equal.

    python -m bench.bare_plan [--runs N]
"""

from __future__ import annotations

import argparse
import gc
import json
import statistics
import time
from pathlib import Path

import numpy as np

import planner
from planner.arms import (
    ArmParams,
    inverse_dynamics,
    inverse_kinematics,
    joint_points,
    palm_acceleration_bias,
    palm_jacobian_columns,
)
from planner.models import PlanRequest

ROOT = Path(__file__).resolve().parent.parent
GOAL = 3.0


def _angle(v, v1, v2):
    """atan2 of 2D signals (N, 2) with the first two time derivatives."""
    r2 = v[:, 0] ** 2 + v[:, 1] ** 2
    c1 = v[:, 0] * v1[:, 1] - v[:, 1] * v1[:, 0]
    c2 = v[:, 0] * v2[:, 1] - v[:, 1] * v2[:, 0]
    d1 = v[:, 0] * v1[:, 0] + v[:, 1] * v1[:, 1]
    return np.arctan2(v[:, 1], v[:, 0]), c1 / r2, c2 / r2 - 2.0 * c1 * d1 / r2**2


def _perp(v):
    return np.stack([-v[:, 1], v[:, 0]], axis=1)


def _arm(arm: ArmParams, elbow: int, g, c, phi, force, radius):
    """theta, rates, tau, reach margin and link clearance of one arm on a disc."""
    a = arm.as_dict()
    (c0, c1, c2), (p0, p1, p2), (o0, o1, o2) = c, phi, (np.zeros_like(phi[0]),) * 3
    n = np.stack([np.cos(p0), np.sin(p0)], axis=1)
    t = _perp(n)
    P = c[0] - radius * n  # contact point, inward normal n
    P1 = c1 - radius * p1[:, None] * t
    P2 = c2 - radius * (p2[:, None] * t - (p1**2)[:, None] * n)
    psi0 = p0 - o0 + np.pi
    d, d1, d2 = -radius * (psi0 - psi0[0]), -radius * (p1 - o1), -radius * (p2 - o2)
    t1 = -p1[:, None] * n
    t2 = -p2[:, None] * n - (p1**2)[:, None] * t
    E = P - d[:, None] * t
    E1 = P1 - d1[:, None] * t - d[:, None] * t1
    E2 = P2 - d2[:, None] * t - 2 * d1[:, None] * t1 - d[:, None] * t2
    l1, l2, l3 = arm.lengths
    w = E - l3 * n - np.asarray(arm.base)
    dist = np.hypot(w[:, 0], w[:, 1])
    margin = np.minimum(l1 + l2 - dist, dist - abs(l1 - l2))
    th, _ = inverse_kinematics((E[:, 0], E[:, 1]), p0, a, elbow)
    theta = np.unwrap(np.stack(th), axis=1)
    N = len(p0)
    J = [(jx, jy, 1.0) for jx, jy, _ in palm_jacobian_columns(theta, a)]  # columns of J

    def det(u, v, w):
        return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
                + u[2] * (v[0] * w[1] - v[1] * w[0]))

    dJ = det(*J)

    def solve(r):  # Cramer's rule
        return np.column_stack([det(*(r if j == k else J[j] for j in range(3))) / dJ
                                for k in range(3)])

    th1 = solve((E1[:, 0], E1[:, 1], p1))
    bias = palm_acceleration_bias(theta, th1.T, a)
    th2 = solve((E2[:, 0] - bias[0], E2[:, 1] - bias[1], p2))
    tau = np.column_stack(inverse_dynamics(theta, th1.T, th2.T, a, g, force=(force[:, 0], force[:, 1]),
                                           point=(P[:, 0], P[:, 1])))
    pts = [np.column_stack([np.broadcast_to(x, (N,)) for x in pt]) for pt in joint_points(theta, a)]
    gaps = []
    for j in range(2):
        ab = pts[j + 1] - pts[j]
        s = np.clip(np.einsum("ij,ij->i", c0 - pts[j], ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        q = c0 - pts[j] - s[:, None] * ab
        gaps.append(np.hypot(q[:, 0], q[:, 1]))
    return theta.T, th1, th2, tau, margin, np.minimum(*gaps) - radius


def bare_plan(req: PlanRequest) -> dict[str, np.ndarray]:
    """Every numeric column of the paper plan, in bare vectorised numpy."""
    tr = req.trajectory
    n = tr.sample_count()
    t = np.arange(n) / tr.rate
    w = 2 * np.pi / tr.period
    cw, sw = np.cos(w * t), np.sin(w * t)
    A = tr.amplitude
    xs = [tr.x_init + A * (1 - cw), A * w * sw, A * w**2 * cw, -A * w**3 * sw, -A * w**4 * cw]
    pose = []
    for k, x in enumerate(xs):  # Eq. (35)
        p = np.zeros((n, 3))
        p[:, 0] = x
        if k == 0:
            p[:, 1], p[:, 2] = tr.y, tr.phi
        pose.append(p)
    m, g = req.object.mass, np.asarray(req.gravity)
    wr = np.asarray(req.external_wrench, dtype=float)
    fr = [m * (pose[2][:, :2] - g) - wr[:2], m * pose[3][:, :2], m * pose[4][:, :2]]  # Eq. (29)
    m_r = req.object.inertia_value() * pose[2][:, 2] - wr[2]  # Eq. (30)
    fcc = float(req.critical_force)
    beta = _angle(*fr)
    e = np.stack([np.cos(beta[0]), np.sin(beta[0])], axis=1)
    ep = _perp(e)
    e1, e2 = beta[1][:, None] * ep, beta[2][:, None] * ep - (beta[1] ** 2)[:, None] * e
    u = [np.stack([v[:, 1], -v[:, 0]], axis=1) for v in (e, e1, e2)]  # R(-90 deg)
    f1 = [0.5 * fr[k] + fcc * u[k] for k in range(3)]  # Figure 6
    f2 = [0.5 * fr[k] - fcc * u[k] for k in range(3)]
    phi1, phi2 = _angle(*f1), _angle(*f2)
    phi1 = (np.unwrap(phi1[0]),) + phi1[1:]
    phi2 = (np.unwrap(phi2[0]) - 2 * np.pi * np.floor(phi2[0][0] / (2 * np.pi)),) + phi2[1:]
    radius = req.object.shape.radius
    n1 = np.stack([np.cos(phi1[0]), np.sin(phi1[0])], axis=1)
    n2 = np.stack([np.cos(phi2[0]), np.sin(phi2[0])], axis=1)
    c = pose[0][:, :2]
    p1, p2 = c - radius * n1, c - radius * n2
    dp = p2 - p1
    e12 = dp / np.hypot(dp[:, 0], dp[:, 1])[:, None]
    F1, F2 = f1[0], f2[0]
    fcc_col = np.minimum(np.einsum("ij,ij->i", F1, e12), -np.einsum("ij,ij->i", F2, e12))  # (19)
    nf1, nf2 = np.einsum("ij,ij->i", F1, n1), np.einsum("ij,ij->i", F2, n2)
    a1 = np.arctan2(n1[:, 0] * F1[:, 1] - n1[:, 1] * F1[:, 0], nf1)
    a2 = np.arctan2(n2[:, 0] * F2[:, 1] - n2[:, 1] * F2[:, 0], nf2)
    mu = req.friction_coefficient
    cone = np.arctan(mu)
    closure = (np.arccos(np.clip(np.einsum("ij,ij->i", e12, n1), -1, 1)) <= cone) & (
        np.arccos(np.clip(-np.einsum("ij,ij->i", e12, n2), -1, 1)) <= cone)  # Eq. (17)
    out = {"t": t, "pose": pose[0], "pose_dot": pose[1], "pose_ddot": pose[2], "pose_dddot": pose[3],
           "phi1": phi1[0], "phi1_dot": phi1[1], "phi1_ddot": phi1[2],
           "phi2": phi2[0], "phi2_dot": phi2[1], "phi2_ddot": phi2[2],
           "contact1": p1, "contact2": p2, "e12": e12, "f1": F1, "f2": F2, "f_cc": fcc_col,
           "normal_force1": nf1, "normal_force2": nf2, "friction_angle1": a1, "friction_angle2": a2,
           "force_closure": closure, "friction_margin": cone - np.maximum(np.abs(a1), np.abs(a2)),
           "resultant_force": fr[0], "resultant_moment": m_r}
    cdots = (pose[0][:, :2], pose[1][:, :2], pose[2][:, :2])
    robots = req.robots
    for i, (arm, phi, F) in enumerate(((robots.arm1, phi1, F1), (robots.arm2, phi2, F2)), start=1):
        cols = _arm(arm.params(), arm.elbow, g, cdots, phi, F, radius)
        for name, v in zip(("theta{}", "theta{}_dot", "theta{}_ddot", "tau{}", "reach_margin{}",
                            "link_clearance{}"), cols):
            out[name.format(i)] = v
    return out


def _cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def main(argv: list[str] | None = None) -> int:
    """Time ``planner.plan`` and :func:`bare_plan` side by side; print the ratio."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=9)
    args = ap.parse_args(argv)
    req = PlanRequest.model_validate(json.loads((ROOT / "examples" / "paper.json").read_text()))
    plan = planner.plan(req)
    bare = bare_plan(req)
    worst = max(float(np.max(np.abs(plan.array(k).astype(float) - np.asarray(v, dtype=float))))
                for k, v in bare.items())
    gc.collect()
    gc.disable()
    try:
        pairs = [(_cpu(lambda: planner.plan(req)), _cpu(lambda: bare_plan(req)))
                 for _ in range(args.runs)]
    finally:
        gc.enable()
    t_plan = statistics.median(p for p, _ in pairs)
    t_bare = statistics.median(b for _, b in pairs)
    ratio = t_plan / t_bare
    print(f"paper plan, {req.trajectory.sample_count()} samples, closed-form; CPU time, "
          f"median of {args.runs} interleaved runs")
    print(f"  {len(bare)} columns; largest difference plan - bare: {worst:.2e}")
    print(f"  planner.plan   {1e3 * t_plan:8.2f} ms")
    print(f"  bare numpy     {1e3 * t_bare:8.2f} ms")
    print(f"  ratio {ratio:.2f}x (goal <= {GOAL}x): {'met' if ratio <= GOAL else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
