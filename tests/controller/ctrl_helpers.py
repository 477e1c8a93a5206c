"""Helpers shared by the controller tests (imported as a plain module)."""

from __future__ import annotations

import numpy as np

BRANCHES = (-1, 1)


def planned_phis(f_cc: float = 10.0, mass: float = 0.43, g: float = 9.81):
    """Palm angles of the circle closed form at rest (equal load sharing, Section 4)."""
    ph = np.arctan2(mass * g / 2, f_cc)
    return ph, np.pi - ph


def random_task_point(rng: np.random.Generator):
    """A task-space point near the paper's workspace, a velocity and torques."""
    ph1, ph2 = planned_phis()
    zeta = np.array([rng.uniform(0.0, 0.4), 0.3, 0.0, ph1, ph2]) + rng.normal(size=5) * [
        0.01, 0.02, 0.2, 0.1, 0.1]
    zeta_dot = rng.normal(size=5) * 0.5
    tau = rng.normal(size=6) * 2.0
    c = rng.normal(size=2) * 0.01
    return zeta, zeta_dot, tau, c


class ClosedFormPlanSource:
    """Tests-only stand-in for the planner: the circle closed form of Section 4.

    Equal load sharing, f_i = f_r/2 +/- f_cc u with u perpendicular to f_r
    pointing from contact 1 to contact 2, phi_i = atan2(f_i); sinusoid of Eq. (35).
    Returns a dict with the Plan's column names.
    """

    def get_plan(self, request):
        R = request["object"]["shape"]["radius"]
        m = request["object"]["mass"]
        g = np.asarray(request.get("gravity", [0.0, -9.81]), dtype=float)
        tr = request["trajectory"]
        fcc = float(request["critical_force"])
        n = int(round(tr["duration"] * tr["rate"])) + 1
        t = np.arange(n) / tr["rate"]
        w = 2 * np.pi / tr["period"]
        A = tr["amplitude"]
        x = tr["x_init"] + A * (np.sin(w * t - np.pi / 2) + 1.0)  # Eq. (35)
        xd = A * w * np.cos(w * t - np.pi / 2)
        xdd = -A * w**2 * np.sin(w * t - np.pi / 2)
        xddd = -A * w**3 * np.cos(w * t - np.pi / 2)
        z = np.zeros(n)
        pose = np.column_stack([x, z + tr["y"], z + tr["phi"]])
        stack = lambda a: np.column_stack([a, z, z])
        fr = m * (np.column_stack([xdd, z]) - g)  # f_r = m r'' - w, Eq. (29)
        u = np.column_stack([fr[:, 1], -fr[:, 0]]) / np.linalg.norm(fr, axis=1)[:, None]
        f1 = fr / 2 + fcc * u
        f2 = fr / 2 - fcc * u
        phi1 = np.arctan2(f1[:, 1], f1[:, 0])
        phi2 = np.unwrap(np.arctan2(f2[:, 1], f2[:, 0]))
        dt = 1.0 / tr["rate"]
        d1 = lambda a: np.gradient(a, dt)
        n1 = np.column_stack([np.cos(phi1), np.sin(phi1)])
        n2 = np.column_stack([np.cos(phi2), np.sin(phi2)])
        P1 = pose[:, :2] - R * n1
        P2 = pose[:, :2] - R * n2
        e = (P2 - P1) / np.linalg.norm(P2 - P1, axis=1)[:, None]
        return dict(t=t, pose=pose, pose_dot=stack(xd), pose_ddot=stack(xdd),
                    pose_dddot=stack(xddd), phi1=phi1, phi2=phi2, phi1_dot=d1(phi1),
                    phi2_dot=d1(phi2), phi1_ddot=d1(d1(phi1)), phi2_ddot=d1(d1(phi2)),
                    contact1=P1, contact2=P2, e12=e, f1=f1, f2=f2, f_cc=z + fcc,
                    f_cc_desired=z + fcc, friction_angle1=z, friction_angle2=z,
                    resultant_force=fr)
