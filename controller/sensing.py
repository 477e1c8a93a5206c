"""The paper's sensing (Section 5.2, Table 1): palm tactile sensors and the object pose from them.

In the experiment of Paljug, Yun, Kumar 1992 the object's position and
orientation are not measured: "they are estimated from the joint encoder
readings *and* the measurements of the contact location from the tactile
sensor" (Section 5.3). This module gives both halves.

:class:`TactileSensor` -- a linear tactile strip along each palm (Interlink),
read through an ADC: the contact coordinate ``d_i`` [m] (from the palm centre
along ``t_i``) is ``gain * count + offset``, with Table 1's gain and offset
per robot. Table 1 prints the units as "mm/DAC" and "mm"; read literally a
count would be 5e-5 mm and a 12-bit range 0.2 um, so they are read as m per
count and m: a 12-bit range of 0.209 m, the width of a palm. The count is the
rounded (quantised) reading plus Gaussian noise, clipped to the ADC's range;
the paper gives no noise figure ("very noisy"), so it is a parameter [m].

:func:`estimate_pose` -- the object pose from the encoders and the two tactile
readings (Section 2.3's geometry): palm i's frame ``(E_i, n_i, t_i, phi_i)``
from the joint angles, the contact point ``P_i = E_i + d_i t_i`` on the palm,
the centre ``r_O = P_i + R n_i`` (averaged over the two palms), and the
orientation from rolling, ``phi_O = phi_i + (d_i - c_i) / R`` (averaged), with
the contact constants ``c_i`` of t = 0. It also returns the contact constants
that make the model's contact coordinates equal the readings,
``c_i' = d_i - R (phi_O - phi_i)``, which is how a model with fixed rolling
constants follows contacts that creep or slip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.arms import ArmParams, points_numeric

#: Table 1: tactile sensor gain [m per count] of robot 1 / robot 2 (see module docstring).
TABLE1_TACTILE_GAIN = (5.094e-5, 5.145e-5)
#: Table 1: tactile sensor offset [m] of robot 1 / robot 2.
TABLE1_TACTILE_OFFSET = (-0.15317, -0.15558)


class SensingError(ValueError):
    """Bad sensor parameters or readings."""


@dataclass(frozen=True)
class TactileSensor:
    """A palm's linear tactile sensor: d = gain * count + offset [m].

    Attributes
    ----------
    gain: metres per ADC count (Table 1).
    offset: metres at count 0 (Table 1).
    bits: ADC resolution; counts are clipped to [0, 2^bits - 1]. Not in the
        paper: 12 bits makes Table 1's gain span a palm.
    noise: standard deviation of the reading's noise [m] (before quantisation).
    """

    gain: float
    offset: float
    bits: int = 12
    noise: float = 0.0

    def __post_init__(self):
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise SensingError(f"gain = {self.gain!r} m/count: must be positive")
        if not np.isfinite(self.offset):
            raise SensingError(f"offset = {self.offset!r} m: must be finite")
        if not (isinstance(self.bits, int) and 1 <= self.bits <= 24):
            raise SensingError(f"bits = {self.bits!r}: an integer in [1, 24]")
        if not (np.isfinite(self.noise) and self.noise >= 0):
            raise SensingError(f"noise = {self.noise!r} m: must be >= 0")

    @property
    def resolution(self) -> float:
        """One count [m]."""
        return self.gain

    @property
    def range(self) -> tuple[float, float]:
        """The readable span of d [m]."""
        return self.offset, self.offset + self.gain * (2**self.bits - 1)

    def counts(self, d: float, rng: np.random.Generator | None = None) -> int:
        """The ADC count for a contact at d [m] (with noise if rng is given and noise > 0)."""
        if not np.isfinite(d):
            raise SensingError(f"contact coordinate d = {d!r}: must be finite (no contact?)")
        x = (d - self.offset) / self.gain
        if rng is not None and self.noise > 0:
            x += rng.normal(0.0, self.noise / self.gain)
        return int(np.clip(np.rint(x), 0, 2**self.bits - 1))

    def read(self, d: float, rng: np.random.Generator | None = None) -> float:
        """What the sensor reports for a contact at d [m]: quantised, noisy, clipped."""
        return self.gain * self.counts(d, rng) + self.offset


def table1_sensors(noise: float = 0.0, bits: int = 12) -> tuple[TactileSensor, TactileSensor]:
    """The two palms' sensors with Table 1's gains and offsets."""
    return tuple(TactileSensor(g, o, bits, noise)
                 for g, o in zip(TABLE1_TACTILE_GAIN, TABLE1_TACTILE_OFFSET))


def palm_frame_numeric(theta: np.ndarray, arm: ArmParams):
    """Palm centre E [m], outward normal n, tangent t, and phi [rad] from joint angles."""
    E = points_numeric(theta, arm)[3]
    phi = float(np.sum(theta))
    return E, np.array([np.cos(phi), np.sin(phi)]), np.array([-np.sin(phi), np.cos(phi)]), phi


@dataclass
class PoseEstimate:
    """Object pose from encoders and tactile contacts.

    zeta: (x_O, y_O, phi_O, phi_1, phi_2) [m, m, rad, rad, rad];
    c: contact constants c_i (2,) [m] consistent with the readings;
    centre_mismatch: distance between the two palms' centre estimates [m]
    (a consistency check: zero for exact readings of a rigid grasp).
    """

    zeta: np.ndarray
    c: np.ndarray
    centre_mismatch: float


def estimate_pose(theta: np.ndarray, d: np.ndarray, arms: tuple[ArmParams, ArmParams],
                  radius: float, c0: np.ndarray) -> PoseEstimate:
    """The object pose from joint angles theta (6,) [rad] and contact coordinates d (2,) [m].

    Section 2.3's rolling geometry (module docstring): r_O = E_i + d_i t_i + R n_i,
    phi_O = phi_i + (d_i - c_i) / R, each averaged over the two palms.
    """
    theta = np.asarray(theta, float).reshape(6)
    d = np.asarray(d, float).reshape(2)
    c0 = np.asarray(c0, float).reshape(2)
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(d))):
        raise SensingError("estimate_pose: joint angles and contact coordinates must be finite")
    if not radius > 0:
        raise SensingError(f"radius = {radius!r} m: must be positive")
    centres, phis, phi_O = [], [], []
    for k, arm in enumerate(arms):
        E, n, t, phi = palm_frame_numeric(theta[3 * k:3 * k + 3], arm)
        centres.append(E + d[k] * t + radius * n)  # P_i = r_O - R n_i (Section 2.3)
        phis.append(phi)
        phi_O.append(phi + (d[k] - c0[k]) / radius)  # d_i = R (phi_O - phi_i) + c_i
    r = 0.5 * (centres[0] + centres[1])
    po = float(np.mean(phi_O))
    c = d - radius * (po - np.array(phis))
    zeta = np.array([r[0], r[1], po, phis[0], phis[1]])
    return PoseEstimate(zeta, c, float(np.linalg.norm(centres[0] - centres[1])))


def contact_coordinates(q: np.ndarray, arms: tuple[ArmParams, ArmParams]) -> np.ndarray:
    """Where the ball touches each palm, d_i = t_i . (r_O - E_i) (2,) [m], from the state q (9,).

    The contact point of a disc on a flat palm is the foot of the centre on the palm
    line (Section 2.3: P_i = r_O - R n_i), so its coordinate along t_i is the centre's:
    what a tactile strip on the palm reads, for the rigid plant and, with penetration
    along n_i only, for MuJoCo's soft contacts.
    """
    q = np.asarray(q, float).reshape(9)
    d = np.zeros(2)
    for k, arm in enumerate(arms):
        E, _n, t, _phi = palm_frame_numeric(q[3 * k:3 * k + 3], arm)
        d[k] = float(t @ (q[6:8] - E))
    return d


class TactileSensing:
    """The per-tick sensing of Section 5.2: tactile contacts, then the pose from them.

    Every tick the palms' contact coordinates d_i are read (:func:`contact_coordinates`
    on the true arms; through Table 1's quantised sensors, or exact with Gaussian
    noise), and the object pose is estimated from the encoders (exact) and the
    readings with the controller's arms (:func:`estimate_pose`), with the contact
    constants c0 of t = 0 for phi_O. The estimate also gives the contact constants that
    make the controller's model agree with the readings.

    Parameters
    ----------
    true_arms: the plant's arms (where the palms really are).
    model_arms: the controller's arms (what the estimate assumes).
    radius: ball radius R [m].
    c0: contact constants at t = 0 [m].
    sensors: the two :class:`TactileSensor` (their noise is the readings' noise), or
        None for exact readings plus Gaussian ``noise`` [m].
    noise: standard deviation of exact readings' noise [m] (with sensors=None).
    rng: random generator of the noise.
    """

    def __init__(self, true_arms, model_arms, radius: float, c0: np.ndarray,
                 sensors: tuple[TactileSensor, TactileSensor] | None = None, noise: float = 0.0,
                 rng: np.random.Generator | None = None):
        self.true_arms = tuple(true_arms)
        self.model_arms = tuple(model_arms)
        self.radius = float(radius)
        self.c0 = np.asarray(c0, float).reshape(2).copy()
        self.sensors = sensors
        self.noise = float(noise)
        self.rng = rng if rng is not None else np.random.default_rng(0)

    def read(self, q: np.ndarray) -> np.ndarray:
        """The two tactile readings (2,) [m] at the state q (9,)."""
        d = contact_coordinates(q, self.true_arms)
        if self.sensors is not None:
            return np.array([s.read(x, self.rng) for s, x in zip(self.sensors, d)])
        if self.noise > 0:
            d = d + self.rng.normal(0.0, self.noise, 2)
        return d

    def __call__(self, q: np.ndarray, theta: np.ndarray | None = None) -> PoseEstimate:
        """The pose estimate (zeta, contact constants) from the encoders' joint angles theta
        (6,) [rad] (default: the true ones, q[:6]) and the readings at the true state q."""
        theta = np.asarray(q)[:6] if theta is None else theta
        return estimate_pose(theta, self.read(q), self.model_arms, self.radius, self.c0)
