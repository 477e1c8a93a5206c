"""Simulated seconds per CPU second on the paper scenario, before and after (issue 13, goal 6).

    python -m bench.bench_simulate [--duration S] [--repeat N] [--baseline REV]

Side by side in one process, alternating, median of ``--repeat`` runs of
``controller.loop.run`` on the paper preset (rigid plant, 1 kHz, plan included):

* ``baseline``: the simulator as it was before the compiled step (the ``controller``
  package of git revision REV, default the parent of the commit that added
  ``controller/compiled_step.py``, imported as ``controller_base``);
* ``generic``: today's generic loop, ``run(..., fast=False)``;
* ``fast-vm``: the compiled steps on CasADi's virtual machine (``ROLLING_CONTACTS_JIT=0``);
* ``fast-c``: the compiled steps as C (``ROLLING_CONTACTS_JIT=1``; built once and cached,
  the one-off build's CPU time, the compiler's included, is printed apart).

CPU time is this process's plus its children's (the C compiler). It prints each path's
simulated seconds per CPU second, the ratios to the baseline, the goal (>= 10x real time)
and the largest difference of every logged column between the baseline and the fast
paths. No asserts on time.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOAL = 10.0  # simulated seconds per CPU second


def cpu() -> float:
    """CPU seconds of this process and its finished children."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def baseline_rev() -> str:
    """The parent of the commit that added controller/compiled_step.py."""
    out = subprocess.run(["git", "-C", str(ROOT), "log", "--diff-filter=A", "--format=%H",
                          "--", "controller/compiled_step.py"], capture_output=True, text=True,
                         check=True).stdout.split()
    if not out:
        raise RuntimeError("no commit adds controller/compiled_step.py")
    return out[-1] + "^"


def load_baseline(rev: str):
    """The ``controller`` package of ``rev`` as ``controller_base`` (planner shared)."""
    tmp = Path(tempfile.mkdtemp(prefix="rc-baseline-"))
    pkg = tmp / "controller_base"
    pkg.mkdir()
    names = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "--name-only", rev,
                            "controller/"], capture_output=True, text=True,
                           check=True).stdout.split()
    imp = re.compile(r"^(\s*)(from|import)\s+controller\b", re.MULTILINE)
    for name in names:
        if not name.endswith(".py"):
            continue
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{name}"],
                              capture_output=True, text=True, check=True).stdout
        (pkg / Path(name).name).write_text(imp.sub(r"\1\2 controller_base", text))
    sys.path.insert(0, str(tmp))
    return importlib.import_module("controller_base.loop"), \
        importlib.import_module("controller_base.scenario")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time [s]")
    ap.add_argument("--repeat", type=int, default=3, help="runs per path (median)")
    ap.add_argument("--baseline", default=None, help="git revision of the 'before' code")
    args = ap.parse_args()
    from controller.loop import run
    from controller.scenario import preset

    sc = replace(preset("paper"), duration=args.duration)
    try:
        rev = args.baseline or baseline_rev()
        base_loop, base_scen = load_baseline(rev)
        base_sc = replace(base_scen.preset("paper"), duration=args.duration)
        print(f"baseline: controller/ of {rev}")
    except (RuntimeError, subprocess.CalledProcessError, OSError) as exc:
        print(f"baseline: git revision not available ({exc}); the generic loop stands in")
        base_loop, base_sc = None, sc

    def base():
        if base_loop is None:
            return run(sc, None, progress=False, fast=False)
        return base_loop.run(base_sc, None, progress=False)

    def with_jit(mode):
        def go():
            os.environ["ROLLING_CONTACTS_JIT"] = mode
            try:
                return run(sc, None, progress=False)
            finally:
                os.environ.pop("ROLLING_CONTACTS_JIT", None)
        return go

    paths = {"baseline": base, "generic": lambda: run(sc, None, progress=False, fast=False),
             "fast-vm": with_jit("0"), "fast-c": with_jit("1")}
    short = replace(sc, duration=0.01)  # builds the models (and the C: its cost apart)
    for name in ("generic", "fast-vm"):
        run(short, None, progress=False, fast=name != "generic")
    if base_loop is not None:
        base_loop.run(replace(base_sc, duration=0.01), None, progress=False)
    c0 = cpu()
    with_jit("1")()  # first C build, or the cache
    print(f"fast-c first run (C build if not cached under "
          f"{__import__('controller.compiled_step', fromlist=['x']).cache_dir()}): "
          f"{cpu() - c0:.2f} s CPU")

    times: dict[str, list[float]] = {k: [] for k in paths}
    results = {}
    for _ in range(args.repeat):
        for name, go in paths.items():
            c0 = cpu()
            results[name] = go()
            times[name].append(cpu() - c0)
    sim = results["fast-c"].metrics["simulated_time_s"]
    print(f"\npaper scenario, rigid plant, 1 kHz, RK4 x{sc.substeps}: {sim:.2f} s simulated; "
          f"CPU s per run (median of {args.repeat}, plan and model build included)")
    med = {k: float(np.median(v)) for k, v in times.items()}
    for name in paths:
        print(f"  {name:9s} {med[name]:7.3f} s CPU  -> {sim / med[name]:6.2f} simulated s per "
              f"CPU s  ({med['baseline'] / med[name]:5.2f}x the baseline)")
    best = sim / med["fast-c"]
    print(f"goal: >= {GOAL:.0f}x real time in CPU time: fast-c {best:.1f}x "
          f"({'met' if best >= GOAL else 'NOT met'}); fast-vm {sim / med['fast-vm']:.1f}x")

    from controller import compiled_step
    from controller.loop import setup

    loops = []
    for mode in ("0", "1"):  # the ticks alone: setup (plan, models) left out
        os.environ["ROLLING_CONTACTS_JIT"] = mode
        try:
            st = setup(sc)
            c0 = cpu()
            compiled_step.run_loop(st, sc, progress=False)
            loops.append(cpu() - c0)
        finally:
            os.environ.pop("ROLLING_CONTACTS_JIT", None)
    print(f"the ticks alone (compiled_step.run_loop, log columns included): fast-vm "
          f"{sim / loops[0]:.1f}x, fast-c {sim / loops[1]:.1f}x real time")

    ref = results["baseline"].traj
    print("\nlargest |difference| to the baseline per logged column (SI units of the column)")
    for name in ("generic", "fast-vm", "fast-c"):
        tr = results[name].traj
        worst = {k: float(np.nanmax(np.abs(np.asarray(tr[k], float) - np.asarray(ref[k], float))))
                 for k in ref}
        top = max(worst, key=worst.get)
        print(f"  {name:9s} max {worst[top]:.2e} ({top}); " + ", ".join(
            f"{k} {v:.1e}" for k, v in worst.items() if k != top))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
