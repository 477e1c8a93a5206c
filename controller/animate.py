"""Animation of a grasp: arms, palms, ball, contacts, contact forces and friction cones.

One drawing, two sources:

- a **plan** (:func:`scene_from_plan`, :func:`animate_plan`): the desired motion, arms
  drawn from the plan's joint angles ``theta1``, ``theta2`` when it carries them, else
  from the inverse kinematics of :mod:`controller.arms` on the simulator's elbow
  branches, with the contacts at the palm centres at t = 0 as the simulator starts;
- a **simulation output directory** (:func:`scene_from_run`, :func:`animate_run`): the
  true state, with the planned contacts and ball outline drawn as ghosts.

What is drawn at each frame (world frame, x right, y up, metres): links of both 3-R arms
from their joint angles (Appendix B, Table 1), the flat palms (perpendicular to link 3,
centred on its end ``E_i``), the ball with a diameter marking its rotation ``phi_O``, the
contact points ``P_i``, the forces ``f_i`` of the palms on the ball as arrows from
``P_i`` (scale ``force_scale`` [m/N]), the friction cones of Eq. (16) (half-angle
``atan(mu)`` about the inward normal ``n_i``) coloured by their margin
``atan(mu) - |friction angle_i|`` (green: centred, yellow: near the edge, red: the force
has left the cone), the desired path of the ball's centre, and a time stamp.

Files: ``.mp4`` through ffmpeg from ``imageio-ffmpeg`` (the binary ships in its wheel),
``.gif`` through Pillow. Frame ``k`` shows time ``t_0 + k * speed / fps``; there are
``floor((t_end - t_0) * fps / speed) + 1`` frames, so the first shows ``t_0`` and the
file plays for ``frames / fps`` seconds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controller.arms import ArmParams, System, points_numeric

#: Colour of the ball's face; unique in the drawing so its pixels can be found again.
BALL_COLOUR = "#d5dde8"


class AnimationError(ValueError):
    """Input that cannot be animated (wrong file, missing column, out of reach, ...)."""


@dataclass
class Scene:
    """Everything the drawing needs, per sample. SI units, radians, world frame.

    Attributes
    ----------
    t: sample times (N,) [s].
    pose: drawn object pose (N, 3): x_O [m], y_O [m], phi_O [rad].
    theta1, theta2: joint angles of robot 1 and 2 (N, 3) [rad] (relative, Appendix B).
    contact1, contact2: contact points P_i (N, 2) [m].
    f1, f2: forces of palm i on the ball (N, 2) [N].
    friction_angle1, friction_angle2: signed angle from n_i to f_i (N,) [rad].
    mu: friction coefficient of Eq. (16) [-].
    radius: ball radius R [m].
    path: desired path of the ball's centre (M, 2) [m].
    ghost_pose, ghost_contact1, ghost_contact2: planned pose and contacts (N, 3) / (N, 2),
        drawn as ghosts over a simulated run; None for a plan.
    sample_status: planner's status per sample, or None.
    title: figure title (scenario and key parameters).
    """

    t: np.ndarray
    pose: np.ndarray
    theta1: np.ndarray
    theta2: np.ndarray
    contact1: np.ndarray
    contact2: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    friction_angle1: np.ndarray
    friction_angle2: np.ndarray
    mu: float
    radius: float
    path: np.ndarray
    arm1: ArmParams = field(default_factory=lambda: System().arm1)
    arm2: ArmParams = field(default_factory=lambda: System().arm2)
    palm_half_length: float = 0.075
    ghost_pose: np.ndarray | None = None
    ghost_contact1: np.ndarray | None = None
    ghost_contact2: np.ndarray | None = None
    sample_status: list[str] | None = None
    title: str = ""

    def margins(self, k: int) -> tuple[float, float]:
        """Cone margins atan(mu) - |friction angle_i| of both contacts at sample k [rad]."""
        cone = math.atan(self.mu)
        return (cone - abs(float(self.friction_angle1[k])),
                cone - abs(float(self.friction_angle2[k])))


# --------------------------------------------------------------------------- joint angles


def joint_angles_by_ik(pose: np.ndarray, phi1: np.ndarray, phi2: np.ndarray,
                       system: System | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (N, 3) of both arms for a task-space path, on the simulator's branches.

    The palm centres follow the rolling constraint of Section 2.3,
    ``d_i = R (phi_O - phi_i) + c_i``, with ``c_i`` chosen so that the contacts sit at
    the palm centres at the first sample (the simulator's start); the joint angles are
    then :func:`controller.task_space.q_of_zeta`, the analytic inverse kinematics of
    :func:`controller.arms.inverse_kinematics` that plant and controller use.
    """
    import casadi as ca

    from controller.task_space import q_of_zeta

    system = system or System()
    R = system.ball.radius
    branches = system.elbows  # the elbows of planner.arms (DEFAULT_ELBOWS unless set)
    pose = np.asarray(pose, dtype=float)
    zeta = np.column_stack([pose, phi1, phi2])
    c = -R * (zeta[0, 2] - zeta[0, 3:5])  # d_i(0) = 0
    zs, ps, cs = ca.SX.sym("zeta", 5), ca.SX.sym("p", 33), ca.SX.sym("c", 2)
    q, cos2 = q_of_zeta(zs, ps, cs, branches)
    f = ca.Function("ik", [zs, ps, cs], [q, cos2]).map(len(zeta))
    q_all, cos_all = (np.asarray(v) for v in f(zeta.T, system.vector(), c))
    bad = np.nonzero(np.any(np.abs(cos_all) > 1.0, axis=0))[0]
    if len(bad):
        k = int(bad[0])
        raise AnimationError(f"pose at sample {k} is out of reach of the arms "
                             f"(cos theta_2 = {cos_all[:, k].round(4).tolist()})")
    return q_all[0:3].T.copy(), q_all[3:6].T.copy()


def _circle_radius(pose: np.ndarray, contact1: np.ndarray, contact2: np.ndarray) -> float:
    d = np.r_[np.linalg.norm(contact1 - pose[:, :2], axis=1),
              np.linalg.norm(contact2 - pose[:, :2], axis=1)]
    R = float(np.median(d))
    spread = float(d.max() - d.min())
    if not np.isfinite(R) or R <= 0 or spread > 1e-6 * max(R, 1.0):
        raise AnimationError(
            f"contacts lie {d.min():.6f} to {d.max():.6f} m from the object's centre: only a "
            f"circle can be drawn (give a plan of a circle, or one with theta1/theta2)")
    return R


# -------------------------------------------------------------------------------- plans


def _field(plan: Any, name: str):
    if isinstance(plan, dict):
        return plan.get(name)
    return getattr(plan, name, None)


def scene_from_plan(plan: Any, system: System | None = None, title: str | None = None) -> Scene:
    """A :class:`Scene` of a plan (a ``planner.models.Plan`` or its JSON as a dict).

    The ball radius is read back from the contacts (``|r_O - P_i|``, a circle), and the
    friction coefficient from the plan's margin, ``atan(mu) = friction_margin +
    max_i |friction angle_i|`` (median over the samples).
    """
    need = ("t", "pose", "phi1", "phi2", "contact1", "contact2", "f1", "f2",
            "friction_angle1", "friction_angle2", "friction_margin")
    missing = [k for k in need if _field(plan, k) is None]
    if missing:
        raise AnimationError(f"plan has no field {missing[0]!r} (is this a plan JSON?)")
    a = {k: np.asarray(_field(plan, k), dtype=float) for k in need}
    R = _circle_radius(a["pose"], a["contact1"], a["contact2"])
    base = system or System()
    from dataclasses import replace

    system = replace(base, ball=replace(base.ball, radius=R))
    th1, th2 = _field(plan, "theta1"), _field(plan, "theta2")
    if th1 is not None and th2 is not None:
        theta1, theta2 = np.asarray(th1, dtype=float), np.asarray(th2, dtype=float)
    else:
        theta1, theta2 = joint_angles_by_ik(a["pose"], a["phi1"], a["phi2"], system)
    cone = np.median(a["friction_margin"]
                     + np.maximum(np.abs(a["friction_angle1"]), np.abs(a["friction_angle2"])))
    status = _field(plan, "sample_status")
    status = [getattr(s, "value", s) for s in status] if status is not None else None
    fcc = np.asarray(_field(plan, "f_cc_desired") if _field(plan, "f_cc_desired") is not None
                     else [np.nan], dtype=float)
    title = title or (f"plan: {a['t'][-1] - a['t'][0]:.1f} s, ball R = {R:.3f} m, "
                      f"mu = {math.tan(cone):.2f}, f_cc^d = {np.median(fcc):.1f} N")
    return Scene(t=a["t"], pose=a["pose"], theta1=theta1, theta2=theta2,
                 contact1=a["contact1"], contact2=a["contact2"], f1=a["f1"], f2=a["f2"],
                 friction_angle1=a["friction_angle1"], friction_angle2=a["friction_angle2"],
                 mu=float(math.tan(cone)), radius=R, path=a["pose"][:, :2].copy(),
                 arm1=system.arm1, arm2=system.arm2, palm_half_length=system.palm_half_length,
                 sample_status=status, title=title)


# --------------------------------------------------------------------------------- runs

def documented_columns(raw: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A run's arrays (``Result.traj`` or trajectory.npz) by their documented column names.

    trajectory.npz carries the documented columns (:data:`controller.output.COLUMNS`)
    already, and they pass through; a ``Result.traj`` (``zeta``, ``q``, ...) is turned
    into them by :func:`controller.output.columns`, the one mapping. One-dimensional
    arrays with no documented name (``y2_meas``, ...) are kept under their own name.
    """
    from controller.output import columns

    cols = {k: np.asarray(v, dtype=float) for k, v in raw.items() if np.ndim(v) == 1}
    if "zeta" in raw and "x" not in raw:
        cols.update(columns(raw))
    return cols


def load_run(run_dir: Path | str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Columns of a simulation output directory by their documented names, and its metrics.

    Names: ``t, x, y, phi_o, x_d, y_d, phi_o_d, phi1, phi2, phi1_planned,
    phi2_planned, f1_x, f1_y, f2_x, f2_y, f_cc, f_cc_d, friction_angle1,
    friction_angle2, tau1_1..tau1_3, tau2_1..tau2_3, theta1_1..theta1_3,
    theta2_1..theta2_3`` (SI units, radians). A file that already has these names is
    read as it is (:func:`documented_columns`).
    """
    run_dir = Path(run_dir)
    npz = run_dir / "trajectory.npz"
    if not npz.is_file():
        raise AnimationError(f"{run_dir}: no trajectory.npz (is this a `simulate` output "
                             f"directory?)")
    with np.load(npz) as data:
        cols = documented_columns({k: np.asarray(data[k]) for k in data.files})
    for k in ("t", "x", "y", "phi_o", "phi1", "phi2", "f1_x", "f1_y", "f2_x", "f2_y"):
        if k not in cols:
            raise AnimationError(f"{npz}: no column {k!r}")
    metrics = {}
    mpath = run_dir / "metrics.json"
    if mpath.is_file():
        metrics = json.loads(mpath.read_text())
    return cols, metrics


def scene_from_run(run_dir: Path | str, system: System | None = None,
                   title: str | None = None) -> Scene:
    """A :class:`Scene` of a simulated run: true state, planned contacts as ghosts.

    The ball radius comes from the arms' forward kinematics at t = 0, ``R = n_i . (r_O -
    E_i)`` (the contact constraint of Section 2.3), and must agree between the two palms
    to 1 mm, which checks that ``system`` holds the arms that were simulated.
    """
    c, metrics = load_run(run_dir)
    system = system or System()
    pose = np.column_stack([c["x"], c["y"], c["phi_o"]])
    if all(f"theta{i}_{j}" in c for i in (1, 2) for j in (1, 2, 3)):
        theta1 = np.column_stack([c[f"theta1_{j}"] for j in (1, 2, 3)])
        theta2 = np.column_stack([c[f"theta2_{j}"] for j in (1, 2, 3)])
    else:
        theta1, theta2 = joint_angles_by_ik(pose, c["phi1"], c["phi2"], system)
    radii = []
    for th, arm in ((theta1[0], system.arm1), (theta2[0], system.arm2)):
        E = points_numeric(th, arm)[3]
        n = np.array([math.cos(th.sum()), math.sin(th.sum())])
        radii.append(float(n @ (pose[0, :2] - E)))
    if abs(radii[0] - radii[1]) > 1e-3 or min(radii) <= 0:
        raise AnimationError(f"{run_dir}: the palms are {radii[0]:.4f} m and {radii[1]:.4f} m "
                             f"from the ball's centre at t = 0: not the arms of this system")
    R = 0.5 * (radii[0] + radii[1])

    def contact(px, py, phi):
        return np.column_stack([px - R * np.cos(phi), py - R * np.sin(phi)])  # P_i = r_O - R n_i

    cone = metrics.get("friction_cone_half_angle_rad")
    mu = math.tan(cone) if cone is not None else system.ball.mu
    ghost = None
    g1 = g2 = None
    if all(k in c for k in ("x_d", "y_d", "phi_o_d", "phi1_planned", "phi2_planned")):
        ghost = np.column_stack([c["x_d"], c["y_d"], c["phi_o_d"]])
        g1 = contact(c["x_d"], c["y_d"], c["phi1_planned"])
        g2 = contact(c["x_d"], c["y_d"], c["phi2_planned"])
    path = ghost[:, :2].copy() if ghost is not None else pose[:, :2].copy()
    zeros = np.zeros(len(c["t"]))
    name = metrics.get("scenario", Path(run_dir).name)
    ff = metrics.get("feedforward_phi")
    plant = metrics.get("plant", "rigid")
    title = title or (f"simulation: scenario {name}"
                      + ("" if plant == "rigid" else f" on {plant}")
                      + f", ball R = {R:.3f} m, mu = {mu:.2f}"
                      + ("" if ff is None else f", {'with' if ff else 'without'} phi "
                                               f"feed-forward"))
    return Scene(t=c["t"], pose=pose, theta1=theta1, theta2=theta2,
                 contact1=contact(c["x"], c["y"], c["phi1"]),
                 contact2=contact(c["x"], c["y"], c["phi2"]),
                 f1=np.column_stack([c["f1_x"], c["f1_y"]]),
                 f2=np.column_stack([c["f2_x"], c["f2_y"]]),
                 friction_angle1=c.get("friction_angle1", zeros),
                 friction_angle2=c.get("friction_angle2", zeros), mu=mu, radius=R, path=path,
                 arm1=system.arm1, arm2=system.arm2,
                 palm_half_length=metrics.get("palm_half_length_m", system.palm_half_length),
                 ghost_pose=ghost, ghost_contact1=g1, ghost_contact2=g2, title=title)


# ------------------------------------------------------------------------------ drawing


def margin_colour(margin: float, cone: float) -> tuple[float, float, float, float]:
    """RGBA of a friction cone: RdYlGn by margin / cone half-angle, pure red outside."""
    import matplotlib

    if margin < 0:
        return (0.85, 0.0, 0.0, 1.0)
    return tuple(matplotlib.colormaps["RdYlGn"](0.15 + 0.85 * min(margin / cone, 1.0)))


def frame_times(t0: float, t1: float, fps: float, speed: float) -> np.ndarray:
    """Times shown by the frames [s]: ``t0 + k speed / fps``, k = 0 .. floor((t1-t0) fps/speed)."""
    if not (fps > 0 and speed > 0 and math.isfinite(fps) and math.isfinite(speed)):
        raise AnimationError(f"fps and speed must be positive numbers (got {fps}, {speed})")
    n = math.floor((t1 - t0) * fps / speed + 1e-9) + 1
    return t0 + np.arange(n) * speed / fps


class Drawing:
    """The matplotlib figure of a :class:`Scene`; :meth:`show` moves it to a time.

    Its artists are attributes (``ball``, ``mark``, ``links``, ``palms``, ``arrows``,
    ``cones``, ``stamp``) so a test can read what was drawn.
    """

    def __init__(self, scene: Scene, figsize=(8.0, 6.4), dpi: int = 100,
                 force_scale: float | None = None):
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle, FancyArrow, Polygon

        self.s = s = scene
        self.fig = Figure(figsize=figsize, dpi=dpi)
        self.ax = ax = self.fig.add_axes([0.09, 0.17, 0.88, 0.74])
        fmax = float(np.nanmax(np.abs(np.r_[s.f1.ravel(), s.f2.ravel(), 1e-9])))
        self.force_scale = force_scale or 0.8 * s.radius / fmax  # [m/N]
        self.cone_length = 0.9 * s.radius
        self.cone = math.atan(s.mu)

        pts = [self._points(k) for k in np.linspace(0, len(s.t) - 1, 40).astype(int)]
        xy = np.concatenate([np.concatenate(p) for p in pts] + [s.path])
        lo = np.minimum(xy.min(axis=0), s.pose[:, :2].min(axis=0) - s.radius) - 0.05
        hi = np.maximum(xy.max(axis=0), s.pose[:, :2].max(axis=0) + s.radius) + 0.05
        # equal scales: widen the span that is short for the axes' shape (in pixels)
        box = ax.get_position()
        shape = (box.width * figsize[0]) / (box.height * figsize[1])
        span, mid = hi - lo, 0.5 * (hi + lo)
        span = np.maximum(span, [span[1] * shape, span[0] / shape])
        ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
        ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_title(s.title, fontsize=9)

        (self.path_line,) = ax.plot(s.path[:, 0], s.path[:, 1], ls="--", lw=0.8,
                                    color="0.45", zorder=1)
        self.ghost_ball = None
        if s.ghost_pose is not None:
            self.ghost_ball = Circle((0, 0), s.radius, fill=False, ls=":", lw=1.0,
                                     ec="0.35", zorder=6)
            ax.add_patch(self.ghost_ball)
            (self.ghost_contacts,) = ax.plot([], [], "o", mfc="none", mec="0.2", ms=7,
                                             zorder=9)
        self.ball = Circle((0, 0), s.radius, fc=BALL_COLOUR, ec="#4a5566", lw=1.2, zorder=3)
        ax.add_patch(self.ball)
        (self.mark,) = ax.plot([], [], color="#4a5566", lw=2.0, marker="o", markevery=[1], ms=5,
                               zorder=4)
        self.links = [ax.plot([], [], "-o", color=c, lw=4, ms=5, mfc="white", zorder=5)[0]
                      for c in ("#2f6db5", "#8a3ab9")]
        self.palms = [ax.plot([], [], color="k", lw=5, solid_capstyle="butt", zorder=6)[0]
                      for _ in range(2)]
        self.cones = [Polygon(np.zeros((3, 2)), closed=True, lw=1.5, zorder=7)
                      for _ in range(2)]
        for c in self.cones:
            ax.add_patch(c)
        self.arrows = [FancyArrow(0, 0, 0, 0, width=0.004, head_width=0.016, head_length=0.02,
                                  length_includes_head=True, color="#c0392b", zorder=8)
                       for _ in range(2)]
        for a in self.arrows:
            ax.add_patch(a)
        (self.contacts,) = ax.plot([], [], "o", color="k", ms=4, zorder=9)
        self.stamp = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", fontsize=10,
                             family="monospace")
        handles = [Line2D([], [], ls="--", color="0.45", label="desired path of the centre"),
                   Line2D([], [], color="#c0392b", lw=2,
                          label=f"contact force (1 N = {1e3 * self.force_scale:.1f} mm)"),
                   Polygon(np.zeros((3, 2)), fc=margin_colour(self.cone, self.cone), alpha=0.6,
                           label=f"friction cone, atan(mu) = {math.degrees(self.cone):.1f} deg"),
                   Polygon(np.zeros((3, 2)), fc=margin_colour(-1, 1), alpha=0.6,
                           label="force outside its cone"),
                   Line2D([], [], color="#4a5566", label="ball and its rotation mark")]
        if s.ghost_pose is not None:
            handles.append(Line2D([], [], ls=":", marker="o", mfc="none", color="0.35",
                                  label="planned ball and contacts"))
        self.fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=7.5,
                        frameon=False)
        self.k = None

    def _points(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        return (points_numeric(self.s.theta1[k], self.s.arm1),
                points_numeric(self.s.theta2[k], self.s.arm2))

    def index(self, t: float) -> int:
        """The sample nearest to time t [s]."""
        return int(np.argmin(np.abs(self.s.t - t)))

    def show(self, t: float) -> list:
        """Draw the sample nearest to t [s]; returns the changed artists."""
        s = self.s
        k = self.k = self.index(t)
        x, y, phi_o = s.pose[k]
        self.ball.center = (x, y)
        u = s.radius * np.array([math.cos(phi_o), math.sin(phi_o)])
        self.mark.set_data([x - u[0], x + u[0]], [y - u[1], y + u[1]])  # a diameter at phi_O
        margins = s.margins(k)
        for i, (pts, th, P, f) in enumerate(zip(self._points(k), (s.theta1[k], s.theta2[k]),
                                                (s.contact1[k], s.contact2[k]),
                                                (s.f1[k], s.f2[k]))):
            self.links[i].set_data(pts[:, 0], pts[:, 1])
            phi = float(np.sum(th))
            tang = np.array([-math.sin(phi), math.cos(phi)])
            ends = np.array([pts[3] - s.palm_half_length * tang, pts[3] + s.palm_half_length * tang])
            self.palms[i].set_data(ends[:, 0], ends[:, 1])
            n = np.array([math.cos(phi), math.sin(phi)])  # inward normal of the object, n_i
            L = self.cone_length
            edges = [P + L * (math.cos(a) * n + math.sin(a) * tang) for a in (-self.cone, self.cone)]
            self.cones[i].set_xy(np.array([P, edges[0], edges[1]]))
            col = margin_colour(margins[i], self.cone)
            self.cones[i].set_facecolor((*col[:3], 0.45))
            self.cones[i].set_edgecolor(col)
            d = self.force_scale * f
            self.arrows[i].set_data(x=P[0], y=P[1], dx=d[0], dy=d[1])
        self.contacts.set_data([s.contact1[k, 0], s.contact2[k, 0]],
                               [s.contact1[k, 1], s.contact2[k, 1]])
        changed = [self.ball, self.mark, *self.links, *self.palms, *self.cones, *self.arrows,
                   self.contacts, self.stamp]
        if self.ghost_ball is not None:
            self.ghost_ball.center = tuple(s.ghost_pose[k, :2])
            self.ghost_contacts.set_data([s.ghost_contact1[k, 0], s.ghost_contact2[k, 0]],
                                         [s.ghost_contact1[k, 1], s.ghost_contact2[k, 1]])
            changed += [self.ghost_ball, self.ghost_contacts]
        status = "" if s.sample_status is None else f"  {s.sample_status[k]}"
        self.stamp.set_text(f"t = {s.t[k]:6.3f} s{status}\n"
                            f"cone margin 1 {math.degrees(margins[0]):5.1f} deg, "
                            f"2 {math.degrees(margins[1]):5.1f} deg")
        return changed

    def _canvas(self):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        return self.fig.canvas if isinstance(self.fig.canvas, FigureCanvasAgg) \
            else FigureCanvasAgg(self.fig)

    def rgba(self, t: float | None = None) -> np.ndarray:
        """The figure rendered at time t (or as it stands) as an (H, W, 4) uint8 array."""
        if t is not None:
            self.show(t)
        canvas = self._canvas()
        canvas.draw()
        return np.asarray(canvas.buffer_rgba()).copy()

    def frames(self, times) -> Iterator[np.ndarray]:
        """The figure at each of ``times`` [s], as :meth:`rgba` renders it, pixel for pixel.

        Blitting: the parts :meth:`show` does not move (axes, ticks, labels, title, legend,
        desired path) are drawn once; per frame that picture is restored and only the
        moving artists are drawn on it, in the order a full draw paints them (by zorder,
        then as added). They are all clipped to the axes or, for the time stamp, inside
        them, and every still part drawn above the lowest of them lies outside the axes,
        so the pixels are those of a full draw. Each yielded array is the canvas's own
        buffer, valid until the next frame.
        """
        times = list(times)
        if not times:
            return
        canvas = self._canvas()
        moving = {id(a) for a in self.show(times[0])}
        order = sorted((a for a in self.ax.get_children() if id(a) in moving),
                       key=lambda a: a.get_zorder())  # Axes.draw's order (a stable sort)
        if len(order) != len(moving):
            raise RuntimeError("a moving artist is not a child of the axes")
        for a in order:
            a.set_animated(True)  # a draw that is not a save skips animated artists
        try:
            canvas.draw()
            still = canvas.copy_from_bbox(self.fig.bbox)
            for t in times:
                self.show(t)
                canvas.restore_region(still)
                for a in order:
                    self.ax.draw_artist(a)
                yield np.asarray(canvas.buffer_rgba())
        finally:
            for a in order:
                a.set_animated(False)

    def data_to_pixel(self, xy) -> np.ndarray:
        """World point(s) [m] to pixel (column, row) of :meth:`rgba`, row 0 at the top."""
        p = self.ax.transData.transform(np.atleast_2d(xy))
        return np.column_stack([p[:, 0], self.fig.bbox.height - p[:, 1]])

    def pixel_to_data(self, colrow) -> np.ndarray:
        """Pixel (column, row) of :meth:`rgba` back to world coordinates [m]."""
        cr = np.atleast_2d(colrow).astype(float)
        return self.ax.transData.inverted().transform(
            np.column_stack([cr[:, 0], self.fig.bbox.height - cr[:, 1]]))


# ----------------------------------------------------------------------------- writing


@dataclass
class AnimationInfo:
    """What :func:`render` wrote: ``frames`` frames at ``fps`` [1/s], ``duration`` [s]."""

    path: Path
    frames: int
    fps: float
    speed: float
    duration: float
    times: np.ndarray


def render(scene: Scene, out_path: Path | str, fps: float = 25.0, speed: float = 1.0,
           start: float | None = None, end: float | None = None, dpi: int = 100,
           progress: bool = True) -> AnimationInfo:
    """Write the animation of ``scene`` to ``out_path`` (.mp4 with ffmpeg, .gif with Pillow).

    ``speed`` is simulated seconds per second of video; ``start``/``end`` [s] clip it.
    The frames are :meth:`Drawing.frames` (still parts drawn once); a GIF is written as
    matplotlib's ``PillowWriter`` writes one (opaque frames as RGB, ``1000 / fps`` ms
    each, looping), an MP4 by imageio-ffmpeg's ffmpeg as H.264 (libx264, yuv420p, its
    default quality, as matplotlib's ``FFMpegWriter`` asks for).
    """
    out_path = Path(out_path)
    suffix = out_path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise AnimationError(f"output {out_path}: the name must end in .mp4 or .gif")
    t0 = float(scene.t[0] if start is None else max(start, scene.t[0]))
    t1 = float(scene.t[-1] if end is None else min(end, scene.t[-1]))
    if not t1 >= t0:
        raise AnimationError(f"start {start} s is after end {end} s (the data span "
                             f"[{scene.t[0]:.3f}, {scene.t[-1]:.3f}] s)")
    times = frame_times(t0, t1, fps, speed)
    drawing = Drawing(scene, dpi=dpi)
    size = drawing._canvas().get_width_height()
    if suffix == ".mp4" and (size[0] % 2 or size[1] % 2):
        raise AnimationError(f"dpi {dpi} makes {size[0]}x{size[1]} pixel frames; an MP4 "
                             "(H.264, yuv420p) needs an even width and height (a dpi that "
                             "is a multiple of 5 gives them)")
    frames = blits = drawing.frames(times)
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, total=len(times), desc=f"animate {out_path.name}", unit="frame",
                      leave=False, mininterval=0.5)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    try:
        if suffix == ".mp4":
            import imageio_ffmpeg

            sink = imageio_ffmpeg.write_frames(
                str(out_path), size, pix_fmt_in="rgba", pix_fmt_out="yuv420p", fps=fps,
                codec="libx264", quality=None, macro_block_size=1, ffmpeg_log_level="error")
            sink.send(None)  # starts ffmpeg
            try:
                for frame in frames:
                    sink.send(frame)
            finally:
                sink.close()  # waits for ffmpeg, which prints its own errors
            if not (out_path.is_file() and out_path.stat().st_size > 0):
                raise AnimationError(f"ffmpeg wrote no video to {out_path}")
        else:
            from PIL import Image

            images = []
            for frame in frames:
                im = Image.frombuffer("RGBA", size, frame.tobytes(), "raw", "RGBA", 0, 1)
                images.append(im if im.getextrema()[3][0] < 255 else im.convert("RGB"))
            images[0].save(out_path, save_all=True, append_images=images[1:],
                           duration=int(1000 / fps), loop=0)
    finally:
        if frames is not blits:
            frames.close()  # the progress bar
        blits.close()  # the moving artists are drawn normally again, however this ended
    return AnimationInfo(path=out_path, frames=len(times), fps=fps, speed=speed,
                         duration=len(times) / fps, times=times)


def animate_plan(plan: Any, out_path: Path | str, system: System | None = None,
                 title: str | None = None, **options) -> AnimationInfo:
    """Animate a plan (``planner.models.Plan`` or its JSON dict); options as :func:`render`."""
    return render(scene_from_plan(plan, system, title), out_path, **options)


def animate_run(run_dir: Path | str, out_path: Path | str, system: System | None = None,
                title: str | None = None, **options) -> AnimationInfo:
    """Animate a ``simulate`` output directory; options as :func:`render`."""
    return render(scene_from_run(run_dir, system, title), out_path, **options)
