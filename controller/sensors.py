"""What the controller measures (Section 5.2): tactile contact locations and robot 1's force.

The object pose is estimated from both palms' tactile sensors: each measures
its contact coordinate d_i with Gaussian noise, and the pose follows from the
rolling geometry of the disc (a shift of d_i along the palm moves the ball by
half of it along t_i and turns it by d_i / R, averaged over the palms). The
force loop can read e12' F_1 from robot 1's wrist sensor (one period old, with
Gaussian noise) instead of the model.

Backlash (Section 5.3 names it among the experiment's error sources): the
encoders sit on the motor side of the gears, so with a play of ``backlash`` [rad]
per joint the motor leads the link by half the play on the side the torque
pushes: an encoder reads ``theta + (backlash / 2) sign(tau)``.
"""

from __future__ import annotations

import numpy as np

from controller.reference import disc_e12


class Sensors:
    """Noisy measurements drawn from one random generator.

    Parameters
    ----------
    rng: the scenario's generator.
    radius: ball radius R [m].
    tactile_noise: standard deviation of each d_i [m].
    force_noise: standard deviation of each component of F_1 [N].
    force_from_sensor: read e12' F_1 from the sensor (else None: the model's).
    backlash: gear play of each joint [rad] between motor-side encoder and link.
    """

    def __init__(self, rng: np.random.Generator, radius: float, tactile_noise: float = 0.0,
                 force_noise: float = 0.0, force_from_sensor: bool = False,
                 backlash: float = 0.0):
        self.rng = rng
        self.R = radius
        self.tactile_noise = tactile_noise
        self.force_noise = force_noise
        self.force_from_sensor = force_from_sensor
        self.backlash = float(backlash)

    def encoders(self, theta: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint angles (6,) [rad] as the motor-side encoders read them under torques tau [N m]."""
        theta = np.asarray(theta, dtype=float)
        if self.backlash == 0.0:
            return theta.copy()
        return theta + 0.5 * self.backlash * np.sign(np.asarray(tau, dtype=float))

    def pose(self, zeta: np.ndarray) -> np.ndarray:
        """The task-space point as measured (object pose from tactile d_i; palms exact)."""
        zeta_m = zeta.copy()
        if self.tactile_noise > 0:
            dd = self.rng.normal(0.0, self.tactile_noise, 2)
            t1 = np.array([-np.sin(zeta[3]), np.cos(zeta[3])])
            t2 = np.array([-np.sin(zeta[4]), np.cos(zeta[4])])
            zeta_m[0:2] += 0.5 * (dd[0] * t1 + dd[1] * t2)
            zeta_m[2] += 0.5 * (dd[0] + dd[1]) / self.R
        return zeta_m

    def force(self, f1_last: np.ndarray, zeta_m: np.ndarray) -> float | None:
        """e12' F_1 from robot 1's sensor (its latest sample), or None when not used."""
        if not self.force_from_sensor:
            return None
        F1m = f1_last + self.rng.normal(0.0, self.force_noise, 2)
        return float(disc_e12(zeta_m[3], zeta_m[4])[0] @ F1m)
