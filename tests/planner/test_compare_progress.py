"""``rolling-contacts compare``: progress per backend and honest timing columns."""

import copy
import json

from planner.cli import main
from planner.comparison import SHARED_STAGE, compare


def _short(paper_request):
    r = copy.deepcopy(paper_request)
    r["trajectory"].update(duration=0.3, rate=100.0)
    return r


def test_progress_reports_every_stage_start_and_end(paper_request):
    events = []
    report = compare(_short(paper_request), backends=["qpsolvers:quadprog", "batched:osqp"],
                     progress=lambda *e: events.append(e))
    stages = [SHARED_STAGE, "closed-form", "qpsolvers:quadprog", "batched:osqp"]
    assert [e[0] for e in events] == [s for s in stages for _ in range(2)]
    assert [e[1] for e in events] == [0, 0, 1, 1, 2, 2, 3, 3]
    assert {e[2] for e in events[2:]} == {4}  # counted with the reference once it is known
    starts, ends = events[::2], events[1::2]
    assert all(e[3] is None for e in starts) and all(e[3] > 0 for e in ends)
    # a backend's wall time covers what it reports as build + solve
    wall = {e[0]: e[3] for e in ends}
    for row in report.backends:
        assert row.build_time_s + row.solve_time_s <= wall[row.name] * (1 + 1e-9) + 1e-6


def test_compare_table_shows_total_and_explains_build(paper_request, tmp_path, capsys):
    f = tmp_path / "short.json"
    f.write_text(json.dumps(_short(paper_request)))
    assert main(["compare", str(f), "--backends", "closed-form,qpsolvers:quadprog"]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    head = next(line for line in lines if line.startswith("backend"))
    assert head.split()[2:10] == ["build", "ms", "solve", "ms", "other", "ms", "total", "ms"]
    for line in lines:
        if line.startswith(("closed-form", "qpsolvers:quadprog")):
            build, solve, other, total = (float(v) for v in line.split()[2:6])
            assert solve > 0.0 and total > 0.0  # never a 0.00 for a solve that took time
            assert abs(build + solve + other - total) <= 0.01 * total + 1e-3
    assert any(line.strip().startswith("build") and "cvxpy" in line for line in lines)
    assert "qpsolvers:quadprog" in captured.err  # the progress bar names the backend
    assert main(["compare", str(f), "--backends", "closed-form", "--no-progress"]) == 0
    assert "closed-form" not in capsys.readouterr().err


def test_cvxpy_one_instant_solve_is_not_counted_as_build():
    """One sample on a new structure: cvxpy's canonicalisation is build, the solver's call is
    solve; the first solve is not all booked as build (a 0.00 ms solve that took time)."""
    from service.routes.examples import HOLD

    for name in ("cvxpy:CLARABEL", "cvxpy:ECOS"):
        row = compare(HOLD, backends=[name]).backends[-1]
        assert row.name == name and row.status.value == "optimal"
        assert row.solve_time_s > 0.0 and row.build_time_s > 0.0
