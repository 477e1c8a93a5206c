"""Figures like the paper's 7-9 (simulation) and 11-13 (experiment), and the plan figure.

Matplotlib Agg. Every figure's title names its scenario and key parameters; every angle
is named and defined in the caption under the plot; errors are in mm on plain axes (no
offset labels); the friction-cone limits +-atan(mu) are drawn and labelled; legends sit
outside the axes, off the data.

The run figures read the trajectory through :func:`controller.animate.documented_columns`
(``t, x, y, x_d, y_d, phi1, phi2, phi1_planned, ...``), the one place that knows the
simulator's array layout.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

PHI_DEFINITION = ("phi_i: orientation of palm i, theta_i1 + theta_i2 + theta_i3, the direction "
                  "of its outward normal n_i from the world x axis.")
FRICTION_DEFINITION = ("Friction angle i: the signed angle from the contact normal n_i to the "
                       "force f_i of palm i on the ball, counter-clockwise positive; the force "
                       "is inside its friction cone (Eq. (16)) while |angle| < atan(mu).")
FORCE_ANGLE_DEFINITION = ("Force angle of f_1: the direction of f_1 in the world frame, "
                          "atan2(f_1y, f_1x), from the world x axis.")
FCC_DEFINITION = "f_cc = min(f_1.e12, -f_2.e12), the critical contact force of Eq. (19)."


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _legend(ax) -> None:
    """Legend outside the axes, to their right: never on the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False,
              borderaxespad=0.0)


def _plain(ax) -> None:
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")


def _save(plt, fig, outdir: Path, title: str, name: str, caption: str = "") -> Path:
    """Title, caption, lay out, write at 110 dpi and close one figure; returns its path."""
    width = fig.get_size_inches()[0]
    lines = textwrap.wrap(caption, width=int(width * 15)) if caption else []
    bottom = (0.12 + 0.16 * len(lines)) / fig.get_size_inches()[1]
    if lines:
        fig.text(0.01, 0.01, "\n".join(lines), fontsize=8, va="bottom", ha="left")
    title = "\n".join(textwrap.fill(line, width=int(width * 13)) for line in title.split("\n"))
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, bottom, 1, 1))
    path = Path(outdir) / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scenario_text(result) -> str:
    """One line with the scenario and its key parameters, for titles."""
    sc = result.scenario
    req = sc.request if isinstance(sc.request, dict) else sc.request.model_dump()
    tr = req.get("trajectory", {})
    if tr.get("kind") == "sinusoid":
        path = (f"Eq. (35) A = {tr.get('amplitude')} m, T_m = {tr.get('period')} s, "
                f"y_O = {tr.get('y')} m")
    else:
        path = "sampled trajectory"
    fcc = req.get("critical_force", "?")
    fcc = f"{fcc:g} N" if isinstance(fcc, (int, float)) else "per sample"
    mu = req.get("friction_coefficient", 0.5)
    parts = [f"scenario {sc.name}", path, f"f_cc^d = {fcc}", f"mu = {mu:g}",
             f"{sc.control_rate:g} Hz, poles {sc.position_pole:g} / {sc.force_pole:g}",
             ("with" if sc.feedforward_phi else "without") + " phi feed-forward"]
    if sc.plant != "rigid" or sc.tactile != "off":
        parts.append(f"plant {sc.plant}, tactile {sc.tactile}")
    if tuple(sc.model_error) != (0.0, 0.0):
        lo, hi = sc.model_error
        parts.append(f"model error {100 * lo:g}-{100 * hi:g} %, seed {sc.seed}")
    return ", ".join(parts)


def plot_all(result, outdir: Path) -> list[Path]:
    """Figures 7-9 (paper scenario) or 11-13 (experiment) of one run; returns their paths."""
    from controller.animate import documented_columns

    plt = _plt()
    c = documented_columns(result.traj)
    t = c["t"]
    sc = result.scenario
    exp = sc.name != "paper" and sc.force_from_sensor
    nums = (11, 12, 13) if exp else (7, 8, 9)
    src = "experiment (simulated)" if exp else "simulation"
    where = scenario_text(result)
    paths = []

    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for k, q in enumerate(("x", "y")):
        ax[k].plot(t, c[q], label="actual")
        ax[k].plot(t, c[f"{q}_d"], "--", label="desired")
        ax[k].set_ylabel(f"{q}_O [m]")
        _plain(ax[k])
        lo, hi = np.min(c[f"{q}_d"]), np.max(c[f"{q}_d"])
        if hi - lo < 0.02:  # a constant coordinate: a 2 cm window, not a 1e-6 m one
            mid = 0.5 * (lo + hi)
            ax[k].set_ylim(mid - 0.01, mid + 0.01)
        _legend(ax[k])
    ax[2].plot(t, 1e3 * (c["x"] - c["x_d"]), label="x_O - x_O^d")
    ax[2].plot(t, 1e3 * (c["y"] - c["y_d"]), label="y_O - y_O^d")
    if "x_est" in c:  # Section 5.2: what the controller saw, from encoders and tactile contacts
        # drawn faint and under the true errors, which they would hide (tactile noise)
        ax[2].plot(t, 1e3 * (c["x_est"] - c["x_d"]), lw=0.6, alpha=0.45, zorder=1,
                   color="tab:green", label="estimated x_O - x_O^d")
        ax[2].plot(t, 1e3 * (c["y_est"] - c["y_d"]), lw=0.6, alpha=0.45, zorder=1,
                   color="tab:red", label="estimated y_O - y_O^d")
    ax[2].set_ylabel("error [mm]")
    _plain(ax[2])
    ax[2].set_xlabel("t [s]")
    _legend(ax[2])
    paths.append(_save(plt, fig, outdir, f"Figure {nums[0]}: object position, {src}\n{where}",
                       f"figure{nums[0]}_position.png",
                       "Position of the ball's centre (x_O, y_O) against the desired path, and "
                       "the tracking error in millimetres."))

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k in range(2):
        ax[k].plot(t, np.degrees(c[f"phi{k + 1}"]), label="actual")
        ax[k].plot(t, np.degrees(c[f"phi{k + 1}_planned"]), "--", label="planned")
        ax[k].set_ylabel(f"phi_{k + 1} [deg]")
        _plain(ax[k])
        _legend(ax[k])
    ax[1].set_xlabel("t [s]")
    paths.append(_save(plt, fig, outdir, f"Figure {nums[1]}: palm orientations, {src}\n{where}",
                       f"figure{nums[1]}_palms.png",
                       PHI_DEFINITION + " Planned: the contact plan of Eqs. (31)-(34)."))

    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    ax[0].plot(t, c["f_cc"], label="f_cc (true)")
    ax[0].plot(t, c["f_cc_d"], "--", label="f_cc^d")
    if exp and "y2_meas" in c:
        ax[0].plot(t, c["y2_meas"], lw=0.5, alpha=0.5, label="e12.f_1 measured")
    ax[0].set_ylabel("f_cc [N]")
    _plain(ax[0])
    _legend(ax[0])
    ax[1].plot(t, np.degrees(c["friction_angle1"]), label="friction angle 1")
    ax[1].plot(t, np.degrees(c["friction_angle2"]), label="friction angle 2")
    caption = FCC_DEFINITION + " " + FRICTION_DEFINITION
    if exp:
        force_angle = np.degrees(np.arctan2(c["f1_y"], c["f1_x"]))
        ax[1].plot(t, force_angle, lw=0.8, label="force angle of f_1")
        caption += " " + FORCE_ANGLE_DEFINITION
    cone_rad = result.metrics.get("friction_cone_half_angle_rad")
    if cone_rad is None:
        req = sc.request if isinstance(sc.request, dict) else sc.request.model_dump()
        cone_rad = math.atan(req.get("friction_coefficient", 0.5))
    cone = math.degrees(cone_rad)
    for s in (1, -1):
        ax[1].axhline(s * cone, color="k", lw=0.8, ls=":",
                      label=f"cone limits +-atan(mu) = +-{cone:.1f} deg" if s > 0 else None)
        ax[1].annotate(f"cone edge {'+' if s > 0 else '-'}{cone:.1f} deg", xy=(0.0, s * cone),
                       xycoords=("axes fraction", "data"), xytext=(4, 3 * s),
                       textcoords="offset points", va="bottom" if s > 0 else "top", fontsize=7)
    lo, hi = ax[1].get_ylim()
    ax[1].set_ylim(min(lo, -1.3 * cone), max(hi, 1.3 * cone))
    ax[1].set_ylabel("angle [deg]")
    ax[1].set_xlabel("t [s]")
    _plain(ax[1])
    _legend(ax[1])
    paths.append(_save(plt, fig, outdir,
                       f"Figure {nums[2]}: critical contact force and friction angles, {src}\n"
                       f"{where}", f"figure{nums[2]}_forces.png", caption))
    return paths


def plot_plan(plan, path: Path, title: str = "") -> Path:
    """The plan figure: desired motion, palm orientations, rates, forces, f_cc, friction angles.

    ``title`` names the scenario (e.g. ``examples/paper.json``); the key numbers of the
    plan (duration, samples, f_cc^d, mu read back from its margin) are added to it.
    """
    plt = _plt()
    path = Path(path)
    t = plan.array("t")
    fa1, fa2 = plan.array("friction_angle1"), plan.array("friction_angle2")
    cone = float(np.median(plan.array("friction_margin") + np.maximum(np.abs(fa1), np.abs(fa2))))
    fcc, fccd = plan.array("f_cc"), plan.array("f_cc_desired")
    fig, ax = plt.subplots(3, 2, figsize=(13, 8.5), sharex=True)
    ax[0, 0].plot(t, plan.array("pose")[:, 0], label="x_O")
    ax[0, 0].plot(t, plan.array("pose")[:, 1], label="y_O")
    ax[0, 0].set_ylabel("object position [m]")
    ax[0, 0].set_title("Desired object trajectory", fontsize=9)
    ax[0, 1].plot(t, plan.array("phi1"), label="phi1")
    ax[0, 1].plot(t, plan.array("phi2") - np.pi, label="phi2 - pi")
    ax[0, 1].set_ylabel("palm orientation [rad]")
    ax[0, 1].set_title("Planned palm orientations, Eqs. (31)-(34)", fontsize=9)
    ax[1, 0].plot(t, plan.array("phi1_dot"), label="phi1_dot [rad/s]")
    ax[1, 0].plot(t, plan.array("phi1_ddot"), label="phi1_ddot [rad/s^2]")
    ax[1, 0].set_ylabel("[rad/s], [rad/s^2]")
    ax[1, 0].set_title("Feed-forward rates of phi1 (not in the 1992 planner)", fontsize=9)
    f1, f2 = plan.array("f1"), plan.array("f2")
    ax[1, 1].plot(t, f1[:, 0], label="f1_x")
    ax[1, 1].plot(t, f1[:, 1], label="f1_y")
    ax[1, 1].plot(t, f2[:, 0], label="f2_x")
    ax[1, 1].plot(t, f2[:, 1], label="f2_y")
    ax[1, 1].set_ylabel("palm force on object [N]")
    ax[1, 1].set_title("Contact forces (world frame)", fontsize=9)
    ax[2, 0].plot(t, fcc, label="f_cc, Eq. (19)")
    ax[2, 0].plot(t, fccd, "--", label="f_cc^d")
    ax[2, 0].set_ylim(0.0, 1.25 * max(float(np.max(fcc)), float(np.max(fccd)), 1e-9))
    ax[2, 0].set_ylabel("critical contact force [N]")
    ax[2, 0].set_title(f"f_cc held at f_cc^d: max |f_cc - f_cc^d| = "
                       f"{float(np.max(np.abs(fcc - fccd))):.1e} N", fontsize=9)
    ax[2, 0].set_xlabel("t [s]")
    ax[2, 1].plot(t, np.degrees(fa1), label="friction angle 1")
    ax[2, 1].plot(t, np.degrees(fa2), label="friction angle 2")
    ax[2, 1].plot(t, np.degrees(plan.array("friction_margin")), label="cone margin")
    for s in (1, -1):
        ax[2, 1].axhline(s * math.degrees(cone), color="k", lw=0.8, ls=":",
                         label=f"+-atan(mu) = +-{math.degrees(cone):.1f} deg" if s > 0 else None)
    ax[2, 1].set_ylabel("[deg]")
    ax[2, 1].set_xlabel("t [s]")
    ax[2, 1].set_title("Friction angles and the cone margin", fontsize=9)
    for a in ax.ravel():
        _plain(a)
        _legend(a)
    head = f"Contact plan{': ' + title if title else ''}, {len(t)} samples over " \
           f"{t[-1] - t[0]:.1f} s, f_cc^d = {float(np.median(fccd)):g} N, " \
           f"mu = {math.tan(cone):.2f}, status {plan.status.value}"
    return _save(plt, fig, path.parent, head, path.name,
                 PHI_DEFINITION + " " + FCC_DEFINITION + " " + FRICTION_DEFINITION
                 + " Cone margin: atan(mu) minus the larger |friction angle|.")
