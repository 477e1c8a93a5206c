"""Checks shared by the planner's mutation tests of :mod:`planner.contact_general`."""

from __future__ import annotations

import numpy as np

from planner import contact_general as cg
from planner.contact_circle import circle_closed_form


def converges_from_circle_guess(shape, f_r, m_r, f_cc, phi_o) -> list[bool]:
    """Per sample, whether Newton on Eqs. (31)-(34) converges from the circle's closed form."""
    g = circle_closed_form(f_r, f_cc)
    z0 = np.column_stack([g.phi1, g.phi2, g.force1, g.force2])
    return cg._solve_exact(shape, z0, f_r[0], m_r[0], f_cc[0], phi_o[0])[1].tolist()


def assert_continued(shape, plan, f_r, m_r, f_cc, phi_o, i: int, j: int) -> None:
    """Sample ``i`` of ``plan`` is the root Newton finds from sample ``j``'s solution (to
    1e-12): continuation along the trajectory keeps one branch."""
    zj = np.array([[plan.phi1[j], plan.phi2[j], plan.force1[j], plan.force2[j]]])
    s = slice(i, i + 1)
    zc, ok, _ = cg._solve_exact(shape, zj, f_r[0][s], m_r[0][s], f_cc[0][s], phi_o[0][s])
    assert ok[0]
    np.testing.assert_allclose([plan.phi1[i], plan.phi2[i], plan.force1[i], plan.force2[i]],
                               zc[0], atol=1e-12)
