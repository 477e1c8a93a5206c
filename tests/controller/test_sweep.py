"""``rolling-contacts sweep``: same table on local processes and on Dask, resumable, clear errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from controller.sweep import (
    TIMING_COLUMNS,
    SweepError,
    expand,
    make_executor,
    run_key,
    run_one,
    sweep,
)
from planner.cli import main

SPEC = {"base": "paper", "set": {"duration": 0.03},
        "grid": {"initial_squeeze": [3.0, 4.0]}, "seeds": [0, 1],
        "plot": ["f_cc_initial_n"]}
QUIET = {**SPEC, "plot": []}  # the same runs, no plots


def _physics(rows):
    """Every column but the wall-clock ones, row by row."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _same(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            x, y = ra[k], rb[k]
            if isinstance(x, float) and math.isnan(x):
                assert isinstance(y, float) and math.isnan(y), k
            else:
                assert x == y, k


def test_local_and_dask_local_cluster_give_the_same_table_and_resume_runs_nothing(tmp_path):
    with make_executor(workers=2) as ex:
        local = sweep(SPEC, tmp_path / "local", ex, progress=False)
        assert local.ran == 4 and local.reused == 0
        assert all(r["error"] == "" for r in local.rows)
        # one Dask worker process (and its nanny): the table must not depend on the
        # executor; completion out of order is the two-process pool's part above
        with make_executor(cluster="local", workers=1) as dask_ex:
            dask = sweep(QUIET, tmp_path / "dask", dask_ex, progress=False)
        assert dask.ran == 4
        _same(_physics(local.rows), _physics(dask.rows))
        # one more seed: only the new runs are run
        more = sweep({**QUIET, "seeds": [0, 1, 2]}, tmp_path / "more", ex, progress=False)
    # the files hold the same table: one row per run, in run order, with params and metrics
    t_local = pq.read_table(tmp_path / "local" / "results.parquet").to_pylist()
    t_dask = pq.read_table(tmp_path / "dask" / "results.parquet").to_pylist()
    _same(_physics(t_local), _physics(t_dask))
    assert [r["run_index"] for r in t_local] == [0, 1, 2, 3]
    assert [(r["initial_squeeze"], r["seed"]) for r in t_local] == [(3.0, 0), (3.0, 1),
                                                                    (4.0, 0), (4.0, 1)]
    # physics in the table: the initial squeeze is the f_cc the run starts from
    for r in t_local:
        assert r["f_cc_initial_n"] == pytest.approx(r["initial_squeeze"], rel=2e-2)
    assert (tmp_path / "local" / "results.csv").read_text().count("\n") == 5
    assert (tmp_path / "local" / "sweep_f_cc_initial_n.png").stat().st_size > 10_000
    assert not list((tmp_path / "dask").glob("*.png"))  # "plot": [] draws none
    # resuming: nothing is re-run (no executor is even started), the table is the same
    again = sweep(QUIET, tmp_path / "local", progress=False)
    assert again.ran == 0 and again.reused == 4
    _same(again.rows, local.rows)
    assert more.ran == 6
    more_resumed = sweep({**QUIET, "seeds": [0, 1, 2]}, tmp_path / "local", progress=False,
                         executor=_InProcess([0, 1]))
    assert more_resumed.ran == 2 and more_resumed.reused == 4
    _same(_physics(more_resumed.rows), _physics(more.rows))


class _InProcess:
    """Runs in process (the runs left are cheap), and records the seeds it was asked to run."""

    def __init__(self, expected_seeds):
        self.expected = expected_seeds

    def submit(self, fn, scenario, seed):
        from concurrent.futures import Future

        assert seed not in self.expected, f"seed {seed} was finished and is re-run"
        f = Future()
        f.set_result(fn(scenario, seed))
        return f


def test_run_one_returns_scalar_metrics_of_the_simulator():
    m = run_one({**expand(SPEC)[0][0].scenario}, seed=0)
    assert all(isinstance(v, float) for v in m.values())
    assert m["slip_events"] == 0.0 and m["simulated_time_s"] == pytest.approx(0.03)
    assert m["initial_squeeze_n"] == 3.0
    assert np.isnan(m["slip_last_end_s"])  # no slip event
    low = run_one({**expand(SPEC)[0][0].scenario, "initial_squeeze": 2.1}, seed=0)
    assert low["slip_events"] > 0 and 0 <= low["slip_last_end_s"] < 0.03


def test_random_sample_is_reproducible_and_keys_follow_parameters():
    spec = {"base": "paper", "random": {"samples": 3, "seed": 7, "fields": {
        "request.friction_coefficient": {"uniform": [0.4, 0.7]},
        "initial_offset.1": {"normal": [0.0, 0.001]},
        "initial_squeeze": {"choice": [3.0, 4.0]}}}, "seeds": {"count": 2}}
    runs, params = expand(spec)
    again, _ = expand(spec)
    assert params == ["request.friction_coefficient", "initial_offset.1", "initial_squeeze"]
    assert [r.run_id for r in runs] == [r.run_id for r in again]
    assert len({r.run_id for r in runs}) == 6
    mu = [r.scenario["request"]["friction_coefficient"] for r in runs]
    assert all(0.4 <= x <= 0.7 for x in mu) and mu[0] == mu[1] != mu[2]
    assert runs[0].scenario["initial_offset"][1] == runs[0].params["initial_offset.1"]
    s = runs[0].scenario
    assert run_key(s, 0) != run_key({**s, "initial_squeeze": 5.0}, 0) != run_key(s, 1)


@pytest.mark.parametrize("spec, words", [
    ({"grid": {"initial_squeze": [1.0]}}, "unknown scenario field 'initial_squeze'"),
    ({"grid": {"initial_offset.5": [1.0]}}, "index 5 out of range"),
    ({"grid": {"duration": []}}, "non-empty list"),
    ({"grid": {"duration": [1]}, "random": {}}, "either 'grid' or 'random'"),
    ({"random": {"samples": 2, "fields": {"duration": {"gauss": [1, 2]}}}}, "uniform"),
    ({"seeds": {"count": 0}}, "seeds.count"),
    ({"base": "nope"}, "no scenario 'nope'"),
    ({"colour": 1}, "unknown key"),
    ({"plot": "max_abs_error_y_m"}, "plot: 'max_abs_error_y_m': a list of metric names"),
    ({"plot": [1]}, "a list of metric names"),
])
def test_bad_specs_are_refused_with_the_field_named(spec, words):
    with pytest.raises(SweepError, match=words):
        expand(spec)


def test_cli_reports_bad_spec_in_one_line(tmp_path, capsys):
    f = tmp_path / "spec.json"
    f.write_text(json.dumps({"grid": {"initial_squeze": [1.0]}}))
    assert main(["sweep", str(f), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rolling-contacts sweep: error: field 'initial_squeze'")
    assert len(err.splitlines()) == 1
    f.write_text("{not json")
    assert main(["sweep", str(f), "-o", str(tmp_path / "out")]) == 2
    assert "is not JSON" in capsys.readouterr().err


def test_failed_run_is_a_row_with_its_error(tmp_path):
    """A run the simulator refuses is recorded, not fatal; the others still run."""
    spec = {"base": "paper", "set": {"duration": 0.01}, "grid": {"plant": ["rigid", "soft"]}}
    res = sweep(spec, tmp_path, _InProcess([]), progress=False)
    ok, bad = res.rows
    assert ok["error"] == "" and ok["slip_events"] == 0.0
    assert bad["error"].startswith("ScenarioError: plant: Input should be 'rigid' or 'mujoco'")
    assert pq.read_table(tmp_path / "results.parquet").to_pylist()[1]["slip_events"] is None
    # the default plots, with a failed row: a metric the run has is drawn (its
    # distribution: "plant" is not numeric); those that are NaN in a 0.01 s run are not
    assert [p.name for p in res.paths if p.suffix == ".png"] == ["sweep_slip_events.png"]


def test_run_one_on_mujoco_with_table1_sensing_and_a_refused_softness(tmp_path):
    """The plant and its contact settings are scenario fields; a too-soft one fails its run."""
    base = {"base": "paper", "set": {"duration": 0.02, "plant": "mujoco",
                                    "tactile_sensing": "table1"}, "plot": []}
    spec = {**base, "grid": {"mujoco": [{"impratio": 10.0}, {"time_constant": 0.02}]}}
    res = sweep(spec, tmp_path, _InProcess([]), progress=False)
    ok, soft = res.rows
    assert ok["error"] == "" and ok["mujoco"] == '{"impratio": 10.0}'
    assert ok["slip_events"] == 0.0 and ok["mujoco_max_penetration_m"] < 1e-6
    assert "max_abs_estimate_error_after_1s_x_m" in ok  # the pose was estimated every tick
    assert soft["error"].startswith("ScenarioError: mujoco: time_constant = 0.02 s is too soft")
    rigid = run_one({**expand({"base": "paper"})[0][0].scenario, "duration": 0.02}, 0)
    assert "mujoco_max_penetration_m" not in rigid  # the rigid plant has no MuJoCo metrics


def test_cli_runs_a_sweep_and_resumes(tmp_path, capsys):
    f = tmp_path / "spec.json"
    f.write_text(json.dumps({"base": "paper", "set": {"duration": 0.01}, "seeds": [3],
                             "plot": [], "output": str(tmp_path / "out")}))
    assert main(["sweep", str(f), "--workers", "1", "--no-progress"]) == 0
    assert "1 runs (1 run now, 0 reused), 0 failed" in capsys.readouterr().out
    row = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()[0]
    assert row["seed"] == 3 and row["error"] == "" and row["slip_events"] == 0.0
    assert main(["sweep", str(f), "--no-progress"]) == 0
    assert "(0 run now, 1 reused)" in capsys.readouterr().out


def test_experiment_preset_seeded_sweep_true_contacts_in_cones(tmp_path):
    """A small seeded version of the 50-seed sweep of the experiment preset (the paper's
    causes): estimated and true errors reported, the true contacts in their cones."""
    spec = {"base": "experiment", "set": {"duration": 1.02}, "seeds": [0, 1], "plot": []}
    res = sweep(spec, tmp_path, _InProcess([]), progress=False)
    for r in res.rows:
        assert r["error"] == "" and r["slip_events"] == 0.0 and r["separation_events"] == 0.0
        assert r["max_friction_angle_rad"] < math.atan(0.5)
        # the estimate (encoders, backlash, noisy tactile readings) is not the truth...
        assert r["max_abs_estimate_error_after_1s_y_m"] > 1e-4
        # ...and the tracking error as the controller saw it is the reported figure
        assert r["max_abs_estimated_tracking_error_after_1s_x_m"] < 0.01
        assert r["max_abs_estimated_tracking_error_after_1s_y_m"] < 0.016
