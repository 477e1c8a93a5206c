"""MuJoCo model (MJCF) of the two-arm, one-ball system, generated from a :class:`System`.

The model is the same planar system as :mod:`controller.arms` (Appendix B,
Table 1 of Paljug, Yun, Kumar 1992), built so that MuJoCo is an *outside*
plant: its own contact model (soft, elliptic friction cones) replaces the
rolling constraints of :mod:`controller.contact`, and nothing of the
project's dynamics is reused.

Layout (MuJoCo's x-y plane is the paper's plane; gravity is the System's
``(g_x, g_y, 0)``, so the paper's ``-y`` is down, and the camera ``paper``
looks down the z axis with y up):

- arm i: three bodies chained by hinges about z at the base ``base_i`` and at
  ``l_1``, ``l_2`` along the previous link, so MuJoCo's hinge angles are the
  paper's relative joint angles ``theta_ij``; each link's inertial is its mass
  ``m_j`` at ``c_j`` along the link with ``I_zz = I_j`` (Table 1);
- palm i: a flat box at the end of link 3, perpendicular to it, whose outer
  face passes through the palm centre ``E_i`` (``l_3`` along link 3), with
  half-length :attr:`System.palm_half_length` along the palm's tangent;
- the ball: a sphere of radius ``R`` on two slide joints (x, y) and a hinge
  (phi_O) about z, mass ``m_O`` and inertia ``M_O``.

So ``qpos = (theta_1 [3], theta_2 [3], x_O, y_O, phi_O)``: the full coordinates
``q`` of :mod:`controller.contact`, in the same order. One motor per joint,
gear 1, so ``ctrl`` is the torque vector ``tau`` [N m] of Eq. (5).

Contacts: only palm-ball pairs collide; ``condim = 3`` (no torsional or
rolling friction: the ball rolls freely, as the paper's model assumes),
the scenario's friction coefficient mu of Eq. (16) on both geoms, elliptic
cones. A rolling contact needs a stiff contact: :class:`ContactSettings`
refuses a step above 0.25 ms, a solref time constant above 0.5 ms (MuJoCo's
default, 0.02 s, lets a 0.43 kg ball squeezed at 10 N sink by millimetres and
creep along the palms), a time constant below two steps (which MuJoCo would
silently clamp) and an impedance below 0.9.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from controller.arms import ArmParams, System

#: Largest accepted simulation step [s].
MAX_TIMESTEP = 2.5e-4
#: Largest accepted solref time constant [s].
MAX_TIME_CONSTANT = 5e-4
#: Smallest accepted solimp impedance (d_0 and d_width).
MIN_IMPEDANCE = 0.9
INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
#: Default slip threshold on the contact-point tangential speed [m/s]: above the creep of
#: a held contact (tens of um/s) and the few mm/s of a contact engaging at t = 0.
SLIP_SPEED = 5e-3

PALM_THICKNESS = 0.01  # [m] visual and collision thickness of the palm boxes
PALM_DEPTH = 0.03  # [m] half-extent of the palms out of the plane (along z)
LINK_RADIUS = 0.012  # [m] visual capsules of the links (they never collide)
#: Contact margin of the palms [m]: a grasp planned at zero distance is in contact at t = 0
#: (MuJoCo makes contacts for dist < margin and pushes from dist = margin). Kept at 1 nm:
#: the contact surface moves out by as much, and the push it starts with (margin over the
#: squared time constant, 4 mm/s^2 of reference acceleration) is negligible; at 0.2 um
#: that push already added 0.9 N to the initial squeeze.
CONTACT_MARGIN = 1e-9


class MjcfError(ValueError):
    """Settings that cannot hold a rolling contact, or a model that does not fit them."""


def import_mujoco():
    """The mujoco module, or an MjcfError that names the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise MjcfError("MuJoCo is not installed: pip install 'rolling-contacts[mujoco]'") from None
    return mujoco


@dataclass(frozen=True)
class ContactSettings:
    """MuJoCo's numerical and contact settings for the rolling-contact plant.

    Attributes
    ----------
    timestep: simulation step [s], <= 0.25 ms.
    time_constant: solref time constant of the contacts [s], <= 0.5 ms and >= 2 steps.
    damping_ratio: solref damping ratio [-] (1: critical).
    solimp: MuJoCo's impedance (d_0, d_width, width [m], midpoint, power).
    integrator: one of Euler, RK4, implicit, implicitfast.
    impratio: MuJoCo's ratio of frictional to normal impedance [-] (>= 1). Soft
        friction creeps two ways. In a static hold, at about (1 - d) a_0 / (d b);
        measured on the paper's grasp, impratio 10 and 100 cut that 10 and 100
        times. In motion, the friction constraint lags like a damper: the contact
        slides at about the time constant times its tangential acceleration
        (measured: 9e-5 m/s at 0.5 ms, 4.5e-5 m/s at 0.25 ms), which impratio
        does not change. Default 1 (MuJoCo's), so the plain soft contact's creep
        is what the controller faces. (MuJoCo's no-slip post-solver was measured
        to leave this model's creep unchanged, so it is not offered.)
    cone: friction cone; only "elliptic" (the paper's circular cone in 3-D).
    """

    timestep: float = 2.5e-4
    time_constant: float = 5e-4
    damping_ratio: float = 1.0
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    integrator: str = "implicitfast"
    impratio: float = 1.0
    cone: str = "elliptic"

    def validate(self) -> ContactSettings:
        """Raise :class:`MjcfError` (one line naming the field) unless the settings are stiff."""
        ts, tc = self.timestep, self.time_constant
        if not (math.isfinite(ts) and 0 < ts <= MAX_TIMESTEP):
            raise MjcfError(f"timestep = {ts!r} s: must be in (0, {MAX_TIMESTEP}] s to resolve "
                            "a stiff rolling contact")
        if not (math.isfinite(tc) and tc > 0):
            raise MjcfError(f"time_constant = {tc!r} s: must be a positive number of seconds "
                            "(the direct stiffness/damping form of solref is not supported)")
        if tc > MAX_TIME_CONSTANT:
            raise MjcfError(f"time_constant = {tc:g} s is too soft to hold a rolling contact: "
                            f"need <= {MAX_TIME_CONSTANT:g} s (MuJoCo's default is 0.02 s)")
        if tc < 2 * ts * (1 - 1e-12):
            raise MjcfError(f"time_constant = {tc:g} s is below two steps ({2 * ts:g} s), "
                            "which MuJoCo would silently clamp: lower timestep")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio > 0):
            raise MjcfError(f"damping_ratio = {self.damping_ratio!r}: must be positive")
        si = tuple(float(x) for x in self.solimp)
        if len(si) != 5 or not all(math.isfinite(x) for x in si):
            raise MjcfError(f"solimp = {self.solimp!r}: need five finite numbers")
        if not (MIN_IMPEDANCE <= si[0] < 1 and MIN_IMPEDANCE <= si[1] < 1 and si[2] > 0):
            raise MjcfError(f"solimp = {si}: impedances d_0, d_width must be in "
                            f"[{MIN_IMPEDANCE}, 1) and width > 0 for a stiff contact")
        if self.integrator not in INTEGRATORS:
            raise MjcfError(f"integrator = {self.integrator!r}: one of {', '.join(INTEGRATORS)}")
        if self.cone != "elliptic":
            raise MjcfError(f"cone = {self.cone!r}: only 'elliptic' (the paper's circular cone)")
        if not (math.isfinite(self.impratio) and self.impratio >= 1):
            raise MjcfError(f"impratio = {self.impratio!r}: must be a number >= 1")
        return self

    @property
    def solref(self) -> tuple[float, float]:
        return (self.time_constant, self.damping_ratio)


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


def _arm_xml(k: int, arm: ArmParams, joint_friction: np.ndarray | None, half: float) -> str:
    """Bodies of arm k (1 or 2), nested link by link."""
    l, m, c, inertia = arm.lengths, arm.masses, arm.com, arm.inertia
    fl = np.zeros(3) if joint_friction is None else np.asarray(joint_friction, float)
    rgba = "0.55 0.6 0.7 1" if k == 1 else "0.7 0.6 0.55 1"
    out, close = [], []
    pos = (*arm.base, 0.0)
    for j in range(3):
        ind = "  " * (j + 2)
        out.append(f'{ind}<body name="arm{k}_link{j + 1}" pos="{_v(pos)}">')
        out.append(f'{ind}  <joint name="arm{k}_joint{j + 1}" type="hinge" axis="0 0 1" '
                   f'frictionloss="{_f(fl[j])}"/>')
        # Table 1: mass m_j at c_j along the link, inertia I_j about the COM (z axis)
        out.append(f'{ind}  <inertial pos="{_f(c[j])} 0 0" mass="{_f(m[j])}" '
                   f'diaginertia="{_v([inertia[j]] * 3)}"/>')
        out.append(f'{ind}  <geom name="arm{k}_link{j + 1}" type="capsule" '
                   f'fromto="0 0 0 {_f(l[j])} 0 0" size="{LINK_RADIUS}" rgba="{rgba}" '
                   'contype="0" conaffinity="0" group="1"/>')
        close.append(f"{ind}</body>")
        pos = (l[j], 0.0, 0.0)
    ind = "  " * 5
    # palm: outer face through E_i (x = l_3 in link 3's frame), normal along the link
    out.append(f'{ind}<geom name="palm{k}" type="box" class="palm" '
               f'pos="{_f(l[2] - PALM_THICKNESS / 2)} 0 0" '
               f'size="{_v([PALM_THICKNESS / 2, half, PALM_DEPTH])}"/>')
    out.append(f'{ind}<site name="palm{k}_centre" pos="{_f(l[2])} 0 0" size="0.004"/>')
    return "\n".join(out + close[::-1])


def mjcf_from_system(system: System, settings: ContactSettings | None = None, *,
                     joint_friction: np.ndarray | None = None,
                     keyframe_qpos: np.ndarray | None = None,
                     keyframe_ctrl: np.ndarray | None = None) -> str:
    """The MJCF text of ``system`` (module docstring for the layout).

    Parameters
    ----------
    system: arms, ball (radius, mass, inertia, mu), gravity, palm half-length.
    settings: contact and step settings; validated (too-soft settings raise MjcfError).
    joint_friction: (6,) Coulomb friction torque of each joint [N m], as MuJoCo's
        ``frictionloss`` (a true Coulomb constraint), or None for none.
    keyframe_qpos, keyframe_ctrl: (9,) q and (6,) tau of a keyframe ``initial``
        (e.g. the planned grasp and its holding torques), or None.
    """
    s = (settings or ContactSettings()).validate()
    b = system.ball
    mu = float(b.mu)
    if not (math.isfinite(mu) and mu > 0):
        raise MjcfError(f"friction coefficient mu = {mu!r}: must be a positive number")
    half = float(system.palm_half_length)
    if not (math.isfinite(half) and half > 0):
        raise MjcfError(f"palm_half_length = {half!r} m: must be positive")
    jf = None if joint_friction is None else np.asarray(joint_friction, float).reshape(6)
    gx, gy = system.gravity
    arms = [_arm_xml(1, system.arm1, None if jf is None else jf[:3], half),
            _arm_xml(2, system.arm2, None if jf is None else jf[3:], half)]
    key = ""
    if keyframe_qpos is not None:
        qp = np.asarray(keyframe_qpos, float).reshape(9)
        ct = np.zeros(6) if keyframe_ctrl is None else np.asarray(keyframe_ctrl, float).reshape(6)
        key = (f'  <keyframe>\n    <key name="initial" qpos="{_v(qp)}" qvel="{_v(np.zeros(9))}" '
               f'ctrl="{_v(ct)}"/>\n  </keyframe>\n')
    motors = "\n".join(f'    <motor name="arm{k}_motor{j}" joint="arm{k}_joint{j}" gear="1"/>'
                       for k in (1, 2) for j in (1, 2, 3))
    R = float(b.radius)
    return f"""<mujoco model="rolling-contacts">
  <!-- Generated by controller.mjcf from a controller.arms.System (Table 1 of
       Paljug, Yun, Kumar 1992). Plane: x-y; qpos = (theta_1, theta_2, x_O, y_O, phi_O). -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep={quoteattr(_f(s.timestep))} gravity="{_f(gx)} {_f(gy)} 0"
          cone="{s.cone}" integrator="{s.integrator}" impratio="{_f(s.impratio)}">
    <flag energy="enable"/>
  </option>
  <size memory="2M"/>
  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <default>
    <joint damping="0" armature="0"/>
    <geom contype="0" conaffinity="0" condim="3" friction="{_f(mu)} 0 0"
          solref="{_v(s.solref)}" solimp="{_v(s.solimp)}"/>
    <default class="palm">
      <geom contype="1" conaffinity="2" margin="{CONTACT_MARGIN!r}" rgba="0.2 0.3 0.8 1"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0.2 0.2 2.0" dir="0 0 -1" directional="true"/>
    <camera name="paper" pos="0.2 0.25 1.6" xyaxes="1 0 0 0 1 0"/>
    <geom name="floor" type="plane" pos="0.2 0.2 -0.1" size="0.6 0.6 0.01" rgba="0.92 0.92 0.9 1"/>
{arms[0]}
{arms[1]}
    <body name="ball" pos="0 0 0">
      <joint name="ball_x" type="slide" axis="1 0 0"/>
      <joint name="ball_y" type="slide" axis="0 1 0"/>
      <joint name="ball_phi" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{_f(b.mass)}" diaginertia="{_v([b.I] * 3)}"/>
      <geom name="ball" type="sphere" size="{_f(R)}" contype="2" conaffinity="1"
            rgba="0.9 0.5 0.1 0.8"/>
      <site name="ball_mark" pos="{_f(0.8 * R)} 0 0" size="0.008" rgba="0 0 0 1"/>
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
{key}</mujoco>
"""


def check_model(model) -> None:
    """Refuse a compiled MjModel whose palm-ball contacts are too soft to roll.

    Reads what MuJoCo will use: the step, the cone, each palm's and the ball's
    solref and solimp (and the global override, when enabled), so an edited
    XML is checked as strictly as generated settings.
    """
    mujoco = import_mujoco()

    names = ("palm1", "palm2", "ball")
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]
    if min(ids) < 0:
        raise MjcfError("model has no geoms named palm1, palm2 and ball: not a rolling-contacts "
                        "model (write one with `rolling-contacts mjcf`)")
    if model.opt.cone != mujoco.mjtCone.mjCONE_ELLIPTIC:
        raise MjcfError("option cone: only 'elliptic' (the paper's circular cone) is supported")
    integ = {int(mujoco.mjtIntegrator.mjINT_EULER): "Euler",
             int(mujoco.mjtIntegrator.mjINT_RK4): "RK4",
             int(mujoco.mjtIntegrator.mjINT_IMPLICIT): "implicit",
             int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST): "implicitfast"}.get(
                 int(model.opt.integrator), "other")
    pairs = [(model.geom_solref[i], model.geom_solimp[i]) for i in ids]
    if model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_OVERRIDE:
        pairs = [(model.opt.o_solref, model.opt.o_solimp)]
    for solref, solimp in pairs:
        ContactSettings(timestep=float(model.opt.timestep), time_constant=float(solref[0]),
                        damping_ratio=float(solref[1]),
                        solimp=tuple(float(x) for x in solimp), integrator=integ,
                        impratio=float(model.opt.impratio)).validate()


def load_model(xml: str):
    """Compile MJCF text into an MjModel and check its contact settings."""
    mujoco = import_mujoco()

    model = mujoco.MjModel.from_xml_string(xml)
    check_model(model)
    return model
