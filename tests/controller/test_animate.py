"""The animation (controller/animate.py): what is drawn is where the physics puts it.

The paper scenario's animation has the frame count and duration its options give, and
the ball found again in the written frames (by its colour, converted back to metres)
sits at x_O = 0 at t = 0 and x_O = 0.4 m at t = 2 s (Eq. (35), A = 0.2 m, T_m = 4 s).
The arms drawn from the inverse kinematics touch the ball with their palms (contact
constraint of Section 2.3) and agree with the simulator's joint angles; a force outside
its friction cone (Eq. (16)) turns its cone red.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

import planner
from controller.animate import (
    BALL_COLOUR,
    AnimationError,
    Drawing,
    animate_plan,
    animate_run,
    documented_columns,
    frame_times,
    load_run,
    margin_colour,
    scene_from_plan,
    scene_from_run,
)
from controller.arms import points_numeric
from planner.cli import main as cli

ROOT = Path(__file__).resolve().parents[2]
BALL_RGB = np.array([int(BALL_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])


@pytest.fixture(scope="module")
def paper_plan():
    return planner.plan(json.loads((ROOT / "examples" / "paper.json").read_text()))


@pytest.fixture(scope="module")
def paper_scene(paper_plan):
    return scene_from_plan(paper_plan)


def ball_in_image(img: np.ndarray, drawing: Drawing) -> tuple[np.ndarray, float]:
    """Centre [m] and radius [m] of the ball found by its face colour in a rendered frame.

    The largest patch of the ball's colour is its face; a circle is fitted (algebraic least
    squares) to the left and right ends of its pixel rows in its upper quarter, above the
    contacts, cones, arrows and rotation mark.
    """
    from scipy import ndimage

    mask = np.all(np.abs(img[..., :3].astype(int) - BALL_RGB) <= 12, axis=-1)
    labels, n = ndimage.label(mask)
    assert n > 0, "ball colour not found in the frame"
    sizes = ndimage.sum(mask, labels, range(1, n + 1))
    mask = labels == 1 + int(np.argmax(sizes))  # the ball's face: the largest patch of its colour
    rows = np.nonzero(mask.any(axis=1))[0]
    assert len(rows) > 20, "ball colour not found in the frame"
    top, bottom = rows.min(), rows.max()
    pts = []
    for r in range(top + 2, top + int(0.25 * (bottom - top))):
        cols = np.nonzero(mask[r])[0]
        pts += [(cols.min(), r + 0.5), (cols.max() + 1.0, r + 0.5)]
    world = drawing.pixel_to_data(np.array(pts))
    x, y = world[:, 0], world[:, 1]
    A = np.column_stack([x, y, np.ones_like(x)])
    D, E, F = np.linalg.lstsq(A, -(x**2 + y**2), rcond=None)[0]
    centre = np.array([-D / 2, -E / 2])
    return centre, float(np.sqrt(centre @ centre - F))


def test_frame_times_count_and_span():
    assert len(frame_times(0.0, 8.0, 25.0, 1.0)) == 201
    assert len(frame_times(0.0, 8.0, 5.0, 2.0)) == 21
    assert frame_times(0.0, 8.0, 5.0, 2.0)[5] == pytest.approx(2.0)
    with pytest.raises(AnimationError, match="fps and speed"):
        frame_times(0.0, 1.0, 0.0, 1.0)


def test_paper_gif_frames_duration_and_ball_position(paper_plan, paper_scene, tmp_path):
    """9 frames at 1 fps (9 s); frames 0 and 2 show the ball at (0, 0.3) and (0.4, 0.3) m."""
    out = tmp_path / "paper.gif"
    info = animate_plan(paper_plan, out, fps=1.0, speed=1.0, dpi=80, progress=False)
    assert (info.frames, info.duration) == (9, 9.0)
    np.testing.assert_allclose(info.times, np.arange(9.0))
    gif = Image.open(out)
    assert gif.n_frames == 9
    durations = []
    for k in range(gif.n_frames):
        gif.seek(k)
        durations.append(gif.info["duration"])
    assert sum(durations) == 9000
    drawing = Drawing(paper_scene, dpi=80)  # same geometry as the writer's figure
    expected = {0: (0.0, 0.3), 2: (0.4, 0.3)}  # Eq. (35): x = 0.2 (1 - cos(pi t / 2))
    for k, xy in expected.items():
        gif.seek(k)
        img = np.asarray(gif.convert("RGBA"))
        assert img.shape[:2] == (round(6.4 * 80), round(8.0 * 80))
        centre, radius = ball_in_image(img, drawing)
        np.testing.assert_allclose(centre, xy, atol=2.5e-3)  # 1 px = 1.6 mm here
        assert radius == pytest.approx(0.11, abs=4e-3)
        # and the artist itself, exactly
        drawing.show(info.times[k])
        np.testing.assert_allclose(drawing.ball.center, xy, atol=1e-12)


def test_mp4_frame_count_and_duration(paper_plan, tmp_path):
    out = tmp_path / "clip.mp4"
    info = animate_plan(paper_plan, out, fps=10.0, speed=2.0, start=1.0, end=1.5, dpi=60,
                        progress=False)
    assert info.frames == 3 and info.duration == pytest.approx(0.3)
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 3 and secs == pytest.approx(0.3, abs=0.01)
    # H.264 in yuv420p needs even frame sizes: dpi 83 gives 664 x 531 pixels
    with pytest.raises(AnimationError, match="664x531 pixel frames; an MP4"):
        animate_plan(paper_plan, tmp_path / "odd.mp4", fps=10.0, end=0.1, dpi=83,
                     progress=False)
    assert not (tmp_path / "odd.mp4").exists()


def test_palms_touch_the_ball_at_the_planned_orientation(paper_scene, paper_plan):
    """Contact constraint C_n,i = n_i.(r_O - E_i) - R = 0 and phi_i = sum of theta_i."""
    s = paper_scene
    for k in range(0, len(s.t), 400):
        for th, arm, phi in ((s.theta1[k], s.arm1, paper_plan.phi1[k]),
                             (s.theta2[k], s.arm2, paper_plan.phi2[k])):
            assert float(np.sum(th)) == pytest.approx(phi, abs=1e-12)
            E = points_numeric(th, arm)[3]
            n = np.array([math.cos(phi), math.sin(phi)])
            assert float(n @ (s.pose[k, :2] - E)) == pytest.approx(s.radius, abs=1e-12)


def test_plan_joint_angles_are_used_when_present():
    """A plan that carries theta1/theta2 (N x 3 rad) is drawn from them, not re-solved."""
    from planner.models import dump_plan_json

    request = json.loads((ROOT / "examples" / "paper.json").read_text())
    request["trajectory"]["rate"] = 10.0  # the paper's path, 81 samples: a small document
    doc = json.loads(dump_plan_json(planner.plan(request)))
    n = len(doc["t"])
    doc["theta1"] = np.tile([2.0, -1.0, -0.8], (n, 1)).tolist()
    doc["theta2"] = np.tile([1.5, 1.0, 0.6], (n, 1)).tolist()
    s = scene_from_plan(doc)
    np.testing.assert_array_equal(s.theta1[7], [2.0, -1.0, -0.8])
    d = Drawing(s, dpi=40)
    d.show(1.0)
    np.testing.assert_allclose(np.column_stack(d.links[1].get_data())[3],
                               points_numeric([1.5, 1.0, 0.6], s.arm2)[3])


def test_force_outside_its_cone_turns_the_cone_red(paper_scene):
    cone = math.atan(paper_scene.mu)
    assert cone == pytest.approx(math.atan(0.5), abs=1e-12)
    bad = replace(paper_scene, friction_angle1=paper_scene.friction_angle1.copy())
    bad.friction_angle1[100] = cone + 0.01
    d = Drawing(bad, dpi=40)
    d.show(float(bad.t[100]))
    assert d.cones[0].get_facecolor()[:3] == pytest.approx(margin_colour(-0.01, cone)[:3])
    assert d.cones[0].get_facecolor()[:3] == pytest.approx((0.85, 0.0, 0.0))
    assert d.cones[1].get_facecolor()[0] < 0.5  # contact 2 still centred: green
    assert "-0.6 deg" in d.stamp.get_text()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from controller.simulate import preset, run, write_outputs

    out = tmp_path_factory.mktemp("run")
    write_outputs(run(replace(preset("paper"), duration=0.3), progress=False), out,
                  figures=False)  # the figures are tests/controller/test_figures.py's
    return out


def test_run_scene_matches_the_simulated_state(short_run):
    cols, _ = load_run(short_run)
    s = scene_from_run(short_run)
    assert s.radius == pytest.approx(0.11, abs=1e-9)  # from the arms' kinematics
    assert s.mu == pytest.approx(0.5, abs=1e-12)
    # the simulator's joint angles agree with the inverse kinematics on its branches
    from controller.animate import joint_angles_by_ik

    th1, th2 = joint_angles_by_ik(s.pose, cols["phi1"], cols["phi2"])
    np.testing.assert_allclose(th1, s.theta1, atol=1e-7)
    np.testing.assert_allclose(th2, s.theta2, atol=1e-7)
    # ghosts: the planned contacts, P_i = r_O^d - R n(phi_i^d)
    plan = planner.plan(json.loads((ROOT / "examples" / "paper.json").read_text()))
    np.testing.assert_allclose(s.ghost_contact1[:5], plan.array("contact1")[:5], atol=1e-9)
    np.testing.assert_allclose(s.ghost_contact2[:5], plan.array("contact2")[:5], atol=1e-9)
    d = Drawing(s, dpi=40)
    d.show(0.2)
    np.testing.assert_allclose(d.ball.center, s.pose[d.k, :2])
    assert d.ghost_ball.center == pytest.approx(tuple(s.ghost_pose[d.k, :2]))


def test_blitted_frames_are_full_draws_pixel_for_pixel(short_run):
    """render() draws the still parts once and the moving artists per frame: each frame is
    the full draw of the figure at its time (the run's scene has the planned ghosts too)."""
    d = Drawing(scene_from_run(short_run), dpi=40)
    times = [0.0, 0.3]
    blitted = [f.copy() for f in d.frames(times)]
    assert not np.array_equal(blitted[0], blitted[-1])  # the frames do move
    for t, frame in zip(times, blitted):
        np.testing.assert_array_equal(frame, d.rgba(t))


def test_animate_cli_on_a_run_and_on_errors(short_run, tmp_path, capsys):
    out = tmp_path / "run.gif"
    assert cli(["animate", str(short_run), "-o", str(out), "--fps", "10", "--no-progress"]) == 0
    assert Image.open(out).n_frames == 4  # t = 0, 0.1, 0.2, 0.3 s: the log includes t = 0.3 s
    assert "4 frames at 10 fps" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    for argv, words in (([str(bad)], "JSON object"),
                        ([str(tmp_path / "missing.json")], "no such file"),
                        ([str(tmp_path)], "no trajectory.npz"),
                        ([str(short_run), "--fps", "0"], "fps and speed"),
                        ([str(ROOT / "examples" / "paper.json"), "--start", "3", "--end", "2"],
                         "after end")):
        assert cli(["animate", *argv, "-o", str(tmp_path / "x.gif"), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err
    assert cli(["animate", str(short_run), "-o", str(tmp_path / "x.avi")]) == 2
    assert ".mp4 or .gif" in capsys.readouterr().err


def test_animate_run_api(short_run, tmp_path):
    info = animate_run(short_run, tmp_path / "r.gif", fps=20, speed=1.0, end=0.1, dpi=40,
                       progress=False)
    assert info.frames == 3 and info.times[-1] == pytest.approx(0.1)


def test_columns_of_a_run_pass_through_and_the_log_maps_once(short_run):
    """trajectory.npz carries the documented columns; a Result.traj maps through output.columns."""
    from controller.output import COLUMNS, columns
    from controller.simulate import preset, run

    cols, _ = load_run(short_run)
    assert set(COLUMNS) <= set(cols)
    res = run(replace(preset("paper"), duration=0.02), progress=False)
    mapped = documented_columns(res.traj)
    for k, v in columns(res.traj).items():
        np.testing.assert_array_equal(mapped[k], v)
    np.testing.assert_array_equal(mapped["theta2_3"], res.traj["q"][:, 5])


def test_simulate_writes_an_animation_of_the_paper_scenario(tmp_path, capsys):
    """`simulate` animates the paper scenario by default (here a short GIF), not others."""
    out = tmp_path / "paper"
    assert cli(["simulate", "--duration", "0.3", "--animation", "run.gif", "--animation-fps",
                "10", "--no-figures", "--no-progress", "-o", str(out)]) == 0
    assert "animation run.gif" in capsys.readouterr().out
    assert Image.open(out / "run.gif").n_frames == 4  # t = 0, 0.1, 0.2, 0.3 s
    f = tmp_path / "mine.json"
    f.write_text(json.dumps({"base": "paper", "duration": 0.02}))
    assert cli(["simulate", "--scenario", str(f), "--no-figures", "--no-progress", "-o",
                str(tmp_path / "mine")]) == 0
    assert not list((tmp_path / "mine").glob("animation*"))
    assert cli(["simulate", "--duration", "0.02", "--animation", "run.avi", "-o",
                str(tmp_path / "bad")]) == 2
    assert capsys.readouterr().err.strip() == ("rolling-contacts simulate: error: animation: "
                                               "'run.avi': the name must end in .mp4 or .gif")
