"""The spec file format as pydantic models.

Every quantity is converted to an SI float during validation (see
:mod:`impedtool.units`); unknown keys are rejected. Per-axis sections take the
axes ``x y z rx ry rz`` and two group keys, ``translational`` (x, y, z) and
``rotational`` (rx, ry, rz), that set those axes at once; a named axis overrides
its group field by field. Rotational axes take rotational units (N*m/rad,
N*m*s/rad, kg*m^2, N*m, rad).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, create_model
from pydantic_core import PydanticCustomError

from impedtool.units import KINDS, ROTATIONAL_KIND, QuantityError, to_si

TRANSLATIONAL_AXES = ("x", "y", "z")
ROTATIONAL_AXES = ("rx", "ry", "rz")
AXES = TRANSLATIONAL_AXES + ROTATIONAL_AXES
AXIS_GROUPS = {"translational": TRANSLATIONAL_AXES, "rotational": ROTATIONAL_AXES}

TranslationalAxis = Literal["x", "y", "z"]


def is_rotational(axis: str) -> bool:
    return axis in ROTATIONAL_AXES


def _converter(kind_name: str, sign: str) -> Any:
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

    return convert


def quantity(kind_name: str, sign: str = "nonneg") -> Any:
    """An annotated float field that accepts a number (SI) or a string with units."""
    return Annotated[float, BeforeValidator(_converter(kind_name, sign),
                                            json_schema_input_type=float | str),
                     Field(description=f"{KINDS[kind_name].describe()}: a number in "
                                       f"{KINDS[kind_name].si_unit} or a string with units")]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _axis_models(name: str, fields: dict[str, tuple[str, str]]) -> tuple[type[Any], type[Any]]:
    """Build the translational and rotational variants of a per-axis model."""
    made = []
    for rotational in (False, True):
        definitions: dict[str, Any] = {}
        for field_name, (kind, sign) in fields.items():
            actual = ROTATIONAL_KIND.get(kind, kind) if rotational else kind
            definitions[field_name] = (quantity(actual, sign) | None, None)
        suffix = "Rotational" if rotational else "Translational"
        made.append(create_model(f"{name}{suffix}", __base__=StrictModel, **definitions))
    return made[0], made[1]


def _axes_model(name: str, translational: type[Any], rotational: type[Any]) -> type[Any]:
    definitions: dict[str, Any] = dict.fromkeys(TRANSLATIONAL_AXES, (translational | None, None))
    definitions.update(dict.fromkeys(ROTATIONAL_AXES, (rotational | None, None)))
    definitions["translational"] = (translational | None, None)
    definitions["rotational"] = (rotational | None, None)
    return create_model(name, __base__=AxesBase, **definitions)


class AxesBase(StrictModel):
    """Per-axis values with group keys; :meth:`resolved` applies the groups."""

    def resolved(self) -> dict[str, dict[str, float | None]]:
        """Each axis that has any value, as field -> SI value (None where unset)."""
        out: dict[str, dict[str, float | None]] = {}
        for group, members in AXIS_GROUPS.items():
            base = getattr(self, group)
            for axis in members:
                own = getattr(self, axis)
                if base is None and own is None:
                    continue
                merged: dict[str, float | None] = dict(base.model_dump()) if base else {}
                if own is not None:
                    merged.update({k: v for k, v in own.model_dump().items() if v is not None})
                out[axis] = merged
        return out

    def source(self, axis: str, field_name: str) -> tuple[str, ...]:
        """The key path, below this section, that set ``axis``'s ``field_name``."""
        own = getattr(self, axis)
        if own is not None and getattr(own, field_name) is not None:
            return (axis, field_name)
        group = "rotational" if is_rotational(axis) else "translational"
        return (group, field_name)


TaskAxisT, TaskAxisR = _axis_models("TaskAxis", {
    "max_position_error": ("position", "nonneg"),
    "max_velocity_error": ("velocity", "nonneg"),
    "max_acceleration_error": ("acceleration", "nonneg"),
    "force_limit": ("force", "pos"),
})
TaskAxes = _axes_model("TaskAxes", TaskAxisT, TaskAxisR)

# Impedance designs, manipulator position dynamics and environments are all K, B, J per axis.
SecondOrderAxisT, SecondOrderAxisR = _axis_models("SecondOrderAxis", {
    "stiffness": ("stiffness", "nonneg"),
    "damping": ("damping", "nonneg"),
    "inertia": ("inertia", "nonneg"),
})
ImpedanceAxes = _axes_model("ImpedanceAxes", SecondOrderAxisT, SecondOrderAxisR)
ManipulatorAxes = _axes_model("ManipulatorAxes", SecondOrderAxisT, SecondOrderAxisR)
EnvironmentAxes = _axes_model("EnvironmentAxes", SecondOrderAxisT, SecondOrderAxisR)

EndEffectorAxisT, EndEffectorAxisR = _axis_models("EndEffectorAxis", {
    "series_stiffness": ("stiffness", "pos"),
    "added_inertia": ("inertia", "nonneg"),
})
EndEffectorAxes = _axes_model("EndEffectorAxes", EndEffectorAxisT, EndEffectorAxisR)


class Insertion(StrictModel):
    """Chamfered planar insertion (report section 4.1.2, figure 4-2)."""

    insertion_axis: TranslationalAxis = "z"
    lateral_axis: TranslationalAxis = "y"
    chamfer_angle: quantity("angle", "pos")  # type: ignore[valid-type]
    friction: quantity("dimensionless") = 0.0  # type: ignore[valid-type]
    lateral_misalignment: quantity("length")  # type: ignore[valid-type]
    chamfer_end_depth: quantity("length")  # type: ignore[valid-type]
    slot_end_depth: quantity("length")  # type: ignore[valid-type]
    reference_final_depth: quantity("length")  # type: ignore[valid-type]


class Task(StrictModel):
    force_limit: quantity("force", "pos") | None = None  # type: ignore[valid-type]
    torque_limit: quantity("torque", "pos") | None = None  # type: ignore[valid-type]
    axes: TaskAxes | None = None  # type: ignore[valid-type]
    insertion: Insertion | None = None


class Manipulator(StrictModel):
    """Closed-loop position dynamics Km/(Jm s^2 + Bm s + Km) per axis, and the delay."""

    delay: quantity("time") = 0.0  # type: ignore[valid-type]
    axes: ManipulatorAxes | None = None  # type: ignore[valid-type]


class Environment(StrictModel):
    """Environment impedance Ze = Je s^2 + Be s + Ke per axis."""

    axes: EnvironmentAxes | None = None  # type: ignore[valid-type]


class EndEffector(StrictModel):
    """Design options at the end-effector: a compliant element between force sensor and
    environment (series stiffness) and inertia added outboard of the force sensor."""

    axes: EndEffectorAxes | None = None  # type: ignore[valid-type]


class StabilityRequirements(StrictModel):
    required_stiffness_margin: quantity("dimensionless", "pos") | None = None  # type: ignore[valid-type]
    required_delay_margin: quantity("time") | None = None  # type: ignore[valid-type]
    damping: list[quantity("damping", "pos")] | None = None  # type: ignore[valid-type]


class Coupling(StrictModel):
    stiffness: quantity("stiffness", "pos")  # type: ignore[valid-type]
    damping: quantity("damping") = 0.0  # type: ignore[valid-type]


class SecondArm(StrictModel):
    manipulator: Manipulator | None = None
    impedance: ImpedanceAxes | None = None  # type: ignore[valid-type]


class DualArm(StrictModel):
    coupling: Coupling
    second_arm: SecondArm = Field(default_factory=SecondArm)


class Verification(StrictModel):
    """How closely a measured impedance must match the spec's (`verify`, `check`)."""

    magnitude_tolerance_db: float | None = Field(default=3.0, ge=0, allow_inf_nan=False)
    phase_tolerance: quantity("angle") | None = None  # type: ignore[valid-type]
    parameter_tolerance_percent: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    coherence_threshold: float = Field(default=0.9, gt=0, lt=1, allow_inf_nan=False)
    excitation: Literal["force", "position"] = "force"
    measurements: list[str] | None = None
    """Measurement files (CSV or NPZ), relative to the spec file."""


class Peg(StrictModel):
    width: quantity("length", "pos") = 0.02  # type: ignore[valid-type]
    length: quantity("length", "pos") = 0.08  # type: ignore[valid-type]
    mass: quantity("mass", "pos") = 0.5  # type: ignore[valid-type]
    rotational_inertia: quantity("rot_inertia", "pos") = 3e-4  # type: ignore[valid-type]


class Contact(StrictModel):
    stiffness: quantity("stiffness", "pos") = 1e5  # type: ignore[valid-type]
    damping: quantity("damping") = 20.0  # type: ignore[valid-type]


class Simulation(StrictModel):
    """Planar peg-insertion simulation (`impedtool simulate`); the task geometry and friction
    come from task.insertion."""

    peg: Peg = Field(default_factory=Peg)
    clearance: quantity("length") = 0.0005  # type: ignore[valid-type]
    chamfer_width: quantity("length", "pos") | None = None  # type: ignore[valid-type]
    insertion_speed: quantity("velocity", "pos") = 0.002  # type: ignore[valid-type]
    start_height: quantity("length") = 0.01  # type: ignore[valid-type]
    angular_misalignment: quantity("angle", "any") = 0.0  # type: ignore[valid-type]
    hold_time: quantity("time") = 10.0  # type: ignore[valid-type]
    contact: Contact = Field(default_factory=Contact)
    compliance_point_height: quantity("length") = 0.0  # type: ignore[valid-type]
    """Where the impedance holds the peg, up its axis from the tip (0: at the tip)."""
    manipulator_loop: bool = False
    """Simulate the position-based impedance loop with the manipulator section's dynamics and
    delay (chapter 5) instead of the ideal impedance."""


class Spec(StrictModel):
    """One spec file: a task, a proposed impedance design, and the models it is judged with."""

    name: str = Field(min_length=1)
    description: str | None = None
    task: Task | None = None
    impedance: ImpedanceAxes | None = None  # type: ignore[valid-type]
    manipulator: Manipulator | None = None
    environment: Environment | None = None
    end_effector: EndEffector | None = None
    stability: StabilityRequirements | None = None
    dual_arm: DualArm | None = None
    verification: Verification | None = None
    simulation: Simulation | None = None
