"""``rolling-contacts simulate``: the subcommand this package adds to the project's CLI.

Discovered through the entry-point group ``rolling_contacts.commands`` as
``simulate = "controller.cli:register"``. Flags carry the scenario fields' names
(``--feedforward-phi`` sets ``feedforward_phi``); any bad scenario, field or
plan is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path


def _field_help() -> str:
    from controller.scenario import Scenario

    doc = Scenario.__doc__ or ""
    lines = re.findall(r"^    (\w+): (.+(?:\n        .+)*)", doc, flags=re.MULTILINE)
    return "\n".join(f"  {name:24s} {' '.join(text.split())}" for name, text in lines)


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``simulate`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "simulate",
        help="closed-loop simulation of Section 5 (paper or experiment scenario, or a file)",
        description="Simulate the two-arm rolling-contact system under the nonlinear "
                    "feedback of Section 3.2; writes metrics.json, trajectory.csv/.npz "
                    "and figures like the paper's Figures 7-9 / 11-13.",
        epilog="A scenario file is a JSON object: optional \"base\" (\"paper\" or "
               "\"experiment\"), \"request\" (a plan request, as for `rolling-contacts "
               "plan`; its object must be a circle) and any of these fields:\n"
               + _field_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", default="paper",
                   help="paper | experiment | FILE.json (default: paper)")
    p.add_argument("--feedforward-phi", "--feedforward", dest="feedforward_phi",
                   action=argparse.BooleanOptionalAction, default=None,
                   help="feed the planned phi1, phi2 rates forward (default: the scenario's; "
                        "off in the paper, which shows Figure 8's lag)")
    p.add_argument("--service", metavar="URL",
                   help="get the plan from the HTTP service at URL instead of in process")
    p.add_argument("--duration", type=float, help="simulated time [s] (default: the plan's)")
    p.add_argument("--control-rate", dest="control_rate", type=float,
                   help="controller rate [Hz] (default 1000)")
    p.add_argument("--seed", type=int, help="seed of every random draw (experiment)")
    p.add_argument("--plant", choices=("rigid", "mujoco"),
                   help="rigid rolling model (default) or MuJoCo's contacts")
    p.add_argument("--tactile-sensing", dest="tactile_sensing", choices=("off", "exact", "table1"),
                   help="per-tick tactile contacts and the pose estimated from them (Section "
                        "5.2); default: table1 on MuJoCo, off on the rigid plant")
    p.add_argument("--figures", action=argparse.BooleanOptionalAction, default=True,
                   help="draw the figures (default: on; off for quick or batch runs)")
    p.add_argument("--animate", action=argparse.BooleanOptionalAction, default=None,
                   help="write an animation of the run (default: on for the paper scenario)")
    p.add_argument("--animation", default="animation.mp4", metavar="FILE",
                   help="animation file name inside the output directory (.mp4 or .gif)")
    p.add_argument("--animation-fps", type=float, default=25.0, help="animation frame rate")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, type=Path, help="output directory")
    p.set_defaults(func=cmd_simulate)
    return p


def _fail(exc) -> int:
    msg = " ".join(str(exc).split())
    print(f"rolling-contacts simulate: error: {msg}", file=sys.stderr)
    return 2


def cmd_simulate(args) -> int:
    from controller.errors import ScenarioError
    from controller.plan_source import HttpPlanSource, InProcessPlanSource
    from controller.scenario import make_scenario, preset
    from planner.errors import PlannerError

    try:
        sc = preset(args.scenario)
        overrides = {k: getattr(args, k) for k in ("feedforward_phi", "duration",
                                                   "control_rate", "seed", "plant",
                                                   "tactile_sensing")
                     if getattr(args, k, None) is not None}
        if overrides:
            sc = make_scenario(sc, **overrides)
        source = HttpPlanSource(args.service) if args.service else InProcessPlanSource()
        animate = args.animate if args.animate is not None else args.scenario == "paper"
        if animate and Path(args.animation).suffix.lower() not in (".mp4", ".gif"):
            raise ScenarioError("animation", f"{args.animation!r}: the name must end in .mp4 "
                                "or .gif")
        if not (args.animation_fps > 0 and math.isfinite(args.animation_fps)):
            raise ScenarioError("animation_fps", f"{args.animation_fps}: must be positive")
        # the simulator (scipy's splines among its imports) only once the scenario is valid:
        # a bad file is answered without loading it
        from controller.simulate import run, write_outputs

        try:
            result = run(sc, source, progress=not args.no_progress)
        finally:
            if isinstance(source, HttpPlanSource):
                source.close()
    except PlannerError as exc:
        return _fail(exc)
    paths = write_outputs(result, args.output, figures=args.figures,
                          animation=args.animation if animate else None, fps=args.animation_fps)
    m = result.metrics
    print(f"scenario {sc.name}: {m['simulated_time_s']:.2f} s simulated in "
          f"{m['wall_time_s']:.2f} s ({m['realtime_ratio']:.2f}x real time)")
    if m["plan_samples_not_ok"]:
        print(f"  plan: {m['plan_samples_not_ok']} of {m['plan_samples']} samples not ok")
    for w in m["warnings"]:
        print(f"  warning: {w}")
    print(f"  peak error x {1e3 * m['max_abs_error_x_m']:.3f} mm, y "
          f"{1e3 * m['max_abs_error_y_m']:.3f} mm; after 1 s x "
          f"{1e3 * m['max_abs_error_after_1s_x_m']:.4f} mm, y "
          f"{1e3 * m['max_abs_error_after_1s_y_m']:.4f} mm")
    print(f"  f_cc time constant {m['f_cc_time_constant_s']:.3f} s; max friction angle "
          f"after 1 s {math.degrees(m['max_friction_angle_after_1s_rad']):.3f} deg; slip events "
          f"{m['slip_events']}, separation events {m['separation_events']}")
    if "max_abs_estimate_error_after_1s_x_m" in m:
        print(f"  plant {m['plant']}, tactile sensing {m['tactile_sensing']}: estimated pose off "
              f"by x {1e3 * m['max_abs_estimate_error_after_1s_x_m']:.4f} mm, y "
              f"{1e3 * m['max_abs_estimate_error_after_1s_y_m']:.4f} mm after 1 s")
    figures = ", ".join(p.name for p in paths if p.suffix == ".png") or "none"
    print(f"wrote {len(paths)} files to {args.output}/ (figures: {figures}"
          + (f"; animation {args.animation}" if animate else "") + ")")
    return 0
