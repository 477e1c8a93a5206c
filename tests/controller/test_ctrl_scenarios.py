"""The scenario schema: every malformed scenario is one line on stderr and exit status 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller.errors import ScenarioError
from controller.scenario import FIELDS, from_dict, make_scenario, preset
from planner.cli import main
from planner.errors import PlannerError

PAPER_TRAJ = {"kind": "sinusoid", "duration": 0.5, "rate": 100.0}

#: (file text, a word the one-line message must contain)
MALFORMED = {
    "not_json": ("{", "not JSON"),
    "array": ("[]", "JSON object"),
    "number": ("3", "JSON object"),
    "unknown_field": ({"durr": 1.0}, "durr"),
    "duration_with_unit": ({"duration": "2 s"}, "duration"),
    "duration_negative": ({"duration": -1.0}, "duration"),
    "duration_zero": ({"duration": 0}, "duration"),
    "duration_nan": ('{"duration": NaN}', "duration"),
    "duration_huge": ({"duration": 1e9}, "duration"),
    "control_rate_zero": ({"control_rate": 0}, "control_rate"),
    "substeps_zero": ({"substeps": 0}, "substeps"),
    "substeps_fraction": ({"substeps": 1.5}, "substeps"),
    "torque_hold_unknown": ({"torque_hold": "hold"}, "torque_hold"),
    "feedforward_not_bool": ({"feedforward_phi": "maybe"}, "feedforward_phi"),
    "offset_too_short": ({"initial_offset": [0.0, 0.0]}, "initial_offset"),
    "offset_not_number": ({"initial_offset": ["a", 0.0, 0.0]}, "initial_offset"),
    "model_error_reversed": ({"model_error": [0.2, 0.1]}, "model_error"),
    "model_error_above_one": ({"model_error": [1.5, 2.0]}, "model_error"),
    "tactile_noise_negative": ({"tactile_noise": -1e-3}, "tactile_noise"),
    "seed_negative": ({"seed": -1}, "seed"),
    "plant_unknown": ({"plant": "bullet"}, "plant"),
    "mujoco_default_softness": ({"plant": "mujoco", "mujoco": {"time_constant": 0.02}},
                                "too soft to hold a rolling contact"),
    "mujoco_unknown_setting": ({"mujoco": {"stiffness": 1e6}}, "mujoco.stiffness"),
    "mujoco_step_not_dividing": ({"plant": "mujoco", "control_rate": 3000}, "control_rate"),
    "tactile_unknown": ({"tactile_sensing": "camera"}, "tactile_sensing"),
    "backlash_negative": ({"backlash": -1e-3}, "backlash"),
    "base_unknown": ({"base": "moon"}, "base"),
    "request_not_object": ({"request": "paper"}, "request"),
    "ellipse_too_elongated": ({"request": {"object": {"shape": {
        "kind": "ellipse", "semi_axes": [0.5, 0.1]}}}}, "request.object.shape"),
    "radius_negative": ({"request": {"object": {"shape": {"kind": "circle", "radius": -0.1}}}},
                        "request.object.shape"),
    "mass_zero": ({"request": {"object": {"mass": 0}}}, "request.object.mass"),
    "friction_negative": ({"request": {"friction_coefficient": -0.5}},
                          "request.friction_coefficient"),
    "critical_force_word": ({"request": {"critical_force": "ten"}}, "request.critical_force"),
    "trajectory_kind": ({"request": {"trajectory": {"kind": "spiral"}}}, "request.trajectory"),
    "too_few_samples": ({"request": {"trajectory": {"kind": "samples", "t": [0, 1, 2],
                                                     "x": [0, 0, 0], "y": [0.3] * 3,
                                                     "phi": [0, 0, 0]}}}, "request.trajectory"),
    "request_unknown_field": ({"request": {"colour": "red"}}, "request.colour"),
    "per_sample_length": ({"request": {"trajectory": PAPER_TRAJ,
                                       "critical_force": [10.0] * 7}},
                          "request.critical_force"),
    "elbow_zero": ({"request": {"robots": {"arm1": {"elbow": 0}}}}, "request.robots.arm1"),
    "out_of_reach": ({"request": {"trajectory": {**PAPER_TRAJ, "y": 0.6}}}, "unreachable"),
    "link_hits_ball": ({"request": {"trajectory": {**PAPER_TRAJ, "y": 0.1}}}, "collision"),
}


def _write(tmp_path: Path, name: str, body) -> Path:
    f = tmp_path / f"{name}.json"
    f.write_text(body if isinstance(body, str) else json.dumps(body))
    return f


@pytest.mark.parametrize("name", list(MALFORMED))
def test_malformed_scenario_is_one_line_and_exit_2(tmp_path, capsys, name):
    body, word = MALFORMED[name]
    f = _write(tmp_path, name, body)
    code = main(["simulate", "--scenario", str(f), "--no-progress", "-o", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("rolling-contacts simulate: error:")
    assert word in lines[0], lines[0]
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_there_are_at_least_thirty_malformed_cases():
    assert len(MALFORMED) >= 30


def test_missing_scenario_file_and_bad_flag_value(tmp_path, capsys):
    code = main(["simulate", "--scenario", str(tmp_path / "nope.json"), "-o", str(tmp_path)])
    assert code == 2 and "no scenario" in capsys.readouterr().err
    code = main(["simulate", "--duration", "-1", "--no-progress", "-o", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "duration" in err


def test_console_script_answers_a_bad_file_with_one_line(tmp_path):
    """The installed command, in its own process: no traceback, exit 2."""
    f = _write(tmp_path, "bad", {"request": {"object": {"shape": {"kind": "ellipse",
                                                                  "semi_axes": [0.5, 0.1]}}}})
    exe = Path(sys.executable).with_name("rolling-contacts")
    p = subprocess.run([str(exe), "simulate", "--scenario", str(f), "-o", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "request.object.shape" in p.stderr


def test_scenario_errors_are_planner_errors_with_the_field():
    with pytest.raises(ScenarioError) as exc:
        make_scenario(preset("paper"), control_rate="fast")
    assert isinstance(exc.value, PlannerError) and exc.value.field == "control_rate"


def test_every_field_is_documented_in_the_docstring_and_the_help():
    from controller.cli import _field_help

    text = _field_help()
    for name in FIELDS:
        assert f"  {name} " in text, name


def test_file_fields_override_the_base(tmp_path):
    sc = from_dict({"base": "experiment", "duration": 0.3, "seed": 4})
    assert sc.duration == 0.3 and sc.seed == 4 and sc.force_from_sensor
    assert sc.plan_request.critical_force == 12.0  # the experiment's request is kept


def test_experiment_presets_the_papers_causes_and_keeps_the_model_error_one():
    """Sections 5.2-5.3: small model error, tactile pose estimate, force sensor, friction,
    DAC, backlash; the earlier preset lives on as experiment-model-error."""
    new, old = preset("experiment"), preset("experiment-model-error")
    assert new.model_error == (0.02, 0.05) and old.model_error == (0.1, 0.2)
    assert new.tactile == "table1" and new.tactile_noise == 1e-3 and new.backlash == 2e-3
    assert new.force_from_sensor and new.coulomb_friction and new.quantize_torque
    assert old.tactile == "off" and old.backlash == 0.0
    assert from_dict({"base": "experiment-model-error"}).model_error == (0.1, 0.2)
