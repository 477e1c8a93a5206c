"""``rolling-contacts simulate``: the subcommand this package adds to the project's CLI.

Discovered through the entry-point group ``rolling_contacts.commands`` as
``simulate = "controller.cli:register"``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``simulate`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "simulate",
        help="closed-loop simulation of Section 5 (paper or experiment scenario)",
        description="Simulate the two-arm rolling-contact system under the nonlinear "
                    "feedback of Section 3.2; writes metrics.json, trajectory.csv/.npz "
                    "and figures like the paper's Figures 7-9 / 11-13.",
    )
    p.add_argument("--scenario", default="paper",
                   help="paper | experiment | FILE.json (Scenario fields, optional 'base')")
    p.add_argument("--feedforward", action=argparse.BooleanOptionalAction, default=None,
                   help="feed the planned phi1, phi2 derivatives forward (default: off, "
                        "as in the paper, which shows Figure 8's lag)")
    p.add_argument("--service", metavar="URL",
                   help="get the plan from the HTTP service at URL instead of in process")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the plan's)")
    p.add_argument("--seed", type=int, help="seed of every random draw (experiment)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, type=Path, help="output directory")
    p.set_defaults(func=cmd_simulate)
    return p


def cmd_simulate(args) -> int:
    from controller.plan_source import HttpPlanSource, InProcessPlanSource, PlanSourceError
    from controller.simulate import preset, run, write_outputs

    try:
        sc = preset(args.scenario)
    except (FileNotFoundError, ValueError, TypeError) as exc:
        print(f"rolling-contacts simulate: error: {exc}", file=sys.stderr)
        return 2
    if args.feedforward is not None:
        sc = replace(sc, feedforward_phi=args.feedforward)
    if args.duration is not None:
        sc = replace(sc, duration=args.duration)
    if args.seed is not None:
        sc = replace(sc, seed=args.seed)
    source = HttpPlanSource(args.service) if args.service else InProcessPlanSource()
    try:
        result = run(sc, source, progress=not args.no_progress)
    except PlanSourceError as exc:
        print(f"rolling-contacts simulate: error: {exc}", file=sys.stderr)
        return 2
    paths = write_outputs(result, args.output)
    m = result.metrics
    print(f"scenario {sc.name}: {m['simulated_time_s']:.2f} s simulated in "
          f"{m['wall_time_s']:.2f} s ({m['realtime_ratio']:.2f}x real time)")
    print(f"  peak error x {1e3 * m['max_abs_error_x_m']:.3f} mm, y "
          f"{1e3 * m['max_abs_error_y_m']:.3f} mm; after 1 s x "
          f"{1e3 * m['max_abs_error_after_1s_x_m']:.4f} mm, y "
          f"{1e3 * m['max_abs_error_after_1s_y_m']:.4f} mm")
    print(f"  f_cc time constant {m['f_cc_time_constant_s']:.3f} s; slip events "
          f"{m['slip_events']}, separation events {m['separation_events']}")
    print(f"wrote {len(paths)} files to {args.output}/ (figures: "
          + ", ".join(p.name for p in paths if p.suffix == ".png") + ")")
    return 0
