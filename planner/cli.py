"""The ``rolling-contacts`` command line.

``plan`` and ``compare`` live here; other packages add subcommands through the
entry-point group ``rolling_contacts.commands`` (each entry is a function
``register(subparsers)``), so the planner never imports the service or the
controller.
"""

from __future__ import annotations

import argparse
import json
import sys
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.errors import PlannerError

if TYPE_CHECKING:
    from planner.models import Plan


def _load(path: str) -> dict[str, Any]:
    try:
        text = sys.stdin.read() if path == "-" else Path(path).read_text()
    except OSError as exc:
        raise SystemExit(f"rolling-contacts: cannot read {path}: {exc.strerror}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemExit(f"rolling-contacts: {path} is not JSON: {exc}") from None


def _summary(plan: Plan) -> str:
    import numpy as np

    t = plan.array("t")
    a1, a2 = plan.array("friction_angle1"), plan.array("friction_angle2")
    lines = [
        f"status            {plan.status.value} ({plan.solver.backend}, {plan.solver.solver_version})",
        f"samples           {len(t)} over {t[-1] - t[0]:.3f} s",
        f"phi1 range        [{np.min(plan.array('phi1')):.4f}, {np.max(plan.array('phi1')):.4f}] rad",
        f"phi2 range        [{np.min(plan.array('phi2')):.4f}, {np.max(plan.array('phi2')):.4f}] rad",
        f"f_cc range        [{np.min(plan.array('f_cc')):.6f}, {np.max(plan.array('f_cc')):.6f}] N",
        f"normal forces     >= {min(np.min(plan.array('normal_force1')), np.min(plan.array('normal_force2'))):.4f} N",
        f"max |friction angle| {max(np.abs(a1).max(), np.abs(a2).max()):.3e} rad",
        f"min friction margin  {np.min(plan.array('friction_margin')):.4f} rad",
        f"force closure     {int(np.sum(plan.array('force_closure')))}/{len(t)} samples",
        f"balance residual  {plan.solver.max_balance_residual:.2e}",
        f"cone violation    {plan.solver.max_cone_violation:.2e} N",
        (f"solve time        {plan.solver.solve_time_s * 1e3:.3f} ms "
         f"(build {plan.solver.build_time_s * 1e3:.3f} ms)"),
    ]
    counts: dict[str, int] = {}
    for s in plan.sample_status:
        counts[s] = counts.get(s, 0) + 1
    lines.append("sample status     " + ", ".join(f"{k}: {v}" for k, v in counts.items()))
    if plan.diagnosis is not None:
        lines.append(f"diagnosis         {plan.diagnosis.message}")
    return "\n".join(lines)


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a request file and print a summary; exit 3 if the plan is infeasible."""
    import planner

    plan = planner.plan(_load(args.request), backend=args.backend)
    if args.output:
        from planner.encoding import encode_plan, format_from_path

        Path(args.output).write_bytes(encode_plan(plan, format_from_path(args.output)))
        print(f"plan written to {args.output}")
    print(_summary(plan))
    return 0 if not plan.status.is_infeasible else 3


def cmd_compare(args: argparse.Namespace) -> int:
    """Run a request on several backends and print the comparison (table or JSON)."""
    import planner

    names = [b.strip() for b in args.backends.split(",")] if args.backends else None
    report = planner.compare(_load(args.request), backends=names, reference=args.reference)
    if args.json:
        print(report.model_dump_json(indent=2))
        return 0
    print(f"reference: {report.reference}")
    head = f"{'backend':22s} {'status':12s} {'build ms':>9s} {'solve ms':>10s} {'iters':>8s} " \
           f"{'max dev N':>10s} {'balance':>9s} {'cone viol':>9s}"
    print(head)
    print("-" * len(head))
    for b in report.backends:
        dev = "-" if b.max_force_deviation_n is None else f"{b.max_force_deviation_n:.2e}"
        print(f"{b.name:22s} {b.status.value:12s} {b.build_time_s * 1e3:9.2f} "
              f"{b.solve_time_s * 1e3:10.2f} {b.iterations:8d} {dev:>10s} "
              f"{b.max_balance_residual:9.1e} {b.max_cone_violation:9.1e}"
              + (f"  ({b.error})" if b.error else ""))
    return 0


def cmd_backends(args: argparse.Namespace) -> int:
    """List the installed backends, their versions and what they solve."""
    from planner.backends import available_backends, get_backend

    for name in available_backends():
        be = get_backend(name)
        c = be.capabilities
        caps = ", ".join(k for k, v in (("QP", c.qp), ("SOCP", c.socp), ("batched", c.batched),
                                         ("warm start", c.warm_start)) if v)
        print(f"{name:22s} {be.version():40s} {caps}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the parser with ``plan``, ``compare``, ``backends`` and the plugged-in commands."""
    parser = argparse.ArgumentParser(
        prog="rolling-contacts",
        description="Plan and control rolling contacts in two-arm manipulation "
                    "(Paljug, Yun, Kumar 1992).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan palm orientations and contact forces")
    p.add_argument("request", help="plan request JSON (examples/paper.json), or - for stdin")
    p.add_argument("--backend", help="force-allocation backend (default: the request's)")
    p.add_argument("-o", "--output", help="write the plan here: .json, .npz (numpy) or .arrow (Arrow IPC stream), by suffix")
    p.set_defaults(func=cmd_plan)
    c = sub.add_parser("compare", help="compare force-allocation backends on one request")
    c.add_argument("request", help="plan or allocation request JSON")
    c.add_argument("--backends", help="comma-separated names (default: all installed)")
    c.add_argument("--reference", help="backend to measure against (default: closed-form)")
    c.add_argument("--json", action="store_true", help="print JSON instead of a table")
    c.set_defaults(func=cmd_compare)
    b = sub.add_parser("backends", help="list the installed backends and what they solve")
    b.set_defaults(func=cmd_backends)
    for ep in entry_points(group="rolling_contacts.commands"):
        try:
            ep.load()(sub)
        except ImportError as exc:  # a package whose dependencies are missing
            print(f"rolling-contacts: subcommand {ep.name!r} unavailable: {exc}", file=sys.stderr)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; planner errors print one line and exit 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except PlannerError as exc:
        print(f"rolling-contacts: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
