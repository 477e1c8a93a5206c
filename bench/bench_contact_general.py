"""Contact planning on an ellipse: Newton's line search on residuals only, against residuals and Jacobians.

:func:`planner.contact_general._newton` backtracks along each Newton step and reads
only the residual of every trial point; it used to compute the 4 x 4 Jacobian of each
trial too and drop it. The baseline here is that old line search, the same code with
``residual_and_jacobian`` always building the Jacobian, run in the same process,
alternating with the current one; the plans must be bit for bit the same.

Cases: the static ellipse grasps of the property test in
tests/planner/test_contact_location.py (3 samples, no arms), the 0.14 x 0.08 m ellipse
of the paper's request over one period at 250 Hz and at 1 kHz (no arms: contact
planning alone), and a static grasp with no root (the minimax fallback).

    python -m bench.bench_contact_general
"""

from __future__ import annotations

import copy
import time
from contextlib import contextmanager

import numpy as np

import planner
from planner import contact_general
from planner.paper import paper_request

_CURRENT = contact_general.residual_and_jacobian


def _always_jacobian(*args, jacobian: bool = True):
    """The old line search: every trial point's Jacobian built (and dropped)."""
    return _CURRENT(*args)


@contextmanager
def _baseline():
    contact_general.residual_and_jacobian = _always_jacobian
    try:
        yield
    finally:
        contact_general.residual_and_jacobian = _CURRENT


def _static(a: float, b: float, phi_o: float, fcc: float) -> dict:
    return {"object": {"shape": {"kind": "ellipse", "semi_axes": [a, b]}, "mass": 0.5},
            "critical_force": fcc, "robots": None,
            "trajectory": {"kind": "sinusoid", "amplitude": 0.0, "phi": phi_o, "duration": 0.02,
                           "rate": 100.0}}


def _period(rate: float) -> dict:
    req = copy.deepcopy(paper_request())
    req["object"] = {"shape": {"kind": "ellipse", "semi_axes": [0.14, 0.08]}, "mass": 0.43}
    req["trajectory"].update(duration=4.0, rate=rate)
    req["robots"] = None
    return req


CASES = {
    "static, 3 samples": _static(0.12, 0.09, 0.4, 5.0),
    "static, no root": _static(0.1015625, 0.09375, 0.75, 2.0),
    "period, 250 Hz": _period(250.0),
    "period, 1 kHz": _period(1000.0),
}


def _cpu(req: dict, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.process_time()
        planner.plan(req)
        times.append(time.process_time() - t)
    return float(np.median(times))


def _same(a, b) -> bool:
    cols = ("phi1", "phi2", "phi1_dot", "phi2_dot", "phi1_ddot", "phi2_ddot", "f1", "f2")
    return all(a.array(c).tobytes() == b.array(c).tobytes() for c in cols) and (
        a.sample_status.tolist() == b.sample_status.tolist())


def main(repeat: int = 7) -> None:
    print("ellipse contact planning; ratio = old line search / residual-only (higher is better)")
    print(f"{'case':20s} {'old ms':>8s} {'new ms':>8s} {'ratio':>6s} {'identical':>9s}")
    for name, req in CASES.items():
        new_plan = planner.plan(req)
        with _baseline():
            old_plan = planner.plan(req)
        n = max(1, repeat if name.startswith("static") else repeat // 2)
        with _baseline():
            t_old = _cpu(req, n)
        t_new = _cpu(req, n)
        print(f"{name:20s} {t_old * 1e3:8.1f} {t_new * 1e3:8.1f} {t_old / t_new:6.2f}"
              f" {_same(old_plan, new_plan)!s:>9s}")


if __name__ == "__main__":
    main()
