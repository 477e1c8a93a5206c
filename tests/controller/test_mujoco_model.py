"""The MJCF generated from a System: Table 1 dynamics in MuJoCo, and the refusal of soft contacts."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from controller.arms import System, inertia_and_bias, points_numeric, unpack
from controller.mjcf import ContactSettings, MjcfError, load_model, mjcf_from_system
from controller.mujoco_plant import MujocoPlant
from controller.plant import Plant
from planner.cli import main


def _perturbed() -> System:
    """Table 1 with every link off by a different factor: perturbed parameters must carry over."""
    s = System()
    return System(arm1=s.arm1.scaled([1.1, 0.9, 1.2], [0.8, 1.15, 1.05], [1.3, 0.7, 1.1]),
                  arm2=s.arm2.scaled([0.95, 1.2, 0.85], [1.1, 0.9, 1.2], [0.9, 1.25, 0.8]))


@pytest.mark.parametrize("system", [System(), _perturbed()], ids=["table1", "perturbed"])
def test_eq5_mass_matrix_and_bias_match_table1_arms(system):
    """MuJoCo's joint-space inertia and bias equal D_i, b_i of Eq. (5) and the ball's (Eq. (6))."""
    plant = MujocoPlant(system, np.zeros(2))
    a1, a2, obj = unpack(system.vector())
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, 9), rng.normal(size=9)
        M, h = plant.mass_matrix(q), plant.bias(q, qd)
        D1, b1 = (np.asarray(x) for x in inertia_and_bias(q[0:3], qd[0:3], a1, obj["g"]))
        D2, b2 = (np.asarray(x) for x in inertia_and_bias(q[3:6], qd[3:6], a2, obj["g"]))
        np.testing.assert_allclose(M[0:3, 0:3], D1, rtol=0, atol=1e-12)  # Eq. (5), arm 1
        np.testing.assert_allclose(M[3:6, 3:6], D2, rtol=0, atol=1e-12)  # Eq. (5), arm 2
        np.testing.assert_allclose(M[6:, 6:], np.diag([obj["m"], obj["m"], obj["I"]]),
                                   rtol=0, atol=1e-12)  # Eq. (6), D_O
        assert np.max(np.abs(M[0:3, 3:])) == 0 and np.max(np.abs(M[3:6, 6:])) == 0
        np.testing.assert_allclose(h[0:3], b1.ravel(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(h[3:6], b2.ravel(), rtol=0, atol=1e-12)
        np.testing.assert_allclose(h[6:], [0, -obj["m"] * obj["g"][1], 0], atol=1e-12)


def test_energy_matches_rigid_plant(system):
    """Kinetic plus gravitational energy of MuJoCo and of the rigid plant at the same state."""
    mj, rigid = MujocoPlant(system, np.zeros(2)), Plant(system, np.zeros(2))
    rng = np.random.default_rng(5)
    for _ in range(3):
        q, qd = rng.uniform(-2, 2, 9), rng.normal(size=9)
        assert mj.energy(q, qd) == pytest.approx(rigid.energy(q, qd), abs=1e-12)


def test_palm_frames_match_arm_kinematics(system):
    """MuJoCo's palm centre sites and normals are E_i and n_i = (cos phi_i, sin phi_i)."""
    plant = MujocoPlant(system, np.zeros(2))
    q = np.random.default_rng(1).uniform(-np.pi, np.pi, 9)
    plant.mass_matrix(q)  # runs mj_forward at q
    for k, arm in enumerate((system.arm1, system.arm2)):
        E, n, t = plant._palm_frame(k)
        th = q[3 * k:3 * k + 3]
        np.testing.assert_allclose(E, points_numeric(th, arm)[3], atol=1e-14)
        np.testing.assert_allclose(n, [np.cos(th.sum()), np.sin(th.sum())], atol=1e-14)
        np.testing.assert_allclose(t, [-np.sin(th.sum()), np.cos(th.sum())], atol=1e-14)


def test_model_carries_contact_settings_and_mu():
    system = System()
    model = load_model(mjcf_from_system(system))
    s = ContactSettings()
    assert model.opt.timestep == s.timestep
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "palm1")
    assert tuple(model.geom_solref[gid]) == s.solref
    assert model.geom_friction[gid][0] == system.ball.mu
    assert model.geom_condim[gid] == 3
    assert model.nu == 6 and model.nq == 9


@pytest.mark.parametrize("kw, words", [
    ({"time_constant": 0.02}, "too soft"),  # MuJoCo's default solref
    ({"time_constant": 1e-3}, "too soft"),
    ({"timestep": 0.002}, "timestep"),  # MuJoCo's default step
    ({"timestep": 2.5e-4, "time_constant": 4e-4}, "below two steps"),
    ({"solimp": (0.5, 0.95, 0.001, 0.5, 2)}, "solimp"),
    ({"cone": "pyramidal"}, "elliptic"),
    ({"integrator": "leapfrog"}, "integrator"),
    ({"impratio": 0.5}, "impratio"),
])
def test_too_soft_settings_are_refused(kw, words):
    with pytest.raises(MjcfError, match=words) as exc:
        ContactSettings(**kw).validate()
    assert "\n" not in str(exc.value)
    with pytest.raises(MjcfError):
        MujocoPlant(System(), np.zeros(2), settings=ContactSettings(**kw))


def test_edited_xml_with_default_solref_is_refused():
    """A model file whose contacts were softened by hand is refused when loaded."""
    xml = mjcf_from_system(System()).replace('solref="0.0005 1.0"', 'solref="0.02 1"')
    mujoco.MjModel.from_xml_string(xml)  # MuJoCo itself accepts it...
    with pytest.raises(MjcfError, match="too soft"):
        load_model(xml)  # ...the plant does not


def test_cli_writes_a_model_that_loads_at_the_grasp(tmp_path, capsys):
    out = tmp_path / "model.xml"
    assert main(["mjcf", "-o", str(out)]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    # the keyframe is the planned grasp: both palms touch the ball, at their centres
    pairs = [{model.geom(int(g)).name for g in c.geom} for c in data.contact[:data.ncon]]
    assert sorted(map(sorted, pairs)) == [["ball", "palm1"], ["ball", "palm2"]]
    assert max(abs(c.dist) for c in data.contact[:data.ncon]) < 1e-12
    assert main(["mjcf", "-o", str(tmp_path / "soft.xml"), "--time-constant", "0.02"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rolling-contacts mjcf: error: time_constant = 0.02 s is too soft")
    assert len(err.splitlines()) == 1 and not (tmp_path / "soft.xml").exists()
