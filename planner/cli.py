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
    """Summarise a plan over its feasible samples, saying how many are not and why.

    Infeasible samples carry zero forces (and arm samples out of reach no joint angles),
    so ranges, angles and margins are taken over ``plan.feasible()`` only; a plan with
    none says so instead of printing the zeros as if they were results.
    """
    import numpy as np

    t = plan.array("t")
    ok = plan.feasible()
    n_ok = int(np.count_nonzero(ok))
    lines = [
        f"status            {plan.status.value} ({plan.solver.backend}, {plan.solver.solver_version})",
        f"samples           {len(t)} over {t[-1] - t[0]:.3f} s; {n_ok} feasible"
        + ("" if n_ok == len(t) else f", {len(t) - n_ok} not (statistics below over the feasible)"),
    ]
    if n_ok:
        def col(name: str) -> np.ndarray:
            return plan.array(name)[ok]

        a1, a2 = col("friction_angle1"), col("friction_angle2")
        lines += [
            f"phi1 range        [{col('phi1').min():.4f}, {col('phi1').max():.4f}] rad",
            f"phi2 range        [{col('phi2').min():.4f}, {col('phi2').max():.4f}] rad",
            f"f_cc range        [{col('f_cc').min():.6f}, {col('f_cc').max():.6f}] N",
            f"normal forces     >= {min(col('normal_force1').min(), col('normal_force2').min()):.4f} N",
            f"max |friction angle| {max(np.abs(a1).max(), np.abs(a2).max()):.3e} rad",
            f"min friction margin  {col('friction_margin').min():.4f} rad",
            f"force closure     {int(np.sum(plan.array('force_closure')[ok]))}/{n_ok} feasible samples",
            f"balance residual  {plan.solver.max_balance_residual:.2e}",
            f"cone violation    {plan.solver.max_cone_violation:.2e} N",
        ]
    else:
        lines.append("no feasible sample: no ranges, angles or residuals to report")
    lines.append(f"solve time        {plan.solver.solve_time_s * 1e3:.3f} ms "
                 f"(build {plan.solver.build_time_s * 1e3:.3f} ms)")
    counts: dict[str, int] = {}
    for s in plan.sample_status:
        counts[s] = counts.get(s, 0) + 1
    lines.append("sample status     " + ", ".join(f"{k}: {v}" for k, v in counts.items()))
    lines += [f"warning           {w}" for w in plan.warnings]
    if plan.diagnosis is not None:
        lines.append(f"diagnosis         {plan.diagnosis.message}")
    return "\n".join(lines)


def cmd_plan(args: argparse.Namespace) -> int:
    """Plan a request file and print a summary; exit 3 if the plan cannot be carried out."""
    import planner

    plan = planner.plan(_load(args.request), backend=args.backend)
    if args.output:
        from planner.encoding import encode_plan, format_from_path

        Path(args.output).write_bytes(encode_plan(plan, format_from_path(args.output)))
        print(f"plan written to {args.output}")
    print(_summary(plan))
    # 3: the plan cannot be carried out (forces infeasible, or the arms cannot realise it)
    unrealisable = plan.status.value in ("unreachable", "collision", "joint_limit", "torque_limit")
    return 3 if plan.status.is_infeasible or unrealisable else 0


# what each family's "build" and "solve" columns hold (printed under the table)
TIMING_NOTES = """\
times: wall clock per backend; total = build + solve + other.
  shared   the contact plan and the ForceProblem, built once before any backend (no row has it)
  build    closed-form: the shape check only (nothing to build); cvxpy: the parameterised
           problem and, on its first solve, the canonicalisation (cvxpy's compilation_time)
           when this problem structure is new to the backend, else only the parameter arrays; qpsolvers (thin, every
           solver): stacking the data once plus each sample's setup or update (OSQP, ProxQP,
           PIQP, HiGHS update one workspace; quadprog, Clarabel, SCS, ECOS set up afresh);
           qpsolvers with thin=False: what qpsolvers reports as build time per sample;
           batched: the sparse block problems (512 samples each) and the solver's setup
  solve    time inside the solver calls (cvxpy: each prob.solve but the first one's
           canonicalisation, parameter update included; thin qpsolvers: the solve calls only; thin=False: the
           solver's own solve time as qpsolvers reports it)
  other    the rest of the backend's wall time: the per-sample Python loop, status and
           accuracy checks, infeasibility certificates (phase one)"""


def _ms(seconds: float) -> str:
    """Milliseconds to three significant figures: a short time is never shown as 0.00."""
    ms = seconds * 1e3
    return f"{ms:.0f}" if ms >= 100 else f"{ms:.3g}"


def cmd_compare(args: argparse.Namespace) -> int:
    """Run a request on several backends and print the comparison (table or JSON).

    A progress bar on stderr (tqdm) names the backend being run; the table shows
    each backend's build, solve, other and total wall time (see ``TIMING_NOTES``).
    """
    from tqdm import tqdm  # type: ignore[import-untyped]

    from planner.comparison import SHARED_STAGE, compare

    names = [b.strip() for b in args.backends.split(",")] if args.backends else None
    wall: dict[str, float] = {}
    with tqdm(total=None, unit="stage", file=sys.stderr, leave=False,
              disable=args.no_progress) as bar:
        def progress(stage: str, index: int, total: int, seconds: float | None) -> None:
            bar.total = total
            if seconds is None:
                bar.set_description_str(stage)
                bar.refresh()
            else:
                wall[stage] = seconds
                bar.update(1)

        report = compare(_load(args.request), backends=names, reference=args.reference,
                         progress=progress)
    if args.json:
        print(report.model_dump_json(indent=2))
        return 0
    print(f"reference: {report.reference}")
    print(f"shared: {SHARED_STAGE} in {_ms(wall.get(SHARED_STAGE, 0.0))} ms")
    head = f"{'backend':22s} {'status':12s} {'build ms':>9s} {'solve ms':>9s} {'other ms':>9s} " \
           f"{'total ms':>9s} {'iters':>8s} {'max dev N':>10s} {'balance':>9s} {'cone viol':>9s}"
    print(head)
    print("-" * len(head))
    for b in report.backends:
        dev = "-" if b.max_force_deviation_n is None else f"{b.max_force_deviation_n:.2e}"
        total = wall.get(b.name, b.build_time_s + b.solve_time_s)
        other = max(total - b.build_time_s - b.solve_time_s, 0.0)
        print(f"{b.name:22s} {b.status.value:12s} {_ms(b.build_time_s):>9s} "
              f"{_ms(b.solve_time_s):>9s} {_ms(other):>9s} {_ms(total):>9s} {b.iterations:8d} "
              f"{dev:>10s} {b.max_balance_residual:9.1e} {b.max_cone_violation:9.1e}"
              + (f"  ({b.error})" if b.error else ""))
    print(TIMING_NOTES)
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


PLANNER_COMMANDS = ("plan", "compare", "backends")


def build_parser(plugins: bool = True) -> argparse.ArgumentParser:
    """Return the parser with ``plan``, ``compare``, ``backends`` and the plugged-in commands.

    ``plugins=False`` leaves the plugged-in commands out, so that running a planner
    command imports neither the service nor the controller (nor CasADi).
    """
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
    c.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    c.set_defaults(func=cmd_compare)
    b = sub.add_parser("backends", help="list the installed backends and what they solve")
    b.set_defaults(func=cmd_backends)
    for ep in entry_points(group="rolling_contacts.commands") if plugins else ():
        try:
            ep.load()(sub)
        except ImportError as exc:  # a package whose dependencies are missing
            print(f"rolling-contacts: subcommand {ep.name!r} unavailable: {exc}", file=sys.stderr)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; planner errors print one line and exit 2."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(plugins=not (argv and argv[0] in PLANNER_COMMANDS))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except PlannerError as exc:
        print(f"rolling-contacts: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
