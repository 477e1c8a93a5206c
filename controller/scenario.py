"""Simulation scenarios: one validated schema for files, the CLI and Python.

A scenario is the plan request (:class:`planner.models.PlanRequest`, validated
by the planner itself) plus the simulation fields below. Files are JSON
objects with an optional ``base`` (``"paper"`` or ``"experiment"``), whose
fields they override; ``request`` replaces the base's request as a whole.
CLI flags carry the same names (``--feedforward-phi`` for ``feedforward_phi``).

Any bad field raises :class:`controller.errors.ScenarioError` naming the field
(``request.object.shape.radius: ...``, ``duration: ...``), with the planner's
wording.

Scenarios (Section 5 of Paljug, Yun, Kumar 1992)
------------------------------------------------
``paper`` (Section 5.1): the request of ``examples/paper.json`` (Eq. (35),
T_m = 4 s, y_O = 0.3 m, f_cc^d = 10 N), 8 s, the same parameters in plant and
controller. It starts at rest at the planned initial configuration with the
contacts at the palm centres and the torques that hold the arms and the ball
with a squeeze ``initial_squeeze`` [N] below f_cc^d (see
:data:`DEFAULT_PAPER_SQUEEZE`), so that f_cc rises as the first-order system of
Figure 9(a). ``initial_offset`` (3,) [m, m, rad] displaces the object's start.

``experiment`` (Sections 5.2-5.3): f_cc^d = 12 N and the causes the paper
states for the experiment's errors. Table 1 was measured, so the model error is
small (2-5 %); the object pose is estimated every tick from the encoders and the
palms' tactile sensors (Table 1's gain, offset and 12-bit quantisation, with
1 mm of noise: "very noisy"); robot 1's wrist force sensor (0.2 N noise) closes
the force loop; Coulomb joint friction (Table 1) compensated with a 10-20 %
error; DAC torque quantisation (Table 1); and a gear backlash of 2 mrad per
joint between motor-side encoders and links. Everything random is drawn from
``seed``.

``experiment-model-error``: the earlier experiment preset, the same f_cc^d and
sensors, but model parameter errors (object mass and link masses, centres of mass
and inertias off by a fraction drawn in [10 %, 20 %] with random sign),
Coulomb joint friction and DAC torque quantisation from Table 1 (compensated by
the controller with its own friction estimate, off by the same kind of
fraction), noisy tactile contact locations (which the object pose is estimated
from) and a noisy force sensor on robot 1 only (the force loop uses its
e12'F_1), the pose perturbed by the tactile noise directly.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, ValidationError
from pydantic.dataclasses import dataclass

from controller.errors import ScenarioError, field_path
from controller.mjcf import INTEGRATORS, SLIP_SPEED, ContactSettings, MjcfError
from planner.errors import ProblemError
from planner.models import CircleShape, PlanRequest, as_request
from planner.paper import paper_request
from planner.shapes import shape_from_model

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER_REQUEST: dict[str, Any] = paper_request()  # examples/paper.json, Section 5.1

#: Initial squeeze f_cc(0) of the paper scenario, as a fraction of the ball's weight W.
#: At the plan's initial palm angles (which already lean for the start's x
#: acceleration, 0.49 m/s^2) a static f_cc = W/2 = 2.11 N puts the contact forces
#: 32.7 deg (contact 1) and 30.6 deg (contact 2) off their normals, outside the
#: 26.6 deg cone of mu = 0.5: both contacts slip from t = 0. The smallest squeeze
#: that does not slip in the simulated start is 2.62 N = 0.62 W; the default
#: 0.75 W = 3.16 N starts 21.4 deg off the normal, inside the cone with a margin.
DEFAULT_PAPER_SQUEEZE = 0.75

Fraction = Annotated[float, Field(ge=0.0, lt=1.0, allow_inf_nan=False)]
FractionRange = tuple[Fraction, Fraction]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]

#: The plants a scenario can run on: the rigid rolling model of Eqs. (5)-(6) with the
#: constraints of Section 2.3 (:class:`controller.plant.Plant`), or MuJoCo's soft contacts
#: (:class:`controller.mujoco_plant.MujocoPlant`), which impose no rolling constraint.
PLANTS = ("rigid", "mujoco")
#: Tactile sensing per tick (field ``tactile_sensing``): off, exact contact coordinates,
#: or Table 1's quantised sensors (:func:`controller.sensing.table1_sensors`).
TACTILE = ("off", "exact", "table1")


@dataclass(config=ConfigDict(extra="forbid", allow_inf_nan=False))
class MujocoContact:
    """MuJoCo's step and contact settings (:class:`controller.mjcf.ContactSettings`).

    A rolling contact needs a stiff contact: a soft one (MuJoCo's default solref time
    constant, 0.02 s) is refused in one line naming the field.

    Attributes
    ----------
    timestep: MuJoCo's step [s], <= 0.25 ms; the control period must be a multiple of it.
    time_constant: contact solref time constant [s], <= 0.5 ms and >= 2 steps.
    damping_ratio: solref damping ratio [-].
    solimp: MuJoCo's impedance (d_0, d_width, width [m], midpoint, power).
    integrator: Euler, RK4, implicit or implicitfast.
    impratio: frictional to normal impedance ratio [-] (>= 1).
    slip_speed: slip threshold on the contact-point tangential speed [m/s].
    """

    timestep: Positive = ContactSettings.timestep
    time_constant: Positive = ContactSettings.time_constant
    damping_ratio: Positive = ContactSettings.damping_ratio
    solimp: tuple[Finite, Finite, Finite, Finite, Finite] = ContactSettings.solimp
    integrator: Literal[INTEGRATORS] = ContactSettings.integrator  # type: ignore[valid-type]
    impratio: Annotated[float, Field(ge=1.0, allow_inf_nan=False)] = ContactSettings.impratio
    slip_speed: Positive = SLIP_SPEED

    def __post_init__(self):
        try:
            self.settings()
        except MjcfError as exc:
            raise ScenarioError("mujoco", str(exc)) from None

    def settings(self) -> ContactSettings:
        """The validated :class:`ContactSettings` (raises MjcfError when too soft)."""
        return ContactSettings(timestep=self.timestep, time_constant=self.time_constant,
                               damping_ratio=self.damping_ratio, solimp=tuple(self.solimp),
                               integrator=self.integrator, impratio=self.impratio).validate()


@dataclass(config=ConfigDict(extra="forbid", allow_inf_nan=False))
class Scenario:
    """Everything a run needs. Units: SI; fractions are relative errors [-].

    Attributes
    ----------
    name: a label for outputs.
    request: the plan request (a JSON object of :class:`planner.models.PlanRequest`);
        any convex shape the planner takes (circle, ellipse) is simulated.
    duration: simulated time [s]; None: the plan's span.
    control_rate: rate of the digital controller [Hz].
    substeps: RK4 steps of the plant per control period.
    position_pole: closed-loop pole of each position chain, (s - pole)^3 [1/s] (Section 5: -10).
    force_pole: closed-loop pole of the force chain [1/s] (Section 5: -10; 0 opens the loop).
    position_integral: add integral action to the position loop (not in the paper).
    torque_hold: torque held over each period: "midpoint" (tau + u dt / 2) or "state".
    feedforward_phi: feed the planned phi_1, phi_2 rates forward (off in the paper).
    initial_squeeze: f_cc at t = 0 [N]; None: DEFAULT_PAPER_SQUEEZE x the weight.
    initial_offset: start of the object off the plan (x [m], y [m], phi_O [rad]).
    start: "rest": at rest, torques that hold (the paper's start); "on_plan": with the
        plan's initial velocity and the torques of its initial acceleration.
    palm_half_length: half-width of each palm [m]; contact beyond it is an event.
    model_error: range of the controller's parameter errors (fractions, random sign).
    coulomb_friction: joint Coulomb friction in the plant (Table 1).
    friction_compensation: the controller adds its estimate of the joint friction.
    friction_estimate_error: range of the error of that estimate (fractions).
    friction_smoothing: tanh width of the Coulomb model [rad/s].
    quantize_torque: round torques to one DAC count (Table 1 torque constants).
    tactile_noise: standard deviation of the tactile contact-location noise [m].
    force_noise: standard deviation of robot 1's force-sensor noise [N].
    force_from_sensor: the force loop uses robot 1's sensor instead of the model.
    backlash: gear play of each joint [rad]; the motor-side encoders read the joint
        angles off by half of it, on the side the torque pushes.
    plant: "rigid" (the rolling model of Eqs. (5)-(6)) or "mujoco" (MuJoCo's contacts).
    mujoco: MuJoCo's step and contact settings (:class:`MujocoContact`); too soft is refused.
    tactile_sensing: per tick, read both palms' contact coordinates and estimate the
        object pose from the encoders and them (Section 5.2); the model's contact
        constants follow the readings. "off", "exact" or "table1" (Table 1's quantised
        sensors); tactile_noise is then the readings' noise. None: "table1" on MuJoCo,
        "off" on the rigid plant (where tactile_noise perturbs the pose directly).
    seed: seed of every random draw.
    """

    name: str = "paper"
    request: dict = Field(default_factory=lambda: copy.deepcopy(PAPER_REQUEST))
    duration: Annotated[float, Field(gt=0.0, le=1e4)] | None = None
    control_rate: Annotated[float, Field(ge=10.0, le=1e5)] = 1000.0
    substeps: Annotated[int, Field(ge=1, le=100)] = 1
    position_pole: Annotated[float, Field(ge=-1e3, lt=0.0)] = -10.0
    force_pole: Annotated[float, Field(ge=-1e3, le=0.0)] = -10.0
    position_integral: bool = False
    torque_hold: Literal["midpoint", "state"] = "midpoint"
    feedforward_phi: bool = False
    initial_squeeze: Annotated[float, Field(ge=-1e4, le=1e4)] | None = None
    initial_offset: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)
    start: Literal["rest", "on_plan"] = "rest"
    palm_half_length: Annotated[float, Field(gt=0.0, le=10.0)] = 0.075
    model_error: FractionRange = (0.0, 0.0)
    coulomb_friction: bool = False
    friction_compensation: bool = True
    friction_estimate_error: FractionRange = (0.0, 0.0)
    friction_smoothing: Annotated[float, Field(gt=0.0, le=10.0)] = 0.01
    quantize_torque: bool = False
    tactile_noise: Annotated[float, Field(ge=0.0, le=0.1)] = 0.0
    force_noise: Annotated[float, Field(ge=0.0, le=1e3)] = 0.0
    force_from_sensor: bool = False
    backlash: Annotated[float, Field(ge=0.0, le=0.1)] = 0.0
    plant: Literal["rigid", "mujoco"] = "rigid"
    mujoco: MujocoContact = Field(default_factory=MujocoContact)
    tactile_sensing: Literal["off", "exact", "table1"] | None = None
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0

    def __post_init__(self):
        for name in ("model_error", "friction_estimate_error"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ScenarioError(name, f"lower bound {lo} is above upper bound {hi}")
        try:
            req = as_request(PlanRequest, self.request)
        except ProblemError as exc:
            field, message = exc.field, exc.message
            message = message.removeprefix("Value error, ")  # a model-level check ...
            if not field and ": " in message:  # ... names its field in the message
                field, message = message.split(": ", 1)
            raise ScenarioError(f"request.{field}" if field else "request", message) from None
        if not isinstance(req.object.shape, CircleShape):  # any convex shape rolls (issue 10)
            try:
                shape_from_model(req.object.shape).rolling_terms(0.0)
            except ValueError as exc:  # too elongated for the rolling series
                raise ScenarioError("request.object.shape", str(exc)) from None
        object.__setattr__(self, "plan_request", req)
        if self.plant == "mujoco":
            steps = 1.0 / (self.control_rate * self.mujoco.timestep)
            if abs(steps - round(steps)) > 1e-6 * steps:
                raise ScenarioError("control_rate", f"the control period 1/{self.control_rate:g}"
                                    f" s is not a multiple of MuJoCo's timestep "
                                    f"{self.mujoco.timestep:g} s")

    @property
    def tactile(self) -> str:
        """The tactile sensing in effect: ``tactile_sensing``, or the plant's default."""
        if self.tactile_sensing is not None:
            return self.tactile_sensing
        return "table1" if self.plant == "mujoco" else "off"

    def to_dict(self) -> dict:
        """The scenario as a JSON-ready dict (the format of scenario files)."""
        from dataclasses import asdict

        return json.loads(json.dumps(asdict(self)))


FIELDS = tuple(Scenario.__dataclass_fields__)
#: The named scenarios (module docstring).
PRESETS = ("paper", "experiment", "experiment-model-error")


def make_scenario(base: Scenario | None = None, **fields) -> Scenario:
    """A validated scenario: ``base`` (default: a fresh ``paper``) with ``fields`` replaced.

    Raises :class:`ScenarioError` naming the first bad field.
    """
    from dataclasses import asdict

    data = asdict(base) if base is not None else {}
    data.update(fields)
    try:
        return Scenario(**data)
    except ValidationError as exc:
        err = exc.errors()[0]
        inner = (err.get("ctx") or {}).get("error")
        if isinstance(inner, ScenarioError):  # raised by __post_init__
            raise ScenarioError(inner.field, inner.message) from None
        path = field_path(err["loc"])
        if err["type"] == "unexpected_keyword_argument":
            raise ScenarioError(path, f"unknown field; the fields are {', '.join(FIELDS)}") from None
        raise ScenarioError(path, err["msg"]) from None
    except TypeError as exc:  # not a keyword-mapping at all
        raise ScenarioError("", str(exc)) from None


def experiment_request() -> dict:
    """The paper's request with f_cc^d = 12 N (Section 5.2)."""
    r = copy.deepcopy(PAPER_REQUEST)
    r["critical_force"] = 12.0
    return r


def preset(name: str) -> Scenario:
    """``paper``, ``experiment`` or ``experiment-model-error`` (module docstring), or a
    scenario file (see :func:`load`)."""
    if name == "paper":
        f = EXAMPLES / "paper.json"
        req = json.loads(f.read_text()) if f.exists() else PAPER_REQUEST
        return make_scenario(name="paper", request=req)
    if name == "experiment":
        return make_scenario(name="experiment", request=experiment_request(),
                             model_error=(0.02, 0.05), coulomb_friction=True,
                             friction_estimate_error=(0.1, 0.2), quantize_torque=True,
                             tactile_sensing="table1", tactile_noise=1e-3, force_noise=0.2,
                             force_from_sensor=True, backlash=2e-3, substeps=2)
    if name == "experiment-model-error":
        return make_scenario(name="experiment-model-error", request=experiment_request(),
                             model_error=(0.1, 0.2), coulomb_friction=True,
                             friction_estimate_error=(0.1, 0.2), quantize_torque=True,
                             tactile_noise=1e-3, force_noise=0.2, force_from_sensor=True,
                             substeps=2)
    return load(name)


def from_dict(data: Any, default_name: str = "scenario") -> Scenario:
    """A scenario from a JSON object: optional ``base``, then any fields to override."""
    if not isinstance(data, dict):
        raise ScenarioError("", f"a scenario is a JSON object, got {type(data).__name__}")
    data = dict(data)
    base = data.pop("base", "paper")
    if base not in PRESETS:
        raise ScenarioError("base", f"must be one of {', '.join(PRESETS)}, got {base!r}")
    data.setdefault("name", default_name)
    return make_scenario(preset(base), **data)


def load(path: str | Path) -> Scenario:
    """A scenario file (JSON); any problem is one :class:`ScenarioError`."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise ScenarioError("scenario", f"no scenario {str(path)!r}: use paper, experiment, experiment-model-error "
                            "or a JSON file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError("scenario", f"cannot read {str(path)!r}: {exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError("scenario", f"{p.name} is not JSON: {exc}") from None
    return from_dict(data, p.stem)
