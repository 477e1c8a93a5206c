"""Contact-location (rolling) planning, Section 4 of Paljug, Yun, Kumar (1992).

Given the resultant f_r, m_r that the palms must supply (Eqs. (29)-(30)), choose
the contact points so that each contact force lies along its contact normal
(zero friction angle, the centre of the friction cone), with the critical
contact carrying the desired critical contact force:

    |f_1| n_1(s_1) + |f_2| n_2(s_2) = f_r                                  Eq. (31)
    rho_1(s_1) x |f_1| n_1 + rho_2(s_2) x |f_2| n_2 = m_r                  Eq. (32)
    f_1 . e_12(s_1, s_2) = f_cc^d                                          Eq. (33)
    -f_2 . e_12(s_1, s_2) >= f_cc^d                                        Eq. (34)

Eq. (34) is printed as ``f_2 . e_12 >= f_cc^d``; Eq. (19) makes clear that the
component of f_2 along e_12 is negative, so the sign is restored here.

The contact coordinate s_i is replaced by psi_i, the angle of the outward
normal in the body frame (see :mod:`planner.shapes`); with flat palms the palm
orientation is then phi_i = phi_O + psi_i - pi (the inward normal direction).

* Circle: closed form of Figure 6, :mod:`planner.contact_circle`.
* Other convex shapes: Newton with continuation and a bounded minimax
  fallback, :mod:`planner.contact_general`.

This module dispatches between them; the names below are re-exported.
"""

from __future__ import annotations

import numpy as np

from planner.contact_circle import ContactPlan, circle_closed_form, singular_resultant
from planner.contact_general import (  # noqa: F401 (re-exported)
    MINIMAX_BOX,
    _minimax_objective,
    contact_geometry,
    general_shape,
    minimax_contacts,
    residual_and_jacobian,
)
from planner.grasp import friction_angles  # noqa: F401 (re-exported)
from planner.plane import angle_with_rates, cross2, perp, rotate, unit  # noqa: F401
from planner.shapes import Circle, SupportShape


def plan_contacts(shape: SupportShape, f_r, m_r, f_cc, phi_o, t) -> ContactPlan:
    """Dispatch: circle with m_r = 0 everywhere -> closed form; otherwise the general solver."""
    if isinstance(shape, Circle):
        # Figure 6 solves (31)-(34) wherever m_r = 0; where m_r != 0 no root exists (every
        # normal force passes through the centre) and the moment-free contacts are kept:
        # the larger friction angle has no minimum near the plan, it falls slowly as the
        # whole grasp rolls round the ball (0.196 -> 0.182 deg over 0.4 rad, m_r = -7.7e-3
        # N m, in the tests), a marginal gain for a large, discontinuous roll. The
        # allocation supplies m_r by friction and the friction angles are reported.
        plan = circle_closed_form(f_r, f_cc)
        plan.exact = np.abs(m_r[0]) <= 1e-12 * (1 + np.linalg.norm(f_r[0], axis=1))
        plan.force1 = np.where(plan.exact, plan.force1, np.nan)
        plan.force2 = np.where(plan.exact, plan.force2, np.nan)
    else:
        plan = general_shape(shape, f_r, m_r, f_cc, phi_o, t)
    plan.singular = singular_resultant(f_r[0], f_cc[0])
    return plan
