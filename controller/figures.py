"""Figures like the paper's 7-9 (simulation) and 11-13 (experiment), matplotlib Agg."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _save(plt, fig, outdir: Path, title: str, name: str) -> Path:
    """Title, lay out, write at 110 dpi and close one figure; returns its path."""
    fig.suptitle(title)
    fig.tight_layout()
    path = outdir / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_all(result, outdir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = result.traj
    t = tr["t"]
    exp = result.scenario.name != "paper" and result.scenario.force_from_sensor
    nums = (11, 12, 13) if exp else (7, 8, 9)
    src = "experiment (simulated)" if exp else "simulation"
    z, zd = tr["zeta"], tr["zeta_d"]
    paths = []

    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    ax[0].plot(t, z[:, 0], label="actual")
    ax[0].plot(t, zd[:, 0], "--", label="desired")
    ax[0].set_ylabel("x_O [m]")
    ax[0].legend()
    ax[1].plot(t, z[:, 1], label="actual")
    ax[1].plot(t, zd[:, 1], "--", label="desired")
    ax[1].set_ylabel("y_O [m]")
    ax[2].plot(t, 1e3 * (z[:, 0] - zd[:, 0]), label="x_O error")
    ax[2].plot(t, 1e3 * (z[:, 1] - zd[:, 1]), label="y_O error")
    ax[2].set_ylabel("error [mm]")
    ax[2].set_xlabel("t [s]")
    ax[2].legend()
    paths.append(_save(plt, fig, outdir, f"Figure {nums[0]}: object position, {src}",
                       f"figure{nums[0]}_position.png"))

    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for k in range(2):
        ax[k].plot(t, np.degrees(z[:, 3 + k]), label="actual")
        ax[k].plot(t, np.degrees(zd[:, 3 + k]), "--", label="planned")
        ax[k].set_ylabel(f"phi_{k + 1} [deg]")
        ax[k].legend()
    ax[1].set_xlabel("t [s]")
    ff = "with" if result.scenario.feedforward_phi else "without"
    paths.append(_save(plt, fig, outdir,
                       f"Figure {nums[1]}: palm orientations, {src}, {ff} phi feed-forward",
                       f"figure{nums[1]}_palms.png"))

    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax[0].plot(t, tr["f_cc"], label="f_cc (true)")
    ax[0].plot(t, tr["f_cc_d"], "--", label="f_cc^d")
    if exp:
        ax[0].plot(t, tr["y2_meas"], lw=0.5, alpha=0.5, label="e12'F1 measured")
    ax[0].set_ylabel("f_cc [N]")
    ax[0].legend()
    fa = np.degrees(tr["friction_angle"])
    ax[1].plot(t, fa[:, 0], label="friction angle f1")
    if exp:
        f1 = tr["f1"]
        ax[1].plot(t, np.degrees(np.arctan2(f1[:, 1], f1[:, 0])), label="force angle f1")
    ax[1].plot(t, fa[:, 1], label="friction angle f2")
    cone = np.degrees(np.arctan(result.scenario.request.get("friction_coefficient", 0.5)))
    for s in (1, -1):
        ax[1].axhline(s * cone, color="k", lw=0.5, ls=":")
    ax[1].set_ylabel("angle [deg]")
    ax[1].set_xlabel("t [s]")
    ax[1].legend()
    paths.append(_save(plt, fig, outdir,
                       f"Figure {nums[2]}: critical contact force and friction angles, {src}",
                       f"figure{nums[2]}_forces.png"))
    return paths
