"""Link clearance of the arms on a non-circular object: the component form against the stacked one.

:func:`planner.reach.link_clearance` measures, per sample, the distance from each of
``BOUNDARY_POINTS`` boundary samples to links 1 and 2 (an (N, K) array per link). It
used to build the boundary as an (N, K, 2) stack and measure it with ``einsum`` and
``np.linalg.norm`` over the last axis of length 2; it now keeps x and y apart as two
(N, K) arrays, takes the square root after the minimum over K (sqrt is monotone and
correctly rounded, so the minimum is the same number), and otherwise does the same
arithmetic in the same order. ``stacked_link_clearance`` below is the old code, kept
to time it side by side in one process and to check that every clearance is bit for
bit the same, on the ellipse plans of tests/planner/test_contact_location.py (the
paper's request on a 0.14 x 0.08 m ellipse, one 4 s period at 1 kHz and at 250 Hz).

    python -m bench.bench_clearance
"""

from __future__ import annotations

import copy
import time

import numpy as np

import planner
from planner import reach
from planner.arms import joint_points
from planner.paper import paper_request
from planner.shapes import Circle, Ellipse


def stacked_link_clearance(shape, theta, arm, pose):
    """planner.reach.link_clearance before the component form (the baseline)."""
    centre, po = pose[:, :2], pose[:, 2]
    if isinstance(shape, Circle):
        return reach.disc_clearance(theta, arm, centre, shape.radius)
    pts = [reach._cols(p, len(po)) for p in joint_points(theta, arm)]
    psi = np.linspace(0.0, 2 * np.pi, reach.BOUNDARY_POINTS, endpoint=False)
    bnd = centre[:, None, :] + reach._rot(shape.boundary(psi)[None], po[:, None])  # (N, K, 2)
    hs = shape.h(psi)
    out = np.full(len(po), np.inf)
    for j in range(2):
        a, b = pts[j][:, None, :], pts[j + 1][:, None, :]
        dist, _ = reach._segment_distance(bnd, a, b)
        gap = dist.min(axis=1)
        _, s = reach._segment_distance(centre, pts[j], pts[j + 1])
        near = pts[j] + s[:, None] * (pts[j + 1] - pts[j]) - centre
        body = reach._rot(near, -po)
        depth = (hs - body @ np.stack([np.cos(psi), np.sin(psi)])).min(axis=1)
        out = np.minimum(out, np.where(depth > 0, -depth, gap))
    return out


def _inputs(axes: tuple[float, float], rate: float):
    """(shape, theta (3, N), arm dict, pose (N, 3)) of both arms of an ellipse plan."""
    req = copy.deepcopy(paper_request())
    req["object"] = {"shape": {"kind": "ellipse", "semi_axes": list(axes)}, "mass": 0.43}
    req["trajectory"].update(duration=4.0, rate=rate)
    plan = planner.plan(req)
    robots = planner.models.PlanRequest.model_validate(req).robots
    pose = plan.array("pose")
    return [(Ellipse(*axes), plan.array(f"theta{i}").T, arm.params().as_dict(), pose)
            for i, arm in ((1, robots.arm1), (2, robots.arm2))]


def _cpu(fn, args, repeat: int) -> float:
    """Median CPU time of ``fn(*args)`` over ``repeat`` calls [s]."""
    times = []
    for _ in range(repeat):
        t = time.process_time()
        fn(*args)
        times.append(time.process_time() - t)
    return float(np.median(times))


def main(repeat: int = 7) -> None:
    print("link clearance on an ellipse, both arms; ratio = stacked / component (higher is better)")
    print(f"{'case':24s} {'samples':>7s} {'stacked ms':>10s} {'component ms':>12s} {'ratio':>6s}"
          f" {'identical':>9s}")
    for axes, rate in (((0.14, 0.08), 1000.0), ((0.14, 0.08), 250.0), ((0.10, 0.13), 250.0)):
        for k, args in enumerate(_inputs(axes, rate), 1):
            old, new = stacked_link_clearance(*args), reach.link_clearance(*args)
            same = old.tobytes() == new.tobytes()
            t_old = _cpu(stacked_link_clearance, args, repeat)
            t_new = _cpu(reach.link_clearance, args, repeat)
            print(f"{f'{axes} {rate:g} Hz arm {k}':24s} {len(old):7d} {t_old * 1e3:10.1f}"
                  f" {t_new * 1e3:12.1f} {t_old / t_new:6.2f} {same!s:>9s}")


if __name__ == "__main__":
    main()
