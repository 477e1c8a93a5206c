"""What a run writes: metrics.json, trajectory.csv / trajectory.npz (named columns).

Every column of trajectory.csv is one scalar per control instant, from t = 0 to
the end of the run inclusive; trajectory.npz holds the same columns plus the
raw log arrays of :attr:`controller.loop.Result.traj` (``q``, ``qd``, ``zeta``,
...). :data:`COLUMNS` documents them (and the README lists them).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: name -> description [unit]. Forces are the true contact forces of each palm on the object.
COLUMNS: dict[str, str] = {
    "t": "time [s]",
    "x": "object position x_O [m]", "y": "object position y_O [m]",
    "phi_o": "object orientation phi_O [rad]",
    "x_d": "planned x_O [m]", "y_d": "planned y_O [m]", "phi_o_d": "planned phi_O [rad]",
    "x_ddot": "object acceleration [m/s^2]", "y_ddot": "object acceleration [m/s^2]",
    "phi_o_ddot": "object angular acceleration [rad/s^2]",
    "phi1": "palm 1 orientation [rad]", "phi2": "palm 2 orientation [rad]",
    "phi1_planned": "planned phi_1 [rad]", "phi2_planned": "planned phi_2 [rad]",
    "f1_x": "force of palm 1 on the object [N]", "f1_y": "force of palm 1 on the object [N]",
    "f2_x": "force of palm 2 on the object [N]", "f2_y": "force of palm 2 on the object [N]",
    "wrench_fx": "external force on the object, besides gravity [N]",
    "wrench_fy": "external force on the object, besides gravity [N]",
    "wrench_m": "external moment on the object about its centre [N m]",
    "f_cc": "critical contact force, Eq. (19) [N]", "f_cc_d": "desired f_cc^d [N]",
    "friction_angle1": "angle of f_1 from n_1 [rad]", "friction_angle2": "angle of f_2 from n_2 [rad]",
    "normal_force1": "f_1 . n_1 [N]", "normal_force2": "f_2 . n_2 [N]",
    "d1": "contact coordinate on palm 1 [m]", "d2": "contact coordinate on palm 2 [m]",
    **{f"tau{i}_{j}": f"torque applied at joint {j} of arm {i} [N m]"
       for i in (1, 2) for j in (1, 2, 3)},
    **{f"tau{i}_{j}_planned": f"planned torque of joint {j} of arm {i} [N m]"
       for i in (1, 2) for j in (1, 2, 3)},
    **{f"theta{i}_{j}": f"joint angle {j} of arm {i} [rad]" for i in (1, 2) for j in (1, 2, 3)},
    "y2_d": "set-point of e12' F_1, Eq. (38) [N]",
    "condition": "condition number of Phi, Eq. (25) [-]",
}


#: Columns of runs with tactile sensing (``tactile_sensing`` on): the pose the controller saw.
ESTIMATE_COLUMNS: dict[str, str] = {
    "x_est": "x_O estimated from encoders and tactile contacts, Section 5.2 [m]",
    "y_est": "y_O estimated from encoders and tactile contacts [m]",
    "phi_o_est": "phi_O estimated from encoders and tactile contacts [rad]",
}


def columns(traj: dict) -> dict[str, np.ndarray]:
    """The named columns of :data:`COLUMNS` (and :data:`ESTIMATE_COLUMNS`) from a run's log."""
    z, zd, q, qdd = traj["zeta"], traj["zeta_d"], traj["q"], traj["qdd"]
    out = {"t": traj["t"], "x": z[:, 0], "y": z[:, 1], "phi_o": z[:, 2], "x_d": zd[:, 0], "y_d": zd[:, 1],
               "phi_o_d": zd[:, 2], "x_ddot": qdd[:, 6], "y_ddot": qdd[:, 7], "phi_o_ddot": qdd[:, 8],
               "phi1": z[:, 3], "phi2": z[:, 4], "phi1_planned": zd[:, 3], "phi2_planned": zd[:, 4],
               "f1_x": traj["f1"][:, 0], "f1_y": traj["f1"][:, 1], "f2_x": traj["f2"][:, 0],
               "f2_y": traj["f2"][:, 1], "wrench_fx": traj["wrench"][:, 0],
               "wrench_fy": traj["wrench"][:, 1], "wrench_m": traj["wrench"][:, 2],
               "f_cc": traj["f_cc"], "f_cc_d": traj["f_cc_d"],
               "friction_angle1": traj["friction_angle"][:, 0],
               "friction_angle2": traj["friction_angle"][:, 1],
               "normal_force1": traj["normal"][:, 0], "normal_force2": traj["normal"][:, 1],
               "d1": traj["d"][:, 0], "d2": traj["d"][:, 1]}
    for i in (1, 2):
        for j in (1, 2, 3):
            k = 3 * (i - 1) + j - 1
            out[f"tau{i}_{j}"] = traj["tau_applied"][:, k]
            out[f"tau{i}_{j}_planned"] = traj["tau_planned"][:, k]
            out[f"theta{i}_{j}"] = q[:, k]
    out["y2_d"] = traj["y2_d"]
    out["condition"] = traj["condition"]
    names = list(COLUMNS)
    if "zeta_estimated" in traj:
        ze = traj["zeta_estimated"]
        out.update(x_est=ze[:, 0], y_est=ze[:, 1], phi_o_est=ze[:, 2])
        names += list(ESTIMATE_COLUMNS)
    return {k: np.asarray(out[k], dtype=float) for k in names}


def json_safe(value):
    """Metrics as strict JSON: a non-finite number (e.g. ``settle_time_s`` of a run whose
    errors never stay below 0.1 mm, or a time constant never reached) becomes null."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    return value


def write_data(result, outdir: Path) -> list[Path]:
    """metrics.json, trajectory.npz and trajectory.csv of a run; returns the paths.

    (Figures and the animation are drawn by :func:`controller.simulate.write_outputs`,
    which calls this; this module only knows the data layout.)
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    m = outdir / "metrics.json"
    m.write_text(json.dumps(json_safe(result.metrics), indent=2, allow_nan=False) + "\n")
    paths.append(m)
    cols = columns(result.traj)
    npz = outdir / "trajectory.npz"
    np.savez_compressed(npz, **{**result.traj, **cols})
    paths.append(npz)
    csv = outdir / "trajectory.csv"
    np.savetxt(csv, np.column_stack(list(cols.values())), delimiter=",",
               header=",".join(cols), comments="", fmt="%.9g")
    paths.append(csv)
    return paths
