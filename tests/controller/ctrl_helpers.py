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
