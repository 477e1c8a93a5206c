"""The paper's simulation scenario as a plan request (Section 5.1).

Eq. (35) with x_O,init = 0, amplitude 0.2 m, T_m = 4 s, y_O = 0.3 m, phi_O = 0,
f_cc^d = 10 N, 8 s at 1 kHz, and the default ball (radius 0.11 m, mass 0.43 kg,
inertia (2/3) m R^2, mu = 0.5). ``examples/paper.json`` is this document (a
test holds them equal); the controller and the service take it from here.
"""

from __future__ import annotations

import copy

_PAPER_REQUEST = {
    "object": {
        "shape": {"kind": "circle", "radius": 0.11},
        "mass": 0.43,
        "inertia": 2.0 / 3.0 * 0.43 * 0.11**2,
    },
    "friction_coefficient": 0.5,
    "critical_force": 10.0,
    "trajectory": {
        "kind": "sinusoid",
        "x_init": 0.0,
        "y": 0.3,
        "phi": 0.0,
        "amplitude": 0.2,
        "period": 4.0,
        "duration": 8.0,
        "rate": 1000.0,
    },
    "gravity": [0.0, -9.81],
    "external_wrench": [0.0, 0.0, 0.0],
    "backend": "closed-form",
}


def paper_request() -> dict:
    """Return a fresh copy of the paper's plan request (a JSON-ready dict)."""
    return copy.deepcopy(_PAPER_REQUEST)
