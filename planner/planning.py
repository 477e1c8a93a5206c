"""The planning pipeline: trajectory -> resultant -> contact locations -> force allocation.

Per sample (Section 4 of Paljug, Yun, Kumar 1992):

1. the resultant f_r, m_r the palms must supply, Eqs. (6), (29)-(30);
2. contact locations by the rule of Eqs. (31)-(34) (:mod:`planner.contact_location`);
3. palm orientations phi_1, phi_2 with their first and second derivatives;
4. forces at the planned contacts by the chosen backend, Eqs. (15)-(20)
   (:mod:`planner.allocation`), and from them f_cc (Eq. (19)), normal forces,
   friction angles, force closure (Eq. (17)) and the friction margin.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from planner import grasp, objectives
from planner.allocation import build_problem, diagnose, residuals
from planner.backends import get_backend
from planner.contact_circle import ContactPlan
from planner.contact_location import contact_geometry, plan_contacts
from planner.errors import SolverError
from planner.force_problem import ForceProblem
from planner.force_solution import ForceSolution
from planner.grasp import resultant
from planner.models import (
    BackendOptions,
    Diagnosis,
    Plan,
    PlanRequest,
    SampledTrajectory,
    SampleStatus,
    SolverInfo,
    Status,
    as_request,
)
from planner.reach import ArmMotion, arm_checks, arm_motion
from planner.shapes import Circle, SupportShape, shape_from_model
from planner.trajectory import per_sample, pose_samples

FCC_TOL = 1e-6  # [N] f_cc above f_cc^d by more than this is reported as raised
ARM_CHUNK = 8192  # samples per pass of the arms' kinematics and dynamics (bench/bench_scaling.py)


def plan(request, *, backend: str | None = None) -> Plan:
    """Plan palm orientations, contacts and forces for a :class:`PlanRequest`.

    Parameters
    ----------
    request : PlanRequest or dict
        A :class:`~planner.models.PlanRequest` or the equivalent dict (the JSON document).
    backend : str, optional
        Overrides ``request.backend``.

    Returns
    -------
    Plan
        Infeasible samples carry zero forces, their ``sample_status`` says why, and
        ``diagnosis`` explains the first of them.
    """
    req: PlanRequest = as_request(PlanRequest, request)
    be = get_backend(backend or req.backend)
    objectives.check_supported(be, req.objective)
    ctx = prepare(req)
    sol = None
    if (be.name == "closed-form" and req.objective.kind == "min_norm"
            and _plain(req.backend_options)):
        sol = circle_allocation(ctx, be.tol(req.backend_options), be.version())
    if sol is None:  # Eqs. (15)-(20)
        sol = objectives.solve(be, ctx.problem, req.objective, req.backend_options)
    return assemble(ctx, sol, be.name)


# options that do not change the closed-form answer; any other one set (an objective, say)
# sends the plan through the general allocation
_NEUTRAL_OPTIONS = {"tolerance", "time_limit_s", "max_iterations", "cone_facets", "warm_start"}


def _plain(options: BackendOptions) -> bool:
    """Whether ``options`` leave the minimum-norm allocation of Section 3.1 unchanged."""
    other = set(type(options).model_fields) - _NEUTRAL_OPTIONS
    default = type(options)()
    return all(getattr(options, k) == getattr(default, k) for k in other)


def circle_allocation(ctx: PlanContext, tol: float, version: str) -> ForceSolution | None:
    """Read the closed-form allocation off a circle's contact plan (None where it does not apply).

    On a circle whose contact plan is exact everywhere (Figure 6: equal load sharing,
    e_12 perpendicular to f_r, m_r = 0), the contacts are antipodal and e_12 is
    perpendicular to f_r, so the minimum-norm balanced forces are f_r / 2 each
    (Eqs. (29)-(30)), their squeeze component is zero, and Eq. (37) sets the squeeze
    to f_cc^d: f_i = f_r / 2 +- f_cc^d u, which is f_i = F_i n_i with the contact
    plan's F_i and normals. That is the ``closed-form`` backend's answer on
    :attr:`PlanContext.problem`, without building or solving it (equal to 1e-12,
    ``tests/planner/test_fast_path.py``). Statuses follow the backend's rule
    (:func:`planner.backends.base.accuracy_status`) on the residuals of Eqs. (29)-(30)
    and of the cone and critical-force rows, Eqs. (16), (33)-(34), computed directly.

    Returns None where the general allocation is needed: another shape, or a sample
    where Eqs. (31)-(34) have no root.
    """
    cp = ctx.contacts
    if not isinstance(ctx.shape, Circle) or not np.all(cp.exact):
        return None
    t0 = time.perf_counter()
    F1, F2 = cp.force1, cp.force2
    f1, f2 = F1[:, None] * ctx.n1, F2[:, None] * ctx.n2  # f_i = F_i n_i
    if not (np.all(np.isfinite(f1)) and np.all(np.isfinite(f2))):
        return None
    centre = ctx.pose[0][:, :2]
    f_r, m_r, fcc_d = ctx.f_r[0], ctx.m_r[0], ctx.f_cc[0]
    r1, r2 = ctx.p1 - centre, ctx.p2 - centre
    moment = r1[:, 0] * f1[:, 1] - r1[:, 1] * f1[:, 0] + r2[:, 0] * f2[:, 1] - r2[:, 1] * f2[:, 0]
    fx, fy = f1[:, 0] + f2[:, 0] - f_r[:, 0], f1[:, 1] + f2[:, 1] - f_r[:, 1]
    bal = np.sqrt(fx * fx + fy * fy + (moment - m_r) ** 2)  # Eqs. (29)-(30)
    mu = ctx.req.friction_coefficient
    d = ctx.p2 - ctx.p1
    dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    if not np.all(dist > 1e-12):  # coincident contacts: the general builder says why
        return None
    e = d / dist[:, None]
    rows = [fcc_d - (f1[:, 0] * e[:, 0] + f1[:, 1] * e[:, 1]),  # Eq. (33)
            fcc_d + (f2[:, 0] * e[:, 0] + f2[:, 1] * e[:, 1])]  # Eq. (34)
    for f, n in ((f1, ctx.n1), (f2, ctx.n2)):  # Eq. (16), both edges
        tang = np.abs(f[:, 1] * n[:, 0] - f[:, 0] * n[:, 1])
        rows.append(tang - mu * (f[:, 0] * n[:, 0] + f[:, 1] * n[:, 1]))
    viol = np.maximum(np.maximum.reduce(rows), 0.0)
    scale = 1.0 + np.maximum(np.abs(f_r).max(axis=1), np.abs(m_r)) + np.abs(fcc_d)
    ok = (bal <= 1e3 * tol * scale) & (viol <= 1e3 * tol * scale)
    status = np.where(ok, Status.optimal.value, Status.inaccurate.value)
    x = np.concatenate([f1, f2], axis=1)
    return ForceSolution(x, status, np.zeros(len(x), dtype=int), 0.0, time.perf_counter() - t0,
                         "numpy", version, {"residuals": (bal, viol), "path": "circle"})


@dataclass
class PlanContext:
    """Everything a plan needs before force allocation: built once, solved by any backend."""

    req: PlanRequest
    t: np.ndarray
    pose: tuple
    f_r: tuple
    m_r: tuple
    f_cc: tuple
    contacts: ContactPlan
    p1: np.ndarray
    p2: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    wrench: np.ndarray | None = None  # (N, 3) external wrench [N, N, N m]
    shape: SupportShape | None = None
    _problem: ForceProblem | None = field(default=None, repr=False)

    @property
    def problem(self) -> ForceProblem:
        """The general allocation problem at the planned contacts, built on first use."""
        if self._problem is None:
            self._problem = build_problem(
                np.stack([self.p1, self.p2], axis=1), np.stack([self.n1, self.n2], axis=1),
                np.array([self.req.friction_coefficient] * 2), self.f_r[0],
                self.m_r[0][:, None], reference=self.pose[0][:, :2],
                critical_force=self.f_cc[0], cone="exact",
                facets=self.req.backend_options.cone_facets,
            )
        return self._problem


def prepare(req: PlanRequest) -> PlanContext:
    """Run steps 1-3: resultant, contact locations, and the allocation problem at the contacts.

    Parameters
    ----------
    req : PlanRequest
        A validated plan request.

    Returns
    -------
    PlanContext
        The pose samples and their derivatives, the resultant f_r [N] and m_r [N m] of
        Eqs. (29)-(30), f_cc^d [N], the contact plan of Eqs. (31)-(34), and the contact
        points [m] and inward normals [-]; the allocation problem is built on first use.
    """
    shape = shape_from_model(req.object.shape)
    mass, inertia = req.object.mass, req.object.inertia_value()

    samples = pose_samples(req.trajectory)
    t, pose = samples.t, samples.d
    end = req.trajectory.end_condition if isinstance(req.trajectory, SampledTrajectory) else "not-a-knot"
    wrench = per_sample(req.external_wrench, t, 3, end)
    f_cc = per_sample(req.critical_force, t, None, end)
    f_r, m_r = resultant(mass, inertia, req.gravity, pose, wrench)  # Eqs. (29)-(30)
    phi_o = (pose[0][:, 2], pose[1][:, 2], pose[2][:, 2])
    cp = plan_contacts(shape, f_r, m_r, f_cc, phi_o, t)  # Eqs. (31)-(34)

    centre = pose[0][:, :2]
    n1, rho1, *_ = contact_geometry(shape, cp.phi1, phi_o[0])
    n2, rho2, *_ = contact_geometry(shape, cp.phi2, phi_o[0])
    p1, p2 = centre + rho1, centre + rho2
    return PlanContext(req, t, pose, f_r, m_r, f_cc, cp, p1, p2, n1, n2, wrench[0], shape)


def assemble(ctx: PlanContext, sol, name: str) -> Plan:
    """Step 4: forces, f_cc (Eq. (19)), friction angles, force closure (Eq. (17)), statuses."""
    t, pose, f_r, m_r, f_cc, cp = ctx.t, ctx.pose, ctx.f_r, ctx.m_r, ctx.f_cc, ctx.contacts
    p1, p2, n1, n2 = ctx.p1, ctx.p2, ctx.n1, ctx.n2
    mu = ctx.req.friction_coefficient
    x = sol.x
    found = np.all(np.isfinite(x), axis=1)
    xs = np.where(found[:, None], x, 0.0)
    f1, f2 = xs[:, :2], xs[:, 2:]
    e12 = grasp.e12(p1, p2)
    fcc = grasp.critical_force(f1, f2, e12)  # Eq. (19)
    nf1, nf2 = np.einsum("ij,ij->i", f1, n1), np.einsum("ij,ij->i", f2, n2)
    alpha1, alpha2 = grasp.friction_angles(f1, n1), grasp.friction_angles(f2, n2)
    closure = grasp.force_closure(e12, n1, n2, mu)  # Eq. (17)
    margin = np.arctan(mu) - np.maximum(np.abs(alpha1), np.abs(alpha2))

    # the arms (planner.reach): joint motion, Eq. (5) torques, reach, clearance, limits
    robots = ctx.req.robots
    shape = ctx.shape if ctx.shape is not None else shape_from_model(ctx.req.object.shape)
    arm_status, arm_first, arm_cols = np.full(len(t), "", dtype="<U16"), None, {}
    if robots is not None:
        motions = [
            arm_motion_chunked(shape, arm.params(), arm.elbow, ctx.req.gravity, pose[:3], phi, f,
                               ARM_CHUNK)
            for arm, phi, f in (
                (robots.arm1, (cp.phi1, cp.phi1_dot, cp.phi1_ddot), f1),
                (robots.arm2, (cp.phi2, cp.phi2_dot, cp.phi2_ddot), f2))
        ]
        arm_status, arm_first = arm_checks(motions, robots, t)
        for i, m in enumerate(motions, start=1):
            arm_cols.update({f"theta{i}": m.theta, f"theta{i}_dot": m.theta_dot,
                             f"theta{i}_ddot": m.theta_ddot, f"tau{i}": m.tau,
                             f"reach_margin{i}": m.reach_margin,
                             f"link_clearance{i}": m.link_clearance})

    infeasible = sol.infeasible()
    solved = found & np.isin(sol.status, [Status.optimal.value, Status.inaccurate.value])
    inaccurate = sol.status == Status.inaccurate.value
    assert cp.singular is not None  # plan_contacts sets it
    codes: list[str | np.ndarray] = [  # a code per condition; the arms' own per sample
        SampleStatus.infeasible.value, SampleStatus.solver_failed.value, arm_status,
        SampleStatus.inaccurate.value, SampleStatus.singular.value,
        SampleStatus.critical_force_raised.value, SampleStatus.no_exact_solution.value]
    sample_status = np.select(
        [infeasible, ~solved, arm_status != "", inaccurate, cp.singular,
         fcc > f_cc[0] + FCC_TOL, ~cp.exact],
        codes,
        SampleStatus.ok.value,
    )

    diagnosis = None
    bad = np.flatnonzero(infeasible)
    if len(bad):
        diagnosis = diagnose(ctx.problem, bad[0])
        if diagnosis is not None:
            diagnosis = diagnosis.model_copy(update={
                "sample": int(bad[0]), "t": float(t[bad[0]]),
                "message": f"{len(bad)} of {len(t)} samples infeasible, first at "
                           f"t = {t[bad[0]]:.4g} s: {diagnosis.message}",
            })
    if arm_first is not None and (diagnosis is None or arm_first[0] < diagnosis.sample):
        i, k, constraint, violation, message = arm_first
        n_arm = int(np.count_nonzero(arm_status != ""))
        diagnosis = Diagnosis(contact=k, constraint=constraint, violation=violation,
                              sample=i, t=float(t[i]),
                              message=f"{n_arm} of {len(t)} samples not realisable by the "
                                      f"arms, first: {message}")
    cached = sol.extras.get("residuals")
    bal, viol = cached if cached is not None and found.all() else residuals(ctx.problem, xs)
    ok = found
    counts = {s.value: int(c) for s in Status if (c := np.count_nonzero(sol.status == s.value))}
    plan_status = Status.worst(list(counts) + [Status(a) for a in set(arm_status.tolist()) - {""}])
    info = SolverInfo(
        backend=name, solver=sol.solver, solver_version=sol.solver_version,
        build_time_s=sol.build_time_s, solve_time_s=sol.solve_time_s,
        iterations=int(np.sum(sol.iterations)),
        max_balance_residual=float(bal[ok].max()) if ok.any() else 0.0,
        max_cone_violation=float(viol[ok].max()) if ok.any() else 0.0,
        statuses=counts,
    )

    def rows(a):
        a = np.ascontiguousarray(a)
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise SolverError(f"{name} produced non-finite values; please report this request")
        return a

    return Plan.model_construct(
        status=plan_status,
        t=rows(t), pose=rows(pose[0]), pose_dot=rows(pose[1]), pose_ddot=rows(pose[2]),
        pose_dddot=rows(pose[3]),
        phi1=rows(cp.phi1), phi2=rows(cp.phi2), phi1_dot=rows(cp.phi1_dot),
        phi2_dot=rows(cp.phi2_dot), phi1_ddot=rows(cp.phi1_ddot), phi2_ddot=rows(cp.phi2_ddot),
        contact1=rows(p1), contact2=rows(p2), e12=rows(e12), f1=rows(f1), f2=rows(f2),
        f_cc=rows(fcc), f_cc_desired=rows(f_cc[0]), normal_force1=rows(nf1),
        normal_force2=rows(nf2), friction_angle1=rows(alpha1), friction_angle2=rows(alpha2),
        force_closure=rows(closure), friction_margin=rows(margin),
        resultant_force=rows(f_r[0]), resultant_moment=rows(m_r[0]),
        external_wrench=rows(ctx.wrench if ctx.wrench is not None else np.zeros((len(t), 3))),
        **{k: rows(v) for k, v in arm_cols.items()},
        warnings=plan_warnings(sample_status, closure, t) + end_condition_warnings(ctx.req),
        sample_status=rows(sample_status), diagnosis=diagnosis, solver=info,
    )


def arm_motion_chunked(shape, arm, elbow: int, gravity, pose, phi, force,
                       chunk: int | None = ARM_CHUNK) -> ArmMotion:
    """:func:`planner.reach.arm_motion` in passes of ``chunk`` samples, on a circle.

    Passes keep the temporaries bounded and in cache (issue 13, goal 4). Two columns
    are not per sample: the palm's rolling distance on a circle, d = -R (psi - psi_0),
    is measured from the plan's first sample, so every pass carries sample 0 in front
    (and drops it); and the joint angles are unwrapped along the samples, so each pass
    after the first is shifted by the multiple of 2 pi that keeps its first angle
    within pi of the previous pass's last, as one unwrap of the whole plan does. Other
    shapes (d a cumulative integral) and ``chunk=None`` take one pass. Arguments as for
    ``arm_motion``.
    """
    n = len(force)
    if chunk is None or n <= chunk or not isinstance(shape, Circle):
        return arm_motion(shape, arm, elbow, gravity, pose, phi, force)
    out: ArmMotion | None = None
    for lo in range(0, n, chunk):
        hi = min(lo + chunk, n)
        idx = np.r_[0, lo:hi] if lo else slice(0, hi)
        part = arm_motion(shape, arm, elbow, gravity, tuple(p[idx] for p in pose),
                          tuple(p[idx] for p in phi), force[idx])
        cols = {k: (v[1:] if lo else v) for k, v in vars(part).items()}
        if out is None:
            out = ArmMotion(*(np.empty((n, *a.shape[1:]), a.dtype) for a in cols.values()))
        else:  # continue the unwrap of the previous pass
            turns = np.round((cols["theta"][0] - out.theta[lo - 1]) / (2 * np.pi))
            cols["theta"] = cols["theta"] - 2 * np.pi * turns
        for name, a in cols.items():
            getattr(out, name)[lo:hi] = a
    assert out is not None
    return out


_WARNINGS = {
    SampleStatus.infeasible.value: "no forces within the friction cones (zero-filled)",
    SampleStatus.solver_failed.value: "the solver gave no answer (zero-filled)",
    SampleStatus.unreachable.value: "a palm out of its arm's reach",
    SampleStatus.collision.value: "a link of an arm overlaps the object",
    SampleStatus.joint_limit.value: "a joint outside its limits",
    SampleStatus.torque_limit.value: "a joint torque above its limit",
    SampleStatus.inaccurate.value: "the solver missed its tolerance",
    SampleStatus.singular.value: "f_r vanishes or reverses: the contacts jump (Figure 6)",
    SampleStatus.critical_force_raised.value: "the cones needed f_cc above f_cc^d",
    SampleStatus.no_exact_solution.value: "Eqs. (31)-(34) have no root: friction carries m_r",
}


def plan_warnings(sample_status: np.ndarray, closure: np.ndarray, t: np.ndarray) -> list[str]:
    """One sentence per kind of sample that is not ``ok``, and for Eq. (17) failing."""
    n = len(t)
    out = []
    for code, what in _WARNINGS.items():
        bad = np.flatnonzero(sample_status == code)
        if len(bad):
            out.append(f"{code}: {len(bad)} of {n} samples, first at t = {t[bad[0]]:.4g} s "
                       f"({what})")
    open_ = np.flatnonzero(~np.asarray(closure, dtype=bool))
    if len(open_):
        out.append(f"force_closure: Eq. (17) fails at {len(open_)} of {n} samples, first at "
                   f"t = {t[open_[0]]:.4g} s (the grasp holds by the planned forces only, "
                   "not robust to disturbances, Figure 5(b))")
    return out


def end_condition_warnings(req: PlanRequest) -> list[str]:
    """Warn when ``end_condition`` contradicts the samples it is imposed on.

    ``at-rest`` forces zero velocity at both ends; if the samples themselves move there
    (their end difference quotient above 5 % of the path's largest one), the interpolant
    bends the path to stop and the planned accelerations near the ends are not the data's.
    """
    traj = req.trajectory
    if not isinstance(traj, SampledTrajectory) or traj.end_condition != "at-rest":
        return []
    t = np.asarray(traj.t)
    pose = np.column_stack([traj.x, traj.y, traj.phi])
    v = np.diff(pose, axis=0) / np.diff(t)[:, None]
    scale = np.abs(v).max(axis=0)
    out = []
    for end, k in (("start", 0), ("end", -1)):
        moving = np.abs(v[k]) > np.maximum(0.05 * scale, 1e-9)
        if moving.any():
            j = int(np.argmax(moving))
            name = ("x", "y", "phi")[j]
            out.append(f"end_condition: 'at-rest' contradicts the samples, which move at the "
                       f"{end} ({name} changes at {v[k, j]:.3g} per s); the interpolant stops "
                       "there anyway")
    return out
