"""A bad scenario file answered by ``rolling-contacts simulate``, before and after (issue 8).

    python -m bench.bench_cli_error [--runs N]

``rolling-contacts simulate --scenario BAD.json -o OUT`` (an ellipse too elongated for the
rolling series) in a fresh process, both as subprocesses, interleaved, ``--runs`` times:

* ``baseline``: the command as it was, importing the simulator (``controller.simulate``,
  whose reference needs ``scipy.interpolate``) before it reads the scenario: here
  ``python -c "import controller.simulate; from planner.cli import main; ..."``;
* ``now``: the installed console script, which reads and checks the scenario first and
  imports the simulator only to run it.

Both must exit 2 with the same one-line message. It prints the median CPU (user + system
of the child) and wall time of each and the ratio. No asserts on time.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BAD = {"request": {"object": {"shape": {"kind": "ellipse", "semi_axes": [0.5, 0.1]}}}}


def _run(cmd: list[str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall and CPU time [s] of one subprocess (CPU: user + system of the child)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, check=False, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="rc-bench-cli-"))
    bad = tmp / "bad.json"
    bad.write_text(json.dumps(BAD))
    argv_sim = ["simulate", "--scenario", str(bad), "-o", str(tmp / "out")]
    cmds = {
        "baseline": [sys.executable, "-c",
                     ("import sys, controller.simulate; from planner.cli import main; "
                      f"sys.exit(main({argv_sim!r}))")],
        "now": [str(Path(sys.executable).with_name("rolling-contacts")), *argv_sim],
    }
    got: dict[str, list[tuple[float, float]]] = {k: [] for k in cmds}
    errs = {}
    for _ in range(args.runs):
        for name, cmd in cmds.items():
            wall, cpu, p = _run(cmd)
            if p.returncode != 2:
                raise RuntimeError(f"{name}: exit {p.returncode}, {p.stderr[-300:]}")
            errs[name] = p.stderr
            got[name].append((wall, cpu))
    if errs["baseline"] != errs["now"]:
        raise RuntimeError(f"the messages differ: {errs}")
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v))
           for k, v in got.items()}
    print(f"bad scenario file, {args.runs} runs each, median; message: {errs['now'].strip()}")
    for k, (w, c) in med.items():
        print(f"  {k:8s}: CPU {c:.3f} s, wall {w:.3f} s")
    print(f"  ratio baseline / now: CPU {med['baseline'][1] / med['now'][1]:.2f}x, "
          f"wall {med['baseline'][0] / med['now'][0]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
