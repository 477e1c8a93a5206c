"""What keeping an ellipse's contacts on one branch costs, side by side in one process.

:func:`planner.contact_general._one_branch` continues the branch a plan is on where the
root nearest the circle guess changes branch. Its baseline is the same planner with the
continuation switched off (``BRANCH_SLACK = inf``: no step counts as a jump), alternating
in one process. The turning cases are the test's (a 0.14 x 0.08 m ellipse turned by pi
rad in 1 s under a constant load) at 401 and 4001 samples. The baseline's plans jump
there, so the table shows each one's largest palm step as well as its time. The paper's
ellipse request over one period at 250 Hz has no jump: there the cost is the scan alone,
and the plans must be bit for bit the same.

    python -m bench.bench_branch
"""

from __future__ import annotations

import copy
import time

import numpy as np

import planner
from planner import contact_general
from planner.paper import paper_request
from planner.shapes import Ellipse

SLACK = contact_general.BRANCH_SLACK


def _turning(n: int):
    t = np.linspace(0.0, 1.0, n)
    z = np.zeros(n)
    fr = np.column_stack([z, np.full(n, 4.2)])
    return (Ellipse(0.14, 0.08), (fr, 0 * fr, 0 * fr), (z, z, z), (np.full(n, 10.0), z, z),
            (np.pi * t, np.full(n, np.pi), z), t)


def _paper_ellipse():
    req = copy.deepcopy(paper_request())
    req["object"]["shape"] = {"kind": "ellipse", "semi_axes": [0.14, 0.08]}
    req["trajectory"]["rate"] = 250.0
    req["trajectory"]["duration"] = 4.0
    return req


def _time(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _largest_step(plan) -> float:
    phi = np.column_stack([plan.phi1, plan.phi2])
    return float(np.abs(np.diff(phi, axis=0)).max())


def main() -> None:
    cases = [("turning ellipse, 401 samples", lambda: contact_general.general_shape(*_turning(401)), 3),
             ("turning ellipse, 4001 samples", lambda: contact_general.general_shape(*_turning(4001)), 1)]
    print(f"{'case':34s} {'one branch':>11s} {'baseline':>10s} {'ratio':>6s}  largest palm step")
    for name, fn, repeat in cases:
        contact_general.BRANCH_SLACK = np.inf
        t_base, base = _time(fn, repeat)
        contact_general.BRANCH_SLACK = SLACK
        t_new, new = _time(fn, repeat)
        print(f"{name:34s} {t_new:10.3f}s {t_base:9.3f}s {t_new / t_base:6.2f}  "
              f"{_largest_step(new):.4f} rad (baseline {_largest_step(base):.4f} rad)")
    req = _paper_ellipse()
    contact_general.BRANCH_SLACK = np.inf
    t_base, base = _time(lambda: planner.plan(req), 3)
    contact_general.BRANCH_SLACK = SLACK
    t_new, new = _time(lambda: planner.plan(req), 3)
    same = all(np.array_equal(new.array(c), base.array(c)) for c in ("phi1", "phi2", "f1", "f2"))
    print(f"{'paper ellipse request, 250 Hz':34s} {t_new:10.3f}s {t_base:9.3f}s "
          f"{t_new / t_base:6.2f}  bit for bit the same: {same}")
    if not same:
        raise SystemExit("the plans of a request with no jump differ")


if __name__ == "__main__":
    main()
