"""Simulated seconds per wall second for the paper scenario at 1 kHz (no asserts on time).

The 1992 experiment ran this controller in real time on a PC/AT with a
floating-point coprocessor; the target here is a ratio >= 1 on one core.

    python bench/bench_simulate.py [--duration S] [--closed-form]

``--closed-form`` uses a plan computed here (equal load sharing) instead of the
planner, to time the controller and plant alone.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--closed-form", action="store_true")
    args = ap.parse_args()
    from controller.simulate import preset, run

    source = None
    if args.closed_form:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "controller"))
        from ctrl_helpers import ClosedFormPlanSource

        source = ClosedFormPlanSource()
    sc = replace(preset("paper"), duration=args.duration)
    t0 = time.perf_counter()
    r = run(sc, source, progress=False)
    wall = time.perf_counter() - t0
    m = r.metrics
    print(f"paper scenario, 1 kHz control, RK4 x{sc.substeps}: {m['simulated_time_s']:.2f} s "
          f"simulated in {wall:.2f} s wall (incl. plan and model build)")
    print(f"simulated seconds per wall second: {m['simulated_time_s'] / wall:.2f} "
          f"(loop only: {m['realtime_ratio']:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
