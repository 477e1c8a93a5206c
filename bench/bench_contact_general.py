"""Contact planning on an ellipse: the current evaluation against the old one, side by side.

Two changes, both kept bit for bit:

* :func:`planner.contact_general._newton` backtracks along each Newton step and reads
  only the residual of every trial point; it used to compute the 4 x 4 Jacobian of each
  trial too and drop it.
* the ellipse's support function h and its derivatives come from one pass of their
  chain (:meth:`planner.shapes.Ellipse.h_orders`); each order used to be a call of its
  own, recomputing cos 2 psi, sin 2 psi, the square root and the lower orders (the
  boundary point and its tangent, for one contact, took four such calls).

The baseline is that old evaluation (the old ``Ellipse.h``, one call per order, the
Jacobian built at every trial point), switched in and out in one process, alternating
with the current one; the plans must be bit for bit the same.

Cases: the static ellipse grasps of the property test in
tests/planner/test_contact_location.py (3 samples, no arms), a static grasp with no
root (the minimax fallback), the 0.14 x 0.08 m ellipse of the paper's request over one
period at 250 Hz and at 1 kHz without the arms (contact planning alone), and at 1 kHz
with them (the arms' rolling terms use h to its third derivative).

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
from planner.shapes import Ellipse, SupportShape

_CURRENT = contact_general.residual_and_jacobian
_SAVED = (Ellipse.h, Ellipse.h_orders, SupportShape.boundary_and_dpsi)


def _always_jacobian(*args, jacobian: bool = True):
    """The old line search: every trial point's Jacobian built (and dropped)."""
    return _CURRENT(*args)


def _old_h(self, psi, order=0):
    """Ellipse.h before h_orders: every call computes the chain up to ``order`` afresh."""
    psi = np.asarray(psi, dtype=float)
    c2 = np.cos(2 * psi)
    s2 = np.sin(2 * psi)
    p = 0.5 * (self.a**2 + self.b**2)
    q = 0.5 * (self.a**2 - self.b**2)
    u = p + q * c2  # h^2
    du, d2u, d3u = -2 * q * s2, -4 * q * c2, 8 * q * s2
    h = np.sqrt(u)
    if order == 0:
        return h
    h1 = du / (2 * h)
    if order == 1:
        return h1
    h2 = (d2u - 2 * h1**2) / (2 * h)
    if order == 2:
        return h2
    if order == 3:
        return (d3u - 6 * h1 * h2) / (2 * h)
    raise ValueError(f"order must be 0..3, got {order}")


@contextmanager
def _baseline():
    contact_general.residual_and_jacobian = _always_jacobian
    Ellipse.h = _old_h
    Ellipse.h_orders = SupportShape.h_orders  # one call of h per order
    SupportShape.boundary_and_dpsi = lambda self, psi: (self.boundary(psi),
                                                        self.boundary_dpsi(psi))
    try:
        yield
    finally:
        contact_general.residual_and_jacobian = _CURRENT
        Ellipse.h, Ellipse.h_orders, SupportShape.boundary_and_dpsi = _SAVED


def _static(a: float, b: float, phi_o: float, fcc: float) -> dict:
    return {"object": {"shape": {"kind": "ellipse", "semi_axes": [a, b]}, "mass": 0.5},
            "critical_force": fcc, "robots": None,
            "trajectory": {"kind": "sinusoid", "amplitude": 0.0, "phi": phi_o, "duration": 0.02,
                           "rate": 100.0}}


def _period(rate: float, arms: bool = False) -> dict:
    req = copy.deepcopy(paper_request())
    req["object"] = {"shape": {"kind": "ellipse", "semi_axes": [0.14, 0.08]}, "mass": 0.43}
    req["trajectory"].update(duration=4.0, rate=rate)
    if not arms:
        req["robots"] = None
    return req


CASES = {
    "static, 3 samples": _static(0.12, 0.09, 0.4, 5.0),
    "static, no root": _static(0.1015625, 0.09375, 0.75, 2.0),
    "period, 250 Hz": _period(250.0),
    "period, 1 kHz": _period(1000.0),
    "period, 1 kHz, arms": _period(1000.0, arms=True),
}


def _cpu(req: dict, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.process_time()
        planner.plan(req)
        times.append(time.process_time() - t)
    return float(np.median(times))


def _same(a, b) -> bool:
    for name in type(a).model_fields:
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray):
            if va.tobytes() != vb.tobytes():
                return False
        elif name != "solver" and va != vb:  # the solver block holds timings
            return False
    return True


def main(repeat: int = 7) -> None:
    print("ellipse planning; ratio = old evaluation / current (higher is better)")
    print(f"{'case':22s} {'old ms':>8s} {'new ms':>8s} {'ratio':>6s} {'identical':>9s}")
    for name, req in CASES.items():
        new_plan = planner.plan(req)
        with _baseline():
            old_plan = planner.plan(req)
        n = max(1, repeat if name.startswith("static") else repeat // 2)
        with _baseline():
            t_old = _cpu(req, n)
        t_new = _cpu(req, n)
        print(f"{name:22s} {t_old * 1e3:8.1f} {t_new * 1e3:8.1f} {t_old / t_new:6.2f}"
              f" {_same(old_plan, new_plan)!s:>9s}")


if __name__ == "__main__":
    main()
