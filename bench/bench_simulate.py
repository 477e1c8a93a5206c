"""Simulated seconds per wall second for the paper scenario at 1 kHz (no asserts on time).

The 1992 experiment ran this controller in real time on a PC/AT with a
floating-point coprocessor; the target here is a ratio >= 1 on one core.

    python -m bench.bench_simulate [--duration S]

The real-time factor is simulated time over wall time, for the whole run (plan,
model build, loop) and for the control loop alone.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    args = ap.parse_args()
    from controller.simulate import preset, run

    sc = replace(preset("paper"), duration=args.duration)
    t0 = time.perf_counter()
    r = run(sc, None, progress=False)
    wall = time.perf_counter() - t0
    m = r.metrics
    print(f"paper scenario, 1 kHz control, RK4 x{sc.substeps}: {m['simulated_time_s']:.2f} s "
          f"simulated in {wall:.2f} s wall (incl. plan and model build)")
    print(f"simulated seconds per wall second: {m['simulated_time_s'] / wall:.2f} "
          f"(loop only: {m['realtime_ratio']:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
