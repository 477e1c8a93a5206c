"""``rolling-contacts animate``: a plan, a plan request or a ``simulate`` output as a video.

Discovered through the entry-point group ``rolling_contacts.commands`` as
``animate = "controller.animate_cli:register"``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``animate`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "animate",
        help="animate a plan or a simulation: arms, ball, contacts, forces, friction cones",
        description="Draw the two arms, the palms, the ball with its rotation mark, the "
                    "contacts, the contact forces and their friction cones (red when a force "
                    "leaves its cone), the desired path and the time, frame by frame. "
                    "PLAN_OR_RUN is a plan JSON (rolling-contacts plan -o), a plan request "
                    "JSON (planned here first), or a simulate output directory (true state, "
                    "planned contacts as ghosts).",
    )
    p.add_argument("source", metavar="PLAN_OR_RUN", type=Path)
    p.add_argument("-o", "--output", required=True, type=Path, help="out.mp4 or out.gif")
    p.add_argument("--fps", type=float, default=25.0, help="frames per second (default 25)")
    p.add_argument("--speed", type=float, default=1.0,
                   help="simulated seconds per second of video (default 1)")
    p.add_argument("--start", type=float, help="first time shown [s]")
    p.add_argument("--end", type=float, help="last time shown [s]")
    p.add_argument("--dpi", type=int, default=100, help="pixels per inch of the 8 x 6.4 in frame")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate)
    return p


def _error(msg: str) -> int:
    print(f"rolling-contacts animate: error: {msg}", file=sys.stderr)
    return 2


def cmd_animate(args) -> int:
    from controller.animate import AnimationError, animate_plan, animate_run

    opts = {"fps": args.fps, "speed": args.speed, "start": args.start, "end": args.end,
            "dpi": args.dpi, "progress": not args.no_progress}
    src: Path = args.source
    try:
        if src.is_dir():
            info = animate_run(src, args.output, **opts)
        elif src.is_file():
            try:
                doc = json.loads(src.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                return _error(f"{src} is not JSON: {exc}")
            if not isinstance(doc, dict):
                return _error(f"{src}: expected a JSON object (a plan or a plan request)")
            if "t" not in doc and "trajectory" in doc:  # a request: plan it first
                import planner
                from planner.errors import PlannerError

                try:
                    doc = planner.plan(doc)
                except PlannerError as exc:
                    return _error(f"{src}: {exc}")
            info = animate_plan(doc, args.output, **opts)
        else:
            return _error(f"{src}: no such file or directory")
    except AnimationError as exc:
        return _error(str(exc))
    print(f"wrote {info.path}: {info.frames} frames at {info.fps:g} fps ({info.duration:.2f} s, "
          f"{info.speed:g}x, t = {info.times[0]:.3f} .. {info.times[-1]:.3f} s)")
    return 0
