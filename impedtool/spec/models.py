"""The spec file format as static pydantic models.

Every quantity is converted to an SI float during validation (see :mod:`impedtool.units`);
unknown keys are rejected. Per-axis sections take the axes ``x y z rx ry rz`` and two group
keys, ``translational`` (x, y, z) and ``rotational`` (rx, ry, rz), that set those axes at once;
a named axis overrides its group field by field. Rotational axes take rotational units
(N*m/rad, N*m*s/rad, kg*m^2, N*m, rad). :meth:`Axes.resolved` turns a per-axis section into
the records of :mod:`impedtool.records`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Generic, Literal, TypeVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field
from pydantic_core import PydanticCustomError

from impedtool.records import AXIS_GROUPS, Axis, AxisTask, Impedance
from impedtool.units import KINDS, QuantityError, to_si

Sign = Literal["any", "nonneg", "pos"]


def _convert(kind_name: str, sign: Sign) -> BeforeValidator:
    """A validator that reads a number (SI) or a string with units as ``kind_name``."""
    kind = KINDS[kind_name]

    def convert(value: object) -> float:
        try:
            si = to_si(value, kind)
        except QuantityError as exc:
            raise PydanticCustomError("quantity", str(exc)) from None
        if sign == "nonneg" and si < 0:
            raise PydanticCustomError(
                "quantity", f"expected {kind.describe()}, got {value!r} (must not be negative)")
        if sign == "pos" and si <= 0:
            raise PydanticCustomError(
                "quantity", f"expected {kind.describe()}, got {value!r} (must be positive)")
        return si

    return BeforeValidator(convert, json_schema_input_type=float | str)


def _doc(kind_name: str) -> object:
    kind = KINDS[kind_name]
    return Field(description=f"{kind.describe()}: a number in {kind.si_unit} or a string "
                             "with units")


# One annotated type per kind of quantity and sign: the field's type says what it reads.
Stiffness = Annotated[float, _convert("stiffness", "nonneg"), _doc("stiffness")]
PositiveStiffness = Annotated[float, _convert("stiffness", "pos"), _doc("stiffness")]
Damping = Annotated[float, _convert("damping", "nonneg"), _doc("damping")]
PositiveDamping = Annotated[float, _convert("damping", "pos"), _doc("damping")]
Inertia = Annotated[float, _convert("inertia", "nonneg"), _doc("inertia")]
RotStiffness = Annotated[float, _convert("rot_stiffness", "nonneg"), _doc("rot_stiffness")]
PositiveRotStiffness = Annotated[float, _convert("rot_stiffness", "pos"), _doc("rot_stiffness")]
RotDamping = Annotated[float, _convert("rot_damping", "nonneg"), _doc("rot_damping")]
RotInertia = Annotated[float, _convert("rot_inertia", "nonneg"), _doc("rot_inertia")]
PositiveRotInertia = Annotated[float, _convert("rot_inertia", "pos"), _doc("rot_inertia")]
PositiveForce = Annotated[float, _convert("force", "pos"), _doc("force")]
PositiveTorque = Annotated[float, _convert("torque", "pos"), _doc("torque")]
Position = Annotated[float, _convert("position", "nonneg"), _doc("position")]
Velocity = Annotated[float, _convert("velocity", "nonneg"), _doc("velocity")]
PositiveVelocity = Annotated[float, _convert("velocity", "pos"), _doc("velocity")]
Acceleration = Annotated[float, _convert("acceleration", "nonneg"), _doc("acceleration")]
AngleError = Annotated[float, _convert("angle", "nonneg"), _doc("angle")]
AngularVelocity = Annotated[float, _convert("angular_velocity", "nonneg"),
                            _doc("angular_velocity")]
AngularAcceleration = Annotated[float, _convert("angular_acceleration", "nonneg"),
                                _doc("angular_acceleration")]
Angle = Annotated[float, _convert("angle", "nonneg"), _doc("angle")]
PositiveAngle = Annotated[float, _convert("angle", "pos"), _doc("angle")]
SignedAngle = Annotated[float, _convert("angle", "any"), _doc("angle")]
Length = Annotated[float, _convert("length", "nonneg"), _doc("length")]
PositiveLength = Annotated[float, _convert("length", "pos"), _doc("length")]
Mass = Annotated[float, _convert("mass", "pos"), _doc("mass")]
Time = Annotated[float, _convert("time", "nonneg"), _doc("time")]
PositiveTime = Annotated[float, _convert("time", "pos"), _doc("time")]
PositiveFrequency = Annotated[float, _convert("frequency", "pos"), _doc("frequency")]
Number = Annotated[float, _convert("dimensionless", "nonneg"), _doc("dimensionless")]
PositiveNumber = Annotated[float, _convert("dimensionless", "pos"), _doc("dimensionless")]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# Per-axis models, each in a translational and a rotational variant (other units), each able
# to say which record of the shared vocabulary it is.

class TaskAxisTranslational(StrictModel):
    max_position_error: Position | None = None
    max_velocity_error: Velocity | None = None
    max_acceleration_error: Acceleration | None = None
    force_limit: PositiveForce | None = None

    def record(self) -> AxisTask:
        return AxisTask(self.force_limit, self.max_position_error, self.max_velocity_error,
                        self.max_acceleration_error)


class TaskAxisRotational(StrictModel):
    max_position_error: AngleError | None = None
    max_velocity_error: AngularVelocity | None = None
    max_acceleration_error: AngularAcceleration | None = None
    force_limit: PositiveTorque | None = None

    def record(self) -> AxisTask:
        return AxisTask(self.force_limit, self.max_position_error, self.max_velocity_error,
                        self.max_acceleration_error)


class SecondOrderTranslational(StrictModel):
    """K, B, J of one axis: an impedance design, a manipulator's or an environment's."""

    stiffness: Stiffness | None = None
    damping: Damping | None = None
    inertia: Inertia | None = None

    def record(self) -> Impedance:
        return Impedance(self.stiffness, self.damping, self.inertia)


class SecondOrderRotational(StrictModel):
    stiffness: RotStiffness | None = None
    damping: RotDamping | None = None
    inertia: RotInertia | None = None

    def record(self) -> Impedance:
        return Impedance(self.stiffness, self.damping, self.inertia)


class EndEffectorAxisTranslational(StrictModel):
    series_stiffness: PositiveStiffness | None = None
    added_inertia: Inertia | None = None


class EndEffectorAxisRotational(StrictModel):
    series_stiffness: PositiveRotStiffness | None = None
    added_inertia: RotInertia | None = None


T = TypeVar("T", bound=StrictModel)
R = TypeVar("R", bound=StrictModel)
Rec = TypeVar("Rec")


class Axes(StrictModel, Generic[T, R]):
    """Per-axis values with group keys; :meth:`resolved` applies the groups."""

    x: T | None = None
    y: T | None = None
    z: T | None = None
    rx: R | None = None
    ry: R | None = None
    rz: R | None = None
    translational: T | None = None
    rotational: R | None = None

    def resolved(self) -> dict[Axis, T | R]:
        """Each axis that has any value, its group's values overridden by its own."""
        out: dict[Axis, T | R] = {}
        for group, members in AXIS_GROUPS.items():
            base: T | R | None = getattr(self, group)
            for axis in members:
                own: T | R | None = getattr(self, axis.value)
                if own is None:
                    if base is not None:
                        out[axis] = base
                    continue
                if base is None:
                    out[axis] = own
                    continue
                set_here = {k: v for k, v in own.model_dump().items() if v is not None}
                out[axis] = base.model_copy(update=set_here)
        return out

    def records(self, convert: Callable[[T | R], Rec]) -> dict[Axis, Rec]:
        return {axis: convert(values) for axis, values in self.resolved().items()}

    def source(self, axis: Axis, field_name: str) -> tuple[str, ...]:
        """The key path, below this section, that set ``axis``'s ``field_name``."""
        own = getattr(self, axis.value)
        if own is not None and getattr(own, field_name) is not None:
            return (axis.value, field_name)
        return ("rotational" if axis.rotational else "translational", field_name)


class TaskAxes(Axes[TaskAxisTranslational, TaskAxisRotational]):
    def tasks(self) -> dict[Axis, AxisTask]:
        return self.records(lambda v: v.record())


class SecondOrderAxes(Axes[SecondOrderTranslational, SecondOrderRotational]):
    def impedances(self) -> dict[Axis, Impedance]:
        return self.records(lambda v: v.record())


class ImpedanceAxes(SecondOrderAxes):
    """The impedance design Z = K + B s + J s^2 per axis."""


class ManipulatorAxes(SecondOrderAxes):
    """Closed-loop position dynamics Km/(Jm s^2 + Bm s + Km) per axis."""


class EnvironmentAxes(SecondOrderAxes):
    """Environment impedance Ze = Je s^2 + Be s + Ke per axis."""


class EndEffectorAxes(Axes[EndEffectorAxisTranslational, EndEffectorAxisRotational]):
    pass


class Insertion(StrictModel):
    """Chamfered planar insertion (report section 4.1.2, figure 4-2)."""

    insertion_axis: Literal["x", "y", "z"] = "z"
    lateral_axis: Literal["x", "y", "z"] = "y"
    chamfer_angle: PositiveAngle
    friction: Number = 0.0
    lateral_misalignment: Length
    chamfer_end_depth: Length
    slot_end_depth: Length
    reference_final_depth: Length


class Task(StrictModel):
    force_limit: PositiveForce | None = None
    torque_limit: PositiveTorque | None = None
    axes: TaskAxes | None = None
    insertion: Insertion | None = None


class Manipulator(StrictModel):
    """Closed-loop position dynamics Km/(Jm s^2 + Bm s + Km) per axis, and the delay."""

    delay: Time = 0.0
    axes: ManipulatorAxes | None = None


class Environment(StrictModel):
    """Environment impedance Ze = Je s^2 + Be s + Ke per axis."""

    axes: EnvironmentAxes | None = None


class EndEffector(StrictModel):
    """Design options at the end-effector: a compliant element between force sensor and
    environment (series stiffness) and inertia added outboard of the force sensor."""

    axes: EndEffectorAxes | None = None


class StabilityRequirements(StrictModel):
    required_stiffness_margin: PositiveNumber | None = None
    required_delay_margin: Time | None = None
    damping: list[PositiveDamping] | None = None


class Coupling(StrictModel):
    stiffness: PositiveStiffness
    damping: Damping = 0.0


class SecondArm(StrictModel):
    manipulator: Manipulator | None = None
    impedance: ImpedanceAxes | None = None


class DualArm(StrictModel):
    coupling: Coupling
    second_arm: SecondArm = Field(default_factory=SecondArm)


class Controller(StrictModel):
    """The impedance controller as it runs. ``architecture``: position-based (the report's
    loop: the sensed force drives the impedance filter 1/(B s + K), whose output offsets a
    position servo) or torque-based (franka, KUKA iiwa: a commanded wrench K (x_ref - x) - D v
    on the arm's Cartesian inertia, ``manipulator.axes.<axis>.inertia``). ``sample_period``:
    the digital controller's period (absent: continuous time). ``filter``: how the
    position-based filter is discretised, backward-euler (default) or tustin."""

    architecture: Literal["position-based", "torque-based"] = "position-based"
    sample_period: PositiveTime | None = None
    filter: Literal["backward-euler", "tustin"] | None = None


class ExportTarget(StrictModel):
    """The controller the design is exported to, and its update rate: `check` judges the
    exported parameters at that rate."""

    target: Literal["ros2-admittance", "iiwa", "franka"]
    rate: PositiveFrequency | None = None


class Verification(StrictModel):
    """How closely a measured impedance must match the spec's (`verify`, `check`)."""

    magnitude_tolerance_db: float | None = Field(default=3.0, ge=0, allow_inf_nan=False)
    phase_tolerance: Angle | None = None
    parameter_tolerance_percent: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    coherence_threshold: float = Field(default=0.9, gt=0, lt=1, allow_inf_nan=False)
    excitation: Literal["force", "position"] = "force"
    measurements: list[str] | None = None
    """Measurement files (CSV or NPZ), relative to the spec file."""


class Peg(StrictModel):
    width: PositiveLength = 0.02
    length: PositiveLength = 0.08
    mass: Mass = 0.5
    rotational_inertia: PositiveRotInertia = 3e-4


class Contact(StrictModel):
    stiffness: PositiveStiffness = 1e5
    damping: Damping = 20.0


class Simulation(StrictModel):
    """Planar peg-insertion simulation (`impedtool simulate`); the task geometry and friction
    come from task.insertion."""

    peg: Peg = Field(default_factory=Peg)
    clearance: Length = 0.0005
    chamfer_width: PositiveLength | None = None
    insertion_speed: PositiveVelocity = 0.002
    start_height: Length = 0.01
    angular_misalignment: SignedAngle = 0.0
    hold_time: Time = 10.0
    contact: Contact = Field(default_factory=Contact)
    compliance_point_height: Length = 0.0
    """Where the impedance holds the peg, up its axis from the tip (0: at the tip)."""
    manipulator_loop: bool = False
    """Simulate the position-based impedance loop with the manipulator section's dynamics and
    delay (chapter 5) instead of the ideal impedance."""


class Spec(StrictModel):
    """One spec file: a task, a proposed impedance design, and the models it is judged with."""

    name: str = Field(min_length=1)
    description: str | None = None
    task: Task | None = None
    impedance: ImpedanceAxes | None = None
    manipulator: Manipulator | None = None
    environment: Environment | None = None
    end_effector: EndEffector | None = None
    stability: StabilityRequirements | None = None
    controller: Controller | None = None
    export: ExportTarget | None = None
    dual_arm: DualArm | None = None
    verification: Verification | None = None
    simulation: Simulation | None = None
