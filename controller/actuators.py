"""From the controller's torque to the joints' (Section 5.2): friction compensation, DAC.

The controller's torque is held over each control period (zero-order hold).
The actuator stage adds the controller's estimate of the joint Coulomb
friction, ``F_est tanh(theta_dot / eps)`` (Table 1 friction constants, off by
the scenario's estimate error), and rounds to one DAC count per joint
(Table 1 torque constants) when the scenario quantises.
"""

from __future__ import annotations

import numpy as np


class Actuators:
    """Friction compensation and torque quantisation of both arms (6 joints).

    Parameters
    ----------
    compensation: estimated Coulomb friction torque per joint (6,) [N m], or None.
    smoothing: tanh width eps [rad/s] of the compensation.
    resolution: one DAC count per joint (6,) [N m], or None (no quantisation).
    """

    def __init__(self, compensation: np.ndarray | None = None, smoothing: float = 0.01,
                 resolution: np.ndarray | None = None):
        self.compensation = compensation
        self.smoothing = smoothing
        self.resolution = resolution

    def __call__(self, tau: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The torque the joints get [N m] for a commanded ``tau`` at joint rates ``qd``."""
        applied = np.array(tau, dtype=float)
        if self.compensation is not None:
            applied += self.compensation * np.tanh(qd[:6] / self.smoothing)
        if self.resolution is not None:
            applied = np.round(applied / self.resolution) * self.resolution
        return applied
