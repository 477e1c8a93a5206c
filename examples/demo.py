"""`make demo`: the paper's scenario end to end.

Plans examples/paper.json (Eq. (35), T_m = 4 s, y_O = 0.3 m, f_cc^d = 10 N),
compares the installed force-allocation backends on a one-second excerpt, draws
and animates the plan, and runs the closed-loop simulation of Section 5.1 with and without
feed-forward of the planned palm rates. Everything lands in out/.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import planner
from controller.figures import plot_plan
from planner.cli import _summary
from planner.models import dump_plan_json

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "out"


def main() -> int:
    OUT.mkdir(exist_ok=True)
    request = json.loads((ROOT / "examples" / "paper.json").read_text())
    plan = planner.plan(request)
    (OUT / "paper_plan.json").write_bytes(dump_plan_json(plan))
    print("== Plan of the paper's scenario (examples/paper.json) ==")
    print(_summary(plan))
    plot_plan(plan, OUT / "paper_plan.png", "examples/paper.json")
    from controller.animate import animate_plan

    info = animate_plan(plan, OUT / "paper_plan.mp4", title="paper scenario plan "
                        "(examples/paper.json): Eq. (35), T_m = 4 s, f_cc^d = 10 N, mu = 0.5")
    print(f"animation {info.path.name}: {info.frames} frames, {info.duration:.2f} s")

    excerpt = json.loads(json.dumps(request))
    excerpt["trajectory"]["duration"] = 1.0
    excerpt["trajectory"]["rate"] = 200.0
    report = planner.compare(excerpt)
    (OUT / "paper_compare.json").write_text(report.model_dump_json(indent=2))
    print("\n== Backends on a 1 s excerpt at 200 Hz (reference closed-form) ==")
    for b in report.backends:
        dev = "-" if b.max_force_deviation_n is None else f"{b.max_force_deviation_n:.1e} N"
        print(f"  {b.name:22s} {b.status.value:10s} max deviation {dev:>10s}  "
              f"solve {b.solve_time_s * 1e3:8.2f} ms")

    from dataclasses import replace

    from controller.simulate import preset, run, write_outputs

    print("\n== Closed-loop simulation of Section 5.1 (8 s at 1 kHz) ==")
    rows = []
    for ff, folder in ((False, "paper_sim"), (True, "paper_sim_feedforward")):
        result = run(replace(preset("paper"), feedforward_phi=ff), progress=True)
        # simulate writes the paper scenario's animation (not again for the feed-forward run)
        write_outputs(result, OUT / folder, animation="animation.mp4" if not ff else None)
        m = result.metrics
        rows.append((folder, m))
        print(f"  {folder}: peak error x {1e3 * m['max_abs_error_x_m']:.2f} mm, "
              f"y {1e3 * m['max_abs_error_y_m']:.3f} mm; after 1 s "
              f"{1e3 * max(m['max_abs_error_after_1s_x_m'], m['max_abs_error_after_1s_y_m']):.4f} mm; "
              f"f_cc time constant {m['f_cc_time_constant_s']:.3f} s; "
              f"max phi error after 1 s {m['max_phi_error_after_1s_rad']:.2e} rad; "
              f"slip {m['slip_events']}, separation {m['separation_events']}; "
              f"{m['realtime_ratio']:.2f}x real time")
    print("  animation paper_sim/animation.mp4")
    ratio = rows[0][1]["max_phi_error_after_1s_rad"] / rows[1][1]["max_phi_error_after_1s_rad"]
    print(f"  feed-forward of the planned phi rates cuts the phi lag of Figure 8 {ratio:.0f}x")
    print(f"\nResults in {OUT}/ : paper_plan.json, paper_plan.png, paper_plan.mp4, "
          f"paper_compare.json,\n"
          f"  paper_sim/ (Figures 7-9 without phi feed-forward, as in the paper),\n"
          f"  paper_sim_feedforward/ (the same with the planned phi rates fed forward)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
