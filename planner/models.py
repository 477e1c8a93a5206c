"""Request and response models shared by the Python API, the CLI and the HTTP service.

One schema for all three entry points, so they cannot drift. Every number is
SI: metres [m], kilograms [kg], seconds [s], newtons [N], radians [rad].

Conventions (Paljug, Yun, Kumar 1992, Section 2.3 and Figure 2): world frame x
right, y up, gravity (0, -9.81) m/s^2. Robot 1's base at (0, 0), robot 2's at
(0.4, 0). Palm i is flat, at the distal end of link 3 and perpendicular to it,
so its orientation phi_i is also the direction of its outward normal; while
contact holds, the object's inward normal at contact i is
n_i = (cos phi_i, sin phi_i).
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    WithJsonSchema,
    model_validator,
)

from planner.status import STATUS_DTYPE, SampleStatus, Status

if TYPE_CHECKING:
    from planner.arms import ArmParams

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Vec2 = Annotated[list[Finite], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]

# Request inputs carry physical ranges, so that no finite input overflows the arithmetic
# (the answer must never hold inf or NaN): lengths within 1 km, masses within 1e6 kg,
# forces within 1e7 N, times between 1 us and 1e6 s.


def _range(lo: float | None = None, hi: float | None = None, *, gt: float | None = None) -> Any:
    """Bound a finite float to [lo, hi] (and above ``gt``): ``Annotated[float, _range(...)]``."""
    return Field(ge=lo, le=hi, gt=gt, allow_inf_nan=False)


Length = Annotated[float, _range(-1e3, 1e3)]
Angle = Annotated[float, _range(-1e3, 1e3)]
Mass = Annotated[float, _range(hi=1e6, gt=0.0)]
InertiaValue = Annotated[float, _range(hi=1e6, gt=0.0)]
ForceMagnitude = Annotated[float, _range(hi=1e7, gt=0.0)]
ForceComponent = Annotated[float, _range(-1e7, 1e7)]
Moment = Annotated[float, _range(-1e6, 1e6)]
Accel = Annotated[float, _range(-1e3, 1e3)]
Friction = Annotated[float, _range(hi=1e2, gt=0.0)]
LengthVec = Annotated[list[Length], Field(min_length=2, max_length=3)]
ForceVec = Annotated[list[ForceComponent], Field(min_length=2, max_length=3)]
Wrench = Annotated[list[Annotated[float, _range(-1e7, 1e7)]], Field(min_length=3, max_length=3)]
Gravity = Annotated[list[Accel], Field(min_length=2, max_length=2)]


# A per-sample column is a numpy array in Python, read from and written as JSON lists.
# ``width`` is the row length (2 or 3 for vectors; None for one number per sample);
# ``dtype`` is float (finite values only) or bool.
def _column_check(width: int | None, dtype: type = float) -> BeforeValidator:
    """Check a column's shape (and finiteness, for floats) as it is read into a numpy array."""

    def validate(value: Any) -> np.ndarray:
        arr: np.ndarray = np.asarray(value, dtype=dtype)
        if width is None and arr.ndim != 1:
            raise ValueError("must be a list of numbers")
        if width is not None and (arr.ndim != 2 or arr.shape[1] != width):
            raise ValueError(f"must be a list of [{', '.join(['x'] * width)}] rows")
        if dtype is float and not np.all(np.isfinite(arr)):
            raise ValueError("must be finite")
        return arr

    return BeforeValidator(validate)


def _column_schema(width: int | None, dtype: type = float) -> WithJsonSchema:
    """Describe a column in JSON Schema: an array of numbers (or booleans, or rows of them)."""
    item: dict[str, Any] = {"type": "boolean"} if dtype is bool else {"type": "number"}
    if width is not None:
        item = {"type": "array", "items": item, "minItems": width, "maxItems": width}
    return WithJsonSchema({"type": "array", "items": item})


_AS_LISTS = PlainSerializer(lambda a: a.tolist(), return_type=list)

Column = Annotated[np.ndarray, _column_check(None), _AS_LISTS, _column_schema(None)]
Column2 = Annotated[np.ndarray, _column_check(2), _AS_LISTS, _column_schema(2)]
Column3 = Annotated[np.ndarray, _column_check(3), _AS_LISTS, _column_schema(3)]
BoolColumn = Annotated[np.ndarray, _column_check(None, bool), _AS_LISTS, _column_schema(None, bool)]

DEFAULT_RADIUS = 0.11
DEFAULT_MASS = 0.43
DEFAULT_FRICTION = 0.5
MIN_SAMPLES = 6  # a quintic interpolant needs six points
MAX_SAMPLES = 10_000_000  # a hard ceiling; the service sets a lower, configurable one
MIN_LENGTH = 1e-6  # [m] smallest accepted object dimension (below it the geometry degenerates)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, arbitrary_types_allowed=True)


# --------------------------------------------------------------------------- object


class CircleShape(_Model):
    """A disc (the planar section of the paper's ball)."""

    kind: Literal["circle"] = "circle"
    radius: Annotated[float, Field(ge=MIN_LENGTH, le=1e3, allow_inf_nan=False)] = Field(
        DEFAULT_RADIUS, description="Radius R [m], 1e-6 to 1e3."
    )


class EllipseShape(_Model):
    """An ellipse with semi-axes along the object's body x and y axes."""

    kind: Literal["ellipse"] = "ellipse"
    semi_axes: tuple[
        Annotated[float, Field(ge=MIN_LENGTH, le=1e3, allow_inf_nan=False)],
        Annotated[float, Field(ge=MIN_LENGTH, le=1e3, allow_inf_nan=False)],
    ] = Field(..., description="Semi-axes (a, b) along the body x and y axes [m], 1e-6 to 1e3.")

    @model_validator(mode="after")
    def _aspect(self) -> EllipseShape:
        a, b = self.semi_axes
        if max(a, b) / min(a, b) > 1e3:
            raise ValueError("semi_axes: aspect ratio above 1000 is not supported")
        return self


Shape = Annotated[CircleShape | EllipseShape, Field(discriminator="kind")]


class ObjectModel(_Model):
    """The manipulated object: shape, mass and inertia."""

    shape: Shape = Field(default_factory=CircleShape, description="Boundary of the object.")
    mass: Mass = Field(DEFAULT_MASS, description="Mass m_O [kg], up to 1e6.")
    inertia: InertiaValue | None = Field(
        None,
        description=(
            "Moment of inertia about the centre of mass, normal to the plane [kg m^2]. "
            "Default: thin spherical shell (2/3) m R^2 for a circle (a soccer ball), "
            "uniform elliptical lamina m (a^2 + b^2) / 4 for an ellipse."
        ),
    )

    def inertia_value(self) -> float:
        """Inertia [kg m^2], with the documented default when none was given."""
        if self.inertia is not None:
            return float(self.inertia)
        if isinstance(self.shape, CircleShape):
            return 2.0 / 3.0 * self.mass * self.shape.radius**2
        a, b = self.shape.semi_axes
        return self.mass * (a * a + b * b) / 4.0


# --------------------------------------------------------------------------- trajectory


class SinusoidTrajectory(_Model):
    """Eq. (35): x_O(t) = x_init + A [sin(2 pi t / T_m - pi / 2) + 1], y_O and phi_O constant."""

    kind: Literal["sinusoid"] = "sinusoid"
    x_init: Length = Field(0.0, description="x_O,init, start of the oscillation [m].")
    y: Length = Field(0.3, description="Constant y_O [m].")
    phi: Angle = Field(0.0, description="Constant object orientation phi_O [rad].")
    amplitude: Length = Field(0.2, description="Amplitude A of Eq. (35) [m]; the travel is 2A.")
    period: Annotated[float, _range(1e-3, 1e6)] = Field(
        4.0, description="Period T_m [s], 1e-3 to 1e6.")
    duration: Annotated[float, _range(hi=1e6, gt=0.0)] = Field(
        8.0, description="Duration of the plan [s].")
    rate: Annotated[float, _range(hi=1e6, gt=0.0)] = Field(
        1000.0, description="Sample rate [Hz], up to 1e6.")

    @model_validator(mode="after")
    def _count(self) -> SinusoidTrajectory:
        n = self.duration * self.rate
        if not np.isfinite(n) or n + 1 > MAX_SAMPLES:
            raise ValueError(f"duration: duration x rate gives more than {MAX_SAMPLES} samples")
        if round(n) + 1 < 2:
            raise ValueError("duration: duration x rate must give at least two samples")
        return self

    def sample_count(self) -> int:
        """Return the number of samples, round(duration x rate) + 1, both ends included."""
        return round(self.duration * self.rate) + 1


class SampledTrajectory(_Model):
    """Explicit samples of the object pose.

    The planner differentiates them through a quintic interpolating B-spline
    (``scipy.interpolate.make_interp_spline``, k = 5), which passes through every
    sample and has continuous derivatives up to the fourth, as the planner needs
    the snap of the trajectory for phi_ddot. ``end_condition`` sets the two
    extra conditions at each end: ``not-a-knot`` (scipy's default, imposes
    nothing physical), ``natural`` (third and fourth derivatives zero) or
    ``at-rest`` (velocity and acceleration zero).
    """

    kind: Literal["samples"] = "samples"
    t: list[Annotated[float, _range(-1e6, 1e6)]] = Field(
        ..., description="Sample times, strictly increasing, at least 1 us apart [s]."
    )
    x: list[Length] = Field(..., description="x_O at each sample [m].")
    y: list[Length] = Field(..., description="y_O at each sample [m].")
    phi: list[Angle] = Field(..., description="phi_O at each sample [rad].")
    end_condition: Literal["not-a-knot", "natural", "at-rest"] = Field(
        "not-a-knot", description="Boundary condition of the quintic interpolant at both ends."
    )

    @model_validator(mode="after")
    def _check(self) -> SampledTrajectory:
        n = len(self.t)
        if n < MIN_SAMPLES:
            raise ValueError(f"t: needs at least {MIN_SAMPLES} samples, got {n}")
        for name in ("x", "y", "phi"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name}: has {len(getattr(self, name))} samples, t has {n}")
        dt = np.diff(np.asarray(self.t))
        if np.any(dt <= 0):
            i = int(np.argmax(dt <= 0))
            raise ValueError(f"t: must be strictly increasing (t[{i + 1}] <= t[{i}])")
        if np.any(dt < 1e-6):
            i = int(np.argmax(dt < 1e-6))
            raise ValueError(f"t: samples {i} and {i + 1} are closer than 1 us")
        if n > MAX_SAMPLES:
            raise ValueError(f"t: more than {MAX_SAMPLES} samples")
        return self

    def sample_count(self) -> int:
        """Return the number of samples, len(t)."""
        return len(self.t)


Trajectory = Annotated[SinusoidTrajectory | SampledTrajectory, Field(discriminator="kind")]


# --------------------------------------------------------------------------- backends


class BackendOptions(_Model):
    """Options passed to the solver backend. Unset fields take the backend's defaults."""

    tolerance: Annotated[float, _range(1e-14, 1e-2)] | None = Field(
        None,
        description="Absolute and relative tolerance for iterative solvers [-], 1e-14 to "
        "1e-2; default 1e-9.",
    )
    time_limit_s: Annotated[float, _range(hi=1e5, gt=0.0)] | None = Field(
        None, description="Time limit per solve [s]."
    )
    max_iterations: Annotated[int, Field(gt=0, le=10_000_000)] | None = Field(
        None, description="Iteration limit per solve, up to 1e7."
    )
    cone_facets: Annotated[int, Field(ge=3, le=64)] = Field(
        8,
        description=(
            "Facets k of the inscribed friction pyramid used for 3D cones on QP-only "
            "backends; it shrinks the friction coefficient by cos(pi / k) in the worst direction."
        ),
    )
    warm_start: bool = Field(True, description="Warm-start each solve from the previous sample.")


# --------------------------------------------------------------------------- arms

_LinkValue = Annotated[float, _range(hi=1e3, gt=0.0)]
_NonNegValue = Annotated[float, _range(0.0, 1e6)]
_LinkVec = tuple[_LinkValue, _LinkValue, _LinkValue]
_NonNegVec = tuple[_NonNegValue, _NonNegValue, _NonNegValue]
_JointRange = tuple[Angle, Angle]


def _arm_defaults(k: int) -> dict:
    from planner.arms import DEFAULT_ELBOWS, robot1, robot2

    a = (robot1, robot2)[k]()
    return {"base": list(a.base), "lengths": a.lengths, "masses": a.masses, "com": a.com,
            "inertia": a.inertia, "torque_constant": a.torque_constant,
            "friction_constant": a.friction_constant, "elbow": DEFAULT_ELBOWS[k]}


class ArmModel(_Model):
    """One planar 3-R arm with a flat palm (Appendix B, Table 1; Figure 2)."""

    base: Vec2 = Field(..., description="Position of joint 1 in the world [m].")
    lengths: _LinkVec = Field(..., description="Link lengths l_1, l_2, l_3 [m].")
    masses: _LinkVec = Field(..., description="Link masses [kg].")
    com: _NonNegVec = Field(
        ..., description="Distance of each link's centre of mass from its proximal joint [m].")
    inertia: _NonNegVec = Field(
        ..., description="Link inertia about its centre of mass, normal to the plane [kg m^2].")
    torque_constant: tuple[float, float, float] = Field(
        (1.0, 1.0, 1.0), description="DAC units per N m (simulator's quantisation only) [1/(N m)].")
    friction_constant: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="Coulomb friction in DAC units (simulator's experiment only).")
    elbow: Literal[-1, 1] = Field(..., description="Elbow branch: the sign of theta_2.")
    joint_limits: list[_JointRange] | None = Field(
        None, min_length=3, max_length=3,
        description="[lower, upper] of each joint angle theta_j [rad], relative joint angles.")
    torque_limits: _NonNegVec | None = Field(
        None, description="Largest |tau_j| of each joint [N m].")

    @model_validator(mode="after")
    def _limits(self) -> ArmModel:
        for j, (lo, hi) in enumerate(self.joint_limits or []):
            if lo >= hi:
                raise ValueError(f"joint_limits.{j}: lower {lo} is not below upper {hi}")
        if any(abs(k) < 1e-12 for k in self.torque_constant):
            raise ValueError("torque_constant: must not be zero")
        return self

    def params(self) -> ArmParams:
        """Return the arm as :class:`planner.arms.ArmParams` (Table 1's parameters)."""
        from planner.arms import ArmParams

        # the tuple fields are tuples already (validated); ``base`` is a list of two
        return ArmParams(base=(self.base[0], self.base[1]), lengths=self.lengths,
                         masses=self.masses, com=self.com, inertia=self.inertia,
                         torque_constant=self.torque_constant,
                         friction_constant=self.friction_constant)


class RobotsModel(_Model):
    """The two arms holding the object; default: the paper's PUMA 250s of Table 1."""

    arm1: ArmModel = Field(default_factory=lambda: ArmModel(**_arm_defaults(0)),
                           description="Robot 1 (palm 1, contact 1); default base (0, 0).")
    arm2: ArmModel = Field(default_factory=lambda: ArmModel(**_arm_defaults(1)),
                           description="Robot 2 (palm 2, contact 2); default base (0.4, 0).")


class Objective(_Model):
    """What the allocation optimises among the balanced forces in the cones (planner.objectives)."""

    kind: Literal["min_norm", "max_margin", "weighted"] = Field(
        "min_norm",
        description=(
            "min_norm: least 1/2 sum |f_k|^2. max_margin: largest smallest friction margin "
            "atan(mu_k) - alpha_k [rad] (forces centred in their cones, Section 4), least norm "
            "among ties. weighted: least 1/2 sum w_k |f_k - f_k^0|^2."
        ),
    )
    weights: list[Annotated[float, _range(hi=1e6, gt=0.0)]] | None = Field(
        None, description="weighted: w_k, one per contact (default 1) [-]."
    )
    target_forces: list[ForceVec] | None = Field(
        None, description="weighted: target forces f_k^0, one per contact (default 0) [N]."
    )
    internal_force: ForceComponent | None = Field(
        None,
        description=(
            "weighted, two contacts: the chosen internal force f_I^d of Eq. (18) [N]; the "
            "target is f^0 = (f_I^d / 2 e12, -f_I^d / 2 e12)."
        ),
    )
    max_normal_force: ForceMagnitude | None = Field(
        None,
        description=(
            "max_margin: upper bound on every normal force f_k.n_k [N]. Needed where squeezing "
            "harder raises the margin without limit (palms facing each other, Figure 5(a))."
        ),
    )

    @model_validator(mode="after")
    def _options(self) -> Objective:
        given = [n for n in ("weights", "target_forces", "internal_force")
                 if getattr(self, n) is not None]
        if given and self.kind != "weighted":
            raise ValueError(f"{given[0]}: only for the weighted objective")
        if self.max_normal_force is not None and self.kind != "max_margin":
            raise ValueError("max_normal_force: only for the max_margin objective")
        if self.target_forces is not None and self.internal_force is not None:
            raise ValueError("internal_force: give target_forces or internal_force, not both")
        return self


def _objective(value: Any) -> Any:
    return {"kind": value} if isinstance(value, str) else value


# A name is accepted for {"kind": name}: "objective": "max_margin".
ObjectiveField = Annotated[Objective, BeforeValidator(_objective)]
OBJECTIVE_DESCRIPTION = (
    "Allocation objective: a name (min_norm, max_margin, weighted) or an object with `kind` "
    "and the weighted objective's options; see planner.objectives."
)


class PlanRequest(_Model):
    """Plan contact locations and forces along an object trajectory (Section 4)."""

    object: ObjectModel = Field(default_factory=ObjectModel, description="The held object.")
    friction_coefficient: Friction = Field(
        DEFAULT_FRICTION, description="Coulomb friction coefficient mu at both contacts [-]."
    )
    critical_force: ForceMagnitude | list[ForceMagnitude] = Field(
        10.0,
        description=(
            "Desired critical contact force f_cc^d of Eq. (19) [N]: one value, or one per sample."
        ),
    )
    trajectory: Trajectory = Field(
        default_factory=SinusoidTrajectory, description="Desired object pose over time."
    )
    gravity: Gravity = Field([0.0, -9.81], description="Gravitational acceleration [m/s^2].")
    external_wrench: Wrench | list[Wrench] = Field(
        [0.0, 0.0, 0.0],
        description=(
            "External wrench W on the object (f_x [N], f_y [N], moment [N m] about its centre), "
            "besides gravity: one value, or one per sample."
        ),
    )
    backend: str = Field("closed-form", description="Force-allocation backend; see GET /v1/backends.")
    backend_options: BackendOptions = Field(
        default_factory=BackendOptions, description="Tolerances and limits for the backend."
    )
    robots: RobotsModel | None = Field(
        default_factory=RobotsModel,
        description="The arms: joint angles, torques, reach and link clearance are planned "
        "for them (default: the paper's two arms of Table 1); null plans the object and "
        "contacts only (no arm columns, no arm checks).",
    )
    objective: ObjectiveField = Field(default_factory=Objective, description=OBJECTIVE_DESCRIPTION)

    @model_validator(mode="after")
    def _per_sample_lengths(self) -> PlanRequest:
        n = self.trajectory.sample_count()
        for name in ("critical_force", "external_wrench"):
            value = getattr(self, name)
            if isinstance(value, list) and not value:
                raise ValueError(f"{name}: an empty list; give one value or one per sample")
            per = isinstance(value, list) and (name == "critical_force" or isinstance(value[0], list))
            if per and n < MIN_SAMPLES:
                raise ValueError(
                    f"{name}: per-sample values need at least {MIN_SAMPLES} samples "
                    "(a quintic interpolant gives their rates)"
                )
            if per and len(value) != n:
                raise ValueError(f"{name}: has {len(value)} samples, the trajectory has {n}")
        return self


class Contact(_Model):
    """One point contact with Coulomb friction."""

    point: LengthVec = Field(..., description="Contact point, 2 or 3 coordinates [m].")
    normal: Annotated[
        list[Annotated[float, _range(-1e3, 1e3)]], Field(min_length=2, max_length=3)
    ] = Field(
        ..., description="Inward normal of the object at the contact (need not be unit) [-]."
    )
    friction_coefficient: Friction = Field(DEFAULT_FRICTION, description="mu at this contact [-].")


MAX_CONTACTS = 100_000  # hard ceiling; the service sets a lower, configurable one
MAX_BACKEND_NAME = 100  # characters


def _allocation_variants(schema: dict[str, Any]) -> None:
    """Write the JSON Schema of an allocation: ``oneOf`` a planar (2D) and a spatial (3D) request.

    In 2D every point, normal, ``force`` and ``reference_point`` has 2 components and
    ``moment`` is a number; in 3D they have 3 and ``moment`` is a list of 3 (required,
    as its default 0 is the planar one). ``critical_force`` needs exactly two contacts.
    """
    contact = Contact.model_json_schema()
    props = schema.pop("properties")
    required = schema.pop("required", [])
    for key in ("type", "additionalProperties"):
        schema.pop(key, None)
    variants = []
    for dim in (2, 3):
        vec = {"minItems": dim, "maxItems": dim}
        c = {**contact, "properties": {**contact["properties"]}}
        c["properties"]["point"] = {**c["properties"]["point"], **vec}
        c["properties"]["normal"] = {**c["properties"]["normal"], **vec}
        c.pop("title", None)
        p = {**props}
        p["contacts"] = {**props["contacts"], "items": c}
        p["force"] = {**props["force"], **vec}
        ref = props["reference_point"]["anyOf"]
        p["reference_point"] = {**props["reference_point"], "anyOf": [
            {**r, **vec} if r.get("type") == "array" else r for r in ref]}
        branches = props["moment"]["anyOf"]
        scalar = [b for b in branches if b.get("type") == "number"]
        vector = [b for b in branches if b.get("type") == "array"]
        p["moment"] = ({**props["moment"], "anyOf": scalar} if dim == 2 else
                       {**props["moment"], "anyOf": vector})
        p["moment"].pop("default", None) if dim == 3 else None
        variants.append({
            "title": f"AllocationRequest{dim}D", "type": "object",
            "additionalProperties": False, "properties": p,
            "required": sorted(set(required) | ({"moment"} if dim == 3 else set())),
            # Eq. (19): f_cc^d is defined for two contacts only.
            "if": {"properties": {"critical_force": {"type": "number"}},
                   "required": ["critical_force"]},
            "then": {"properties": {"contacts": {"maxItems": 2}}},
        })
    schema["oneOf"] = variants


class AllocationRequest(_Model):
    """Allocate contact forces at one instant (Eqs. (15)-(20), Section 3.1)."""

    model_config = ConfigDict(json_schema_extra=_allocation_variants)

    contacts: list[Contact] = Field(
        ..., min_length=2, max_length=MAX_CONTACTS, description="l >= 2 contacts."
    )
    force: ForceVec = Field(
        ..., description="Resultant force f_r the contacts must supply, Eq. (29) [N]."
    )
    moment: Moment | Annotated[list[Moment], Field(min_length=3, max_length=3)] = Field(
        0.0,
        description=(
            "Resultant moment m_r the contacts must supply about `reference_point`, Eq. (30): "
            "a number in 2D, 3 components in 3D [N m]."
        ),
    )
    reference_point: LengthVec | None = Field(
        None, description="Point the moment is taken about (default: origin) [m]."
    )
    critical_force: ForceMagnitude | None = Field(
        None,
        description=(
            "f_cc^d [N]: with two contacts, f_1.e12 >= f_cc^d and -f_2.e12 >= f_cc^d "
            "(Eqs. (19), (33)-(34)); the minimum-norm solution meets one with equality."
        ),
    )
    min_normal_force: Annotated[float, _range(0.0, 1e7)] = Field(
        0.0, description="Lower bound on every normal force f_k.n_k, Eq. (15) [N]."
    )
    backend: str = Field(
        "closed-form", max_length=MAX_BACKEND_NAME, description="Force-allocation backend."
    )
    backend_options: BackendOptions = Field(
        default_factory=BackendOptions, description="Tolerances and limits for the backend."
    )
    objective: ObjectiveField = Field(default_factory=Objective, description=OBJECTIVE_DESCRIPTION)

    @model_validator(mode="after")
    def _dims(self) -> AllocationRequest:
        dim = len(self.force)
        if dim not in (2, 3):
            raise ValueError(f"force: needs 2 (planar) or 3 (spatial) components, got {dim}")
        for k, c in enumerate(self.contacts):
            for name in ("point", "normal"):
                if len(getattr(c, name)) != dim:
                    raise ValueError(
                        f"contacts.{k}.{name}: has {len(getattr(c, name))} components, force has {dim}"
                    )
            if float(np.linalg.norm(c.normal)) < 1e-12:
                raise ValueError(f"contacts.{k}.normal: must not be zero")
        if dim == 2 and isinstance(self.moment, list):
            raise ValueError("moment: must be a number for a 2D problem")
        if dim == 3 and not isinstance(self.moment, list):
            raise ValueError("moment: needs 3 components for a 3D problem")
        if self.reference_point is not None and len(self.reference_point) != dim:
            raise ValueError(f"reference_point: needs {dim} components")
        if self.critical_force is not None and len(self.contacts) != 2:
            raise ValueError("critical_force: defined for exactly two contacts (Eq. 19)")
        if self.critical_force is not None:
            gap = np.subtract(self.contacts[1].point, self.contacts[0].point)
            dist = float(np.linalg.norm(gap))
            if not np.isfinite(dist) or dist < 1e-9:
                raise ValueError("contacts.1.point: coincides with contact 0, so e12 is undefined")
        return self


# --------------------------------------------------------------------------- results


def _validate_statuses(value):
    return np.asarray([SampleStatus(v).value for v in value], dtype=STATUS_DTYPE)


SampleStatusColumn = Annotated[
    np.ndarray,
    BeforeValidator(_validate_statuses),
    PlainSerializer(lambda a: a.tolist(), return_type=list),
    WithJsonSchema({"type": "array", "items": {"enum": [s.value for s in SampleStatus]}}),
]


class Diagnosis(_Model):
    """Why a request cannot be met: the binding contact and constraint, and by how much."""

    contact: int | None = Field(None, description="Index (0-based) of the binding contact, if any.")
    constraint: str = Field(..., description="Name of the binding constraint, with its equation.")
    violation: Finite = Field(..., description="By how much it is violated at best [N or N m].")
    message: str = Field(..., description="A sentence for a person.")
    sample: int | None = Field(None, description="Sample index (plans only).")
    t: Finite | None = Field(None, description="Sample time (plans only) [s].")


class SolverInfo(_Model):
    """What the backend did."""

    backend: str = Field(..., description="Backend name, as in GET /v1/backends.")
    solver: str = Field(..., description="The solver package the backend drives.")
    solver_version: str = Field(..., description="Versions of the packages involved.")
    build_time_s: NonNegative = Field(..., description="Time to build the problem(s) [s].")
    solve_time_s: NonNegative = Field(..., description="Time in the solver(s) [s].")
    iterations: int = Field(..., description="Total solver iterations over all solves.")
    max_balance_residual: NonNegative = Field(
        ..., description="Largest wrench-balance residual |A f - w| [N or N m]."
    )
    max_cone_violation: NonNegative = Field(
        ..., description="Largest violation of (15)-(16) and the critical-force bounds [N]."
    )
    statuses: dict[str, int] = Field(..., description="Count of each solver status.")


class AllocationResult(_Model):
    """Forces at one instant."""

    status: Status = Field(..., description="Solver status in the common status type.")
    forces: list[list[Finite]] = Field(..., description="Force by each contact on the object [N].")
    normal_forces: list[Finite] = Field(..., description="f_k.n_k [N].")
    friction_angles: list[NonNegative] = Field(
        ..., description="Angle between each force and its normal [rad]."
    )
    critical_force: Finite | None = Field(None, description="f_cc of Eq. (19), two contacts [N].")
    internal_force: Finite | None = Field(
        None, description="Interaction force f_I = (f_1 - f_2).e12 of Eq. (18) [N]."
    )
    balance_residual: NonNegative = Field(
        ..., description="Wrench-balance residual |A f - w| [N or N m]."
    )
    cone_violation: NonNegative = Field(
        ..., description="Largest violation of (15)-(16) and the critical-force bounds [N]."
    )
    diagnosis: Diagnosis | None = Field(
        None, description="Binding contact and constraint when the request is infeasible."
    )
    friction_model: Literal["linear-exact", "soc", "pyramid"] = Field(
        ..., description="How Eq. (16) was posed: exact 2D edges, exact 3D second-order "
        "cones, or the inscribed k-facet pyramid of a QP-only backend in 3D."
    )
    friction_conservatism: NonNegative = Field(
        ..., description="Worst-case fraction by which the friction model shrinks mu: "
        "1 - cos(pi / k) for the pyramid, 0 for exact cones [-]."
    )
    solver: SolverInfo = Field(..., description="What the backend did.")


class Plan(_Model):
    """A contact plan: per-sample column arrays (numpy in Python, lists in JSON) plus metadata.

    Arrays of vectors are lists of [x, y] rows in the world frame. Forces are
    those of each palm on the object.
    """

    status: Status = Field(..., description="Worst solver status over the samples.")
    t: Column = Field(..., description="Sample times [s].")
    pose: Column3 = Field(..., description="Desired object pose (x_O [m], y_O [m], phi_O [rad]).")
    pose_dot: Column3 = Field(..., description="Its first derivative [m/s, rad/s].")
    pose_ddot: Column3 = Field(..., description="Its second derivative [m/s^2, rad/s^2].")
    pose_dddot: Column3 = Field(..., description="Its third derivative [m/s^3, rad/s^3].")
    phi1: Column = Field(..., description="Planned orientation of palm 1 [rad].")
    phi2: Column = Field(..., description="Planned orientation of palm 2 [rad].")
    phi1_dot: Column = Field(..., description="d phi1 / dt [rad/s].")
    phi2_dot: Column = Field(..., description="d phi2 / dt [rad/s].")
    phi1_ddot: Column = Field(..., description="d^2 phi1 / dt^2 [rad/s^2].")
    phi2_ddot: Column = Field(..., description="d^2 phi2 / dt^2 [rad/s^2].")
    contact1: Column2 = Field(..., description="Contact point P_1 in the world [m].")
    contact2: Column2 = Field(..., description="Contact point P_2 in the world [m].")
    e12: Column2 = Field(..., description="Unit vector from P_1 to P_2 [-].")
    f1: Column2 = Field(..., description="Force of palm 1 on the object [N].")
    f2: Column2 = Field(..., description="Force of palm 2 on the object [N].")
    f_cc: Column = Field(..., description="Critical contact force of Eq. (19) [N].")
    f_cc_desired: Column = Field(..., description="Desired f_cc^d [N].")
    normal_force1: Column = Field(..., description="f_1.n_1 [N].")
    normal_force2: Column = Field(..., description="f_2.n_2 [N].")
    friction_angle1: Column = Field(
        ..., description="Signed angle from n_1 to f_1, counter-clockwise positive [rad]."
    )
    friction_angle2: Column = Field(
        ..., description="Signed angle from n_2 to f_2, counter-clockwise positive [rad]."
    )
    force_closure: BoolColumn = Field(..., description="Eq. (17) holds at the sample.")
    friction_margin: Column = Field(
        ..., description="atan(mu) minus the larger |friction angle| [rad]; negative means slip."
    )
    resultant_force: Column2 = Field(..., description="f_r of Eq. (29) [N].")
    resultant_moment: Column = Field(..., description="m_r of Eq. (30) [N m].")
    external_wrench: Column3 = Field(
        ..., description="External wrench on the object (f_x [N], f_y [N], moment [N m]).")
    theta1: Column3 | None = Field(None, description="Joint angles of arm 1 (relative) [rad].")
    theta2: Column3 | None = Field(None, description="Joint angles of arm 2 (relative) [rad].")
    theta1_dot: Column3 | None = Field(None, description="d theta1 / dt [rad/s].")
    theta2_dot: Column3 | None = Field(None, description="d theta2 / dt [rad/s].")
    theta1_ddot: Column3 | None = Field(None, description="d^2 theta1 / dt^2 [rad/s^2].")
    theta2_ddot: Column3 | None = Field(None, description="d^2 theta2 / dt^2 [rad/s^2].")
    tau1: Column3 | None = Field(
        None, description="Joint torques of arm 1 that realise the planned motion with the "
        "planned palm force, Eq. (5): tau = D theta'' + b + J_P' f_1 (f_1: palm on object) [N m].")
    tau2: Column3 | None = Field(None, description="Joint torques of arm 2, as tau1 [N m].")
    reach_margin1: Column | None = Field(
        None, description="Distance of arm 1's wrist inside its reachable annulus; negative: "
        "out of reach [m].")
    reach_margin2: Column | None = Field(None, description="As reach_margin1, arm 2 [m].")
    link_clearance1: Column | None = Field(
        None, description="Smallest gap between links 1-2 of arm 1 and the object; negative: "
        "overlap [m].")
    link_clearance2: Column | None = Field(None, description="As link_clearance1, arm 2 [m].")
    sample_status: SampleStatusColumn = Field(..., description="Outcome of each sample.")
    diagnosis: Diagnosis | None = Field(
        None, description="The first sample that is infeasible or that the arms cannot realise.")
    warnings: list[str] = Field(
        default_factory=list, description="What a reader of the summary must know: samples "
        "not ok by kind (force closure failing, critical force raised, singular, ...).")
    solver: SolverInfo = Field(..., description="What the backend did.")

    def feasible(self) -> np.ndarray:
        """Return which samples have their forces found and the arms can realise (bool, N)."""
        bad = {SampleStatus.infeasible.value, SampleStatus.solver_failed.value,
               SampleStatus.unreachable.value, SampleStatus.collision.value,
               SampleStatus.joint_limit.value, SampleStatus.torque_limit.value}
        return ~np.isin(np.asarray(self.sample_status), list(bad))

    def array(self, name: str) -> np.ndarray:
        """Return a column as a float numpy array (N, or N x 2 / N x 3)."""
        return np.asarray(getattr(self, name), dtype=float)


# --------------------------------------------------------------------------- comparisons


MAX_COMPARISON_BACKENDS = 64  # hard ceiling; the service sets a lower, configurable one


def _plan_or_allocation(schema: dict[str, Any]) -> None:
    """``oneOf``: a comparison has a ``plan`` or an ``allocation``, never both or neither."""
    props = schema["properties"]
    schema["oneOf"] = [
        {"title": "PlanComparison", "required": ["plan"],
         "properties": {"plan": props["plan"]["anyOf"][0], "allocation": {"type": "null"}}},
        {"title": "AllocationComparison", "required": ["allocation"],
         "properties": {"allocation": props["allocation"]["anyOf"][0], "plan": {"type": "null"}}},
    ]


class ComparisonRequest(_Model):
    """Run one plan or allocation request on a list of backends."""

    model_config = ConfigDict(json_schema_extra=_plan_or_allocation)

    plan: PlanRequest | None = Field(None, description="A plan request to run on each backend.")
    allocation: AllocationRequest | None = Field(
        None, description="An allocation request to run on each backend."
    )
    backends: Annotated[
        list[Annotated[str, Field(max_length=MAX_BACKEND_NAME)]],
        Field(min_length=1, max_length=MAX_COMPARISON_BACKENDS),
    ] | None = Field(None, description="Backends to run (default: every installed one).")
    reference: str | None = Field(
        None, max_length=MAX_BACKEND_NAME,
        description=(
            "Backend the others are measured against (default: the first installed backend "
            "that can solve the problem kind: closed-form for planar pairs, else cvxpy:CLARABEL)."
        ),
    )

    @model_validator(mode="after")
    def _one(self) -> ComparisonRequest:
        if (self.plan is None) == (self.allocation is None):
            raise ValueError("plan: give exactly one of `plan` or `allocation`")
        if self.reference is None:
            # planner.backends.default_backend's rule, spelled out here because the backends
            # import this module: closed-form solves planar pairs (not `weighted`).
            inner = self.plan if self.plan is not None else self.allocation
            assert inner is not None
            pair = self.allocation is None or (len(self.allocation.force) == 2
                                               and len(self.allocation.contacts) == 2)
            self.reference = ("closed-form" if pair and inner.objective.kind != "weighted"
                              else "cvxpy:CLARABEL")
        return self


class BackendComparison(_Model):
    """One backend's run in a comparison."""

    name: str = Field(..., description="Backend name.")
    status: Status = Field(..., description="Worst status over the samples.")
    build_time_s: NonNegative = Field(..., description="Time to build the problem(s) [s].")
    solve_time_s: NonNegative = Field(..., description="Time in the solver(s) [s].")
    iterations: int = Field(..., description="Total solver iterations (0 where not reported).")
    max_force_deviation_n: NonNegative | None = Field(
        None, description="Largest |f - f_reference| over all samples and contacts [N]."
    )
    max_balance_residual: NonNegative = Field(
        ..., description="Largest wrench-balance residual [N or N m]."
    )
    max_cone_violation: NonNegative = Field(
        ..., description="Largest violation of the cone and bound rows [N]."
    )
    error: str | None = Field(None, description="Why the backend gave no answer, if it did not.")


class ComparisonReport(_Model):
    """Backends side by side on one request."""

    reference: str = Field(..., description="Backend the deviations are measured against.")
    backends: list[BackendComparison] = Field(..., description="One row per backend.")


class BackendDescription(_Model):
    """An installed backend and what it can solve."""

    name: str = Field(..., description="Backend name to put in `backend`.")
    solver: str = Field(..., description="The solver package it drives.")
    solver_version: str = Field(..., description="Versions of the packages involved.")
    qp: bool = Field(..., description="Solves quadratic programs with linear cones.")
    socp: bool = Field(..., description="Solves second-order cones exactly.")
    batched: bool = Field(..., description="Solves all samples as one problem.")
    warm_start: bool = Field(..., description="Warm-starts each solve from the previous sample.")


def dump_plan_json(plan: Plan) -> bytes:
    """Fast JSON encoding of a plan: orjson writes the numpy columns directly.

    Equivalent to ``plan.model_dump_json()`` (a test holds them equal), about an
    order of magnitude faster for a 1 kHz trajectory (bench/bench_service.py).
    """
    import orjson

    return orjson.dumps(plan_json_fields(plan), option=orjson.OPT_SERIALIZE_NUMPY)


def plan_json_fields(plan: Plan) -> dict[str, Any]:
    """Collect the plan's fields as orjson writes them: numeric columns as numpy, the rest as JSON.

    One document for :func:`dump_plan_json` and for the piecewise writer that streams
    the same bytes (:func:`planner.encoding.write_json`).
    """
    doc: dict[str, Any] = {}
    for name in Plan.model_fields:
        value = getattr(plan, name)
        if isinstance(value, np.ndarray) and value.dtype.kind not in "OU":
            doc[name] = value
        elif isinstance(value, BaseModel):
            doc[name] = value.model_dump(mode="json")
        elif isinstance(value, np.ndarray) and value.dtype.kind in "OU":
            doc[name] = value.tolist()
        elif isinstance(value, Enum):
            doc[name] = value.value
        else:
            doc[name] = value
    return doc


def as_request(model: type[_Model], data: Any) -> Any:
    """Validate ``data`` (dict or model) into ``model``; errors become ProblemError."""
    from pydantic import ValidationError

    from planner.errors import ProblemError, deepest_error, field_path

    if isinstance(data, model):
        return data
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = deepest_error(exc.errors())  # in a union, the branch that got furthest
        raise ProblemError(field_path(err["loc"]), err["msg"]) from None
