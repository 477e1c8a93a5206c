"""Cold start: ``rolling-contacts plan examples/paper.json -o plan.json`` vs importing numpy.

The yardstick is a fresh interpreter that only imports what any planner must,
``python -c "import numpy, scipy.linalg, pydantic"``. Both run as subprocesses,
interleaved, several times; the figure for each is the minimum (the run least
disturbed by the other processes on the machine), in wall time and in CPU time
(user + system of the child). Goal: the plan within 1.5x of the imports.

    python -m bench.bench_cold_start [--runs N] [--backend NAME]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOAL = 1.5


def _run(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU time [s] of one subprocess (CPU: user + system of the child)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str] | None = None) -> int:
    """Time both commands, interleaved, and print the ratios against the goal."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--backend", default="closed-form")
    args = ap.parse_args(argv)
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "plan.json")
        cmds = {
            "imports": [py, "-c", "import numpy, scipy.linalg, pydantic"],
            "plan": [py, "-m", "planner.cli", "plan", str(ROOT / "examples" / "paper.json"),
                     "--backend", args.backend, "-o", out],
        }
        for cmd in cmds.values():  # warm the file cache and the .pyc files
            _run(cmd)
        times: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
        for _ in range(args.runs):
            for k, cmd in cmds.items():
                times[k].append(_run(cmd))
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in times.items()}
    print(f"cold start, min of {args.runs} interleaved runs ({args.backend})")
    print(f"{'command':48s} {'wall [s]':>9s} {'CPU [s]':>9s}")
    print(f"{'python -c import numpy, scipy.linalg, pydantic':48s} "
          f"{best['imports'][0]:9.3f} {best['imports'][1]:9.3f}")
    print(f"{'rolling-contacts plan paper.json -o plan.json':48s} "
          f"{best['plan'][0]:9.3f} {best['plan'][1]:9.3f}")
    rw, rc = best["plan"][0] / best["imports"][0], best["plan"][1] / best["imports"][1]
    print(f"ratio: wall {rw:.2f}x, CPU {rc:.2f}x (goal <= {GOAL}x): "
          f"{'met' if max(rw, rc) <= GOAL else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
