"""The spec file format as static pydantic models.

Every quantity is converted to an SI float during validation (see :mod:`impedtool.core.units`);
unknown keys are rejected. Per-axis sections take the axes ``x y z rx ry rz`` and two group
keys, ``translational`` (x, y, z) and ``rotational`` (rx, ry, rz), that set those axes at once;
a named axis overrides its group field by field. Rotational axes take rotational units
(N*m/rad, N*m*s/rad, kg*m^2, N*m, rad). :meth:`Axes.resolved` turns a per-axis section into
the records of :mod:`impedtool.core.records`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Annotated, Generic, Literal, TypeVar, cast

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, WithJsonSchema
from pydantic_core import PydanticCustomError

from impedtool.core.records import (
    AXIS_GROUPS,
    RESPONSE_CASES,
    Axis,
    AxisTask,
    Impedance,
    ResponseRequirement,
    Span,
)
from impedtool.core.units import KINDS, MAX_MAGNITUDE, QuantityError, to_si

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


# No leading zero before a digit ('017' is refused: YAML 1.1 reads it as octal).
_NUMBER = r"((0|[1-9]\d*)(\.\d*)?|\.\d+)([eE][+-]?\d+)?"
_NUMBER_PATTERN = r"((0|[1-9]\d*)(\.\d*)?|\.\d+)([eE][+-]?\d{1,2})?(?![\d])"
"""As the schema writes a number: an exponent of at most two digits (1e-400 is no float;
no quantity the tool takes needs 1e100), and not followed by another digit."""
_RATIO_KINDS = {"stiffness", "damping", "velocity", "acceleration", "rot_stiffness",
                "rot_damping", "angular_velocity", "angular_acceleration"}


def _quantity_schema(kind_name: str, sign: Sign) -> WithJsonSchema:
    """What JSON Schema can say of a quantity: a number within the tool's bounds (SI, the
    sign the field allows), or a string of a number and a unit; for the kinds that are a
    ratio of units (N/m, rad/s) the unit must be one. The unit's dimension itself is the
    tool's to check (pint), not a pattern's."""
    kind = KINDS[kind_name]
    number: dict[str, object] = {"type": "number", "maximum": MAX_MAGNITUDE,
                                 "minimum": -MAX_MAGNITUDE}
    if sign == "pos":
        number = {"type": "number", "exclusiveMinimum": 0, "maximum": MAX_MAGNITUDE}
    elif sign == "nonneg":
        number = {"type": "number", "minimum": 0, "maximum": MAX_MAGNITUDE}
    # NaN (YAML's .nan) passes every bound, each a test that fails only on a true comparison;
    # "not above-or-at MAX excluded" holds for every number up to MAX and fails for NaN, whose
    # comparisons are all false.
    number["not"] = {"exclusiveMinimum": MAX_MAGNITUDE}
    lead = r"^\s*" + ("[+-]?" if sign == "any" else r"\+?")
    if sign == "pos":
        # Not a zero, however written (0, 0.0, .0, 0e5).
        lead += r"(?!0*\.?0*([eE][+-]?\d+)?(\s|$|[^\d.eE]))"
    # What the loader refuses and a pattern can see: a power above MAX_EXPONENT (13 and up,
    # and towers such as 10**10**10), and an angle in a translational quantity's unit.
    lead += r"(?!.*(\*\*|\^)\s*\(?\s*[-+]?(1[3-9]|[2-9]\d|\d{3,}))"
    # A range is not one value ('3.5 kN/m..3 kN/m' would pass as a number and a unit).
    lead += r"(?!.*\.\.)"
    if not kind_name.startswith(("rot_", "angle", "angular")) and kind_name != "torque":
        lead += r"(?!.*\b(rad|radian|radians|deg|degree|degrees)\b)"
    if kind_name == "dimensionless":
        unit = r"(\s*(percent|%))?\s*$"
    elif kind_name in _RATIO_KINDS:
        # The unit starts with a letter: '05 N/m' (a leading zero), '1,5 N/m' (a decimal comma)
        # and '10**10**10 N/m' are not a number and a unit.
        unit = r"\s*(?![eE][+-]?\d)[A-Za-z\u00b5\u00b0][^/]*(/|\*\*-|\^-).*$"
    else:
        unit = r"\s*(?![eE][+-]?\d)[A-Za-z\u00b5\u00b0%].*$"
    text = {"type": "string", "pattern": lead + _NUMBER_PATTERN + unit,
            "description": f"a number and a unit of {kind.describe()}, e.g. "
                           f"'1 {kind.si_unit}'"}
    return WithJsonSchema({"anyOf": [number, text], "x-unit": kind.si_unit,
                           "description": f"{kind.describe()}: a number in {kind.si_unit} "
                                          "or a string with units"})


_LEADING_NUMBER = re.compile(r"^\s*([+-]?" + _NUMBER + r")\s*(.*?)\s*$")


def _convert_span(kind_name: str, sign: Sign) -> BeforeValidator:
    """A validator that reads one value (as :func:`_convert`) or a range of them, a `Span`:
    ``LO..HI`` (``0.2..0.5``, ``41..49 deg``, ``3 cm..3.5 cm``) or ``{min: LO, max: HI}``."""
    single = cast("Callable[[object], float]", _convert(kind_name, sign).func)

    def one(value: object) -> float:
        return float(single(value))

    def convert(value: object) -> float | Span:
        if isinstance(value, dict):
            if set(value) != {"min", "max"}:
                keys = ", ".join(map(str, value)) or "none"
                raise PydanticCustomError(
                    "range", f"expected a range {{min: LO, max: HI}}, got the keys {keys}")
            low, high = one(value["min"]), one(value["max"])
        elif isinstance(value, str) and ".." in value:
            if value.count("..") > 1:
                raise PydanticCustomError(
                    "range", f"expected a range LO..HI (one '..'), got {value!r}")
            left, right = (part.strip() for part in value.split("..", 1))
            high_unit = _LEADING_NUMBER.match(right)
            low_unit = _LEADING_NUMBER.match(left)
            if high_unit and high_unit.group(6) and low_unit and not low_unit.group(6):
                # '41..49 deg': the unit written once, after the high end, is both ends'.
                left = f"{left} {high_unit.group(6)}"
            try:
                low, high = one(left), one(right)
            except PydanticCustomError as exc:
                raise PydanticCustomError(
                    "range", f"in the range {value!r}: {exc.message()}") from None
        else:
            return float(one(value))
        if low > high:
            raise PydanticCustomError(
                "range", f"expected a range LO..HI with LO <= HI, got {value!r}")
        return Span(low, high)

    return BeforeValidator(convert, json_schema_input_type=float | str | dict[str, float | str])


RANGE_INTEGER_DIGITS = 15
"""Integer digits up to which :func:`descending_range_pattern` compares a range's two ends
(every magnitude the tool takes in SI, MAX_MAGNITUDE = 1e15, has at most 16)."""


def descending_range_pattern() -> str:
    """A pattern matching a range ``LO..HI`` written high..low that a pattern can compare: both
    ends plain decimals (no sign, exponent or leading zero, up to RANGE_INTEGER_DIGITS integer
    digits), in SI or with one unit after the high end or the same unit after both
    ('0.5..0.2', '49..41 deg', '3.5 cm..3 cm'). A range in two units ('3.5 cm..30 mm') or with
    exponents is left to the loader, which converts and compares.

    No regular language compares two unbounded numbers written one after the other, but with
    back-references (ECMA-262 and Python alike) three cases can be told: the low end's integer
    part has more digits; as many digits, and the first that differs is the larger; the same
    integer part, and the low end's fraction is the larger at the first digit that differs
    (the shorter fraction read with trailing zeros)."""
    number = r"(?:0|[1-9]\d*)(?:\.\d+)?"
    unit = r"(?![eE][+-]?\d)[^\d\s.+-][^.]*?"  # not an exponent ('5e-1..2e-1')
    # Group 1: the low end's unit where both ends have one.
    shape = (rf"(?=\s*(?:{number}\s*\.\.\s*{number}(?:\s*{unit})?"
             rf"|{number}\s*({unit})\s*\.\.\s*{number}\s*\1)\s*$)")
    fraction = r"(?:\.\d+)?"
    between = r"(?:\s*[^\d\s.][^.]*)?\s*\.\.\s*"  # the low end's unit, if any, and '..'
    digits = RANGE_INTEGER_DIGITS
    longer = "|".join(rf"[1-9]\d{{{k},}}{fraction}{between}(?:0|[1-9]\d{{0,{k - 1}}})(?!\d)"
                      for k in range(1, digits))
    as_long = "|".join(rf"\d{{{k}}}{fraction}{between}\d{{{k}}}(?!\d)"
                       for k in range(1, digits + 1))
    # Group 2: the integer parts' common digits.
    larger_digit = "|".join(rf"{x}\d*{fraction}{between}\2[0-{x - 1}]" for x in range(1, 10))
    larger_integer = rf"(?=(?:{as_long}))(\d*)(?:{larger_digit})"
    # Groups 3 and 4: the integer part, the fractions' common digits.
    larger_fraction = "|".join(rf"{x}\d*{between}\3\.\4[0-{x - 1}]" for x in range(1, 10))
    fraction_beyond = rf"\d*[1-9]\d*{between}\3(?:\.\4(?!\d)|(?![.\d]))"
    same_integer = rf"(0|[1-9]\d*)\.(\d*)(?:{larger_fraction}|{fraction_beyond})"
    return rf"^{shape}\s*(?:{longer}|{larger_integer}|{same_integer})"


def _span_schema(kind_name: str, sign: Sign, below: float | None = None) -> WithJsonSchema:
    """One value (as :func:`_quantity_schema`), a string range ``LO..HI`` or ``{min, max}``;
    ``below``: an exclusive upper bound (SI) of a value given as a plain number."""
    single = _quantity_schema(kind_name, sign).json_schema
    assert single is not None
    if below is not None:
        # As a number (SI), below the bound; as a string in degrees, the pattern refuses 90 deg
        # and up (an angle in other units is left to the tool).
        degrees = math.degrees(below)
        assert degrees == 90.0
        single = {**single, "anyOf": [
            {**b, "exclusiveMaximum": below} if b.get("type") == "number" else
            {**b, "not": {"pattern": r"^\s*\+?(9\d|[1-9]\d{2,})(\.\d*)?([eE]\+?\d+)?\s*"
                                     r"(deg|degree|degrees|\u00b0)\s*$"}}
            if b.get("type") == "string" else b
            for b in single["anyOf"]]}
    kind = KINDS[kind_name]
    return WithJsonSchema({
        "anyOf": [*single["anyOf"],
                  {"type": "string", "pattern": r"^.*[0-9][^.]*\.\.\s*\+?\.?[0-9].*$",
                   "not": {"pattern": descending_range_pattern()},
                   "description": f"a range LO..HI of {kind.describe()} (LO <= HI), e.g. "
                                  f"'1..2 {kind.si_unit}'"},
                  {"type": "object", "properties": {"min": single, "max": single},
                   "required": ["min", "max"], "additionalProperties": False,
                   "description": "a range {min: LO, max: HI}"}],
        "x-unit": kind.si_unit,
        "description": f"{kind.describe()}: a number in {kind.si_unit} or a string with "
                       "units, or a range of it (LO..HI or {min, max}) when it is known only "
                       "roughly: `design` meets every constraint at the worst end"})


# One annotated type per kind of quantity and sign: the field's type says what it reads.
Stiffness = Annotated[float, _convert("stiffness", "nonneg"),
                      _quantity_schema("stiffness", "nonneg")]
PositiveStiffness = Annotated[float, _convert("stiffness", "pos"),
                              _quantity_schema("stiffness", "pos")]
Damping = Annotated[float, _convert("damping", "nonneg"),
                    _quantity_schema("damping", "nonneg")]
PositiveDamping = Annotated[float, _convert("damping", "pos"),
                            _quantity_schema("damping", "pos")]
Inertia = Annotated[float, _convert("inertia", "nonneg"),
                    _quantity_schema("inertia", "nonneg")]
RotStiffness = Annotated[float, _convert("rot_stiffness", "nonneg"),
                         _quantity_schema("rot_stiffness", "nonneg")]
PositiveRotStiffness = Annotated[float, _convert("rot_stiffness", "pos"),
                                 _quantity_schema("rot_stiffness", "pos")]
RotDamping = Annotated[float, _convert("rot_damping", "nonneg"),
                       _quantity_schema("rot_damping", "nonneg")]
RotInertia = Annotated[float, _convert("rot_inertia", "nonneg"),
                       _quantity_schema("rot_inertia", "nonneg")]
PositiveRotInertia = Annotated[float, _convert("rot_inertia", "pos"),
                               _quantity_schema("rot_inertia", "pos")]
PositiveForce = Annotated[float, _convert("force", "pos"),
                          _quantity_schema("force", "pos")]
PositiveTorque = Annotated[float, _convert("torque", "pos"),
                           _quantity_schema("torque", "pos")]
Position = Annotated[float, _convert("position", "nonneg"),
                     _quantity_schema("position", "nonneg")]
Velocity = Annotated[float, _convert("velocity", "nonneg"),
                     _quantity_schema("velocity", "nonneg")]
PositiveVelocity = Annotated[float, _convert("velocity", "pos"),
                             _quantity_schema("velocity", "pos")]
Acceleration = Annotated[float, _convert("acceleration", "nonneg"),
                         _quantity_schema("acceleration", "nonneg")]
AngleError = Annotated[float, _convert("angle", "nonneg"),
                       _quantity_schema("angle", "nonneg")]
AngularVelocity = Annotated[float, _convert("angular_velocity", "nonneg"),
                            _quantity_schema("angular_velocity", "nonneg")]
AngularAcceleration = Annotated[float, _convert("angular_acceleration", "nonneg"),
                                _quantity_schema("angular_acceleration", "nonneg")]
Angle = Annotated[float, _convert("angle", "nonneg"),
                  _quantity_schema("angle", "nonneg")]
PositiveAngle = Annotated[float, _convert("angle", "pos"),
                          _quantity_schema("angle", "pos")]
SignedForce = Annotated[float, _convert("force", "any"), _quantity_schema("force", "any")]
SignedTorque = Annotated[float, _convert("torque", "any"), _quantity_schema("torque", "any")]
SignedLength = Annotated[float, _convert("length", "any"), _quantity_schema("length", "any")]
SignedAngle = Annotated[float, _convert("angle", "any"),
                        _quantity_schema("angle", "any")]
Length = Annotated[float, _convert("length", "nonneg"),
                   _quantity_schema("length", "nonneg")]
PositiveLength = Annotated[float, _convert("length", "pos"),
                           _quantity_schema("length", "pos")]
Mass = Annotated[float, _convert("mass", "pos"),
                 _quantity_schema("mass", "pos")]
Time = Annotated[float, _convert("time", "nonneg"),
                 _quantity_schema("time", "nonneg")]
PositiveTime = Annotated[float, _convert("time", "pos"),
                         _quantity_schema("time", "pos")]
PositiveFrequency = Annotated[float, _convert("frequency", "pos"),
                              _quantity_schema("frequency", "pos")]
StiffnessSpan = Annotated[float | Span, _convert_span("stiffness", "nonneg"),
                          _span_schema("stiffness", "nonneg")]
DampingSpan = Annotated[float | Span, _convert_span("damping", "nonneg"),
                        _span_schema("damping", "nonneg")]
InertiaSpan = Annotated[float | Span, _convert_span("inertia", "nonneg"),
                        _span_schema("inertia", "nonneg")]
RotStiffnessSpan = Annotated[float | Span, _convert_span("rot_stiffness", "nonneg"),
                             _span_schema("rot_stiffness", "nonneg")]
RotDampingSpan = Annotated[float | Span, _convert_span("rot_damping", "nonneg"),
                           _span_schema("rot_damping", "nonneg")]
RotInertiaSpan = Annotated[float | Span, _convert_span("rot_inertia", "nonneg"),
                           _span_schema("rot_inertia", "nonneg")]
PositiveAngleSpan = Annotated[float | Span, _convert_span("angle", "pos"),
                              _span_schema("angle", "pos")]
LengthSpan = Annotated[float | Span, _convert_span("length", "nonneg"),
                       _span_schema("length", "nonneg")]
NumberSpan = Annotated[float | Span, _convert_span("dimensionless", "nonneg"),
                       _span_schema("dimensionless", "nonneg")]
Number = Annotated[float, _convert("dimensionless", "nonneg"),
                   _quantity_schema("dimensionless", "nonneg")]
PositiveNumber = Annotated[float, _convert("dimensionless", "pos"),
                           _quantity_schema("dimensionless", "pos")]


class StrictModel(BaseModel):
    # A field's docstring is its description in the JSON Schema (`impedtool schema`). The
    # schema takes it from this file's source (spec.schema), not pydantic's
    # use_attribute_docstrings: that inspects each class's source as it is built, 0.1 s of
    # every command's start for what only `impedtool schema` shows.
    model_config = ConfigDict(extra="forbid", frozen=True)


# Per-axis models, each in a translational and a rotational variant (other units), each able
# to say which record of the shared vocabulary it is.

def _percent(value: object) -> float:
    """A percentage: a plain number is percent (``10``), a string may say so (``'10 %'``)."""
    if isinstance(value, bool):
        raise PydanticCustomError("quantity", f"expected a percentage, got {value!r}")
    if isinstance(value, int | float):
        number = float(value)
    elif isinstance(value, str):
        found = _PERCENT.match(value)
        if found is None:
            raise PydanticCustomError(
                "quantity", f"expected a percentage (10 or '10 %'), got {value!r}")
        number = float(found.group(1))
    else:
        raise PydanticCustomError("quantity", f"expected a percentage, got {value!r}")
    if not (number >= 0 and number < 1e6):
        raise PydanticCustomError(
            "quantity", f"expected a percentage from 0 up, got {value!r}")
    return number


_PERCENT = re.compile(r"^\s*\+?(" + _NUMBER + r")\s*(%|percent)?\s*$")
Percent = Annotated[float, BeforeValidator(_percent, json_schema_input_type=float | str),
                    WithJsonSchema({"anyOf": [
                        {"type": "number", "minimum": 0, "exclusiveMaximum": 1e6},
                        {"type": "string", "pattern": _PERCENT.pattern}],
                        "x-unit": "%",
                        "description": "percent: a number (10) or a string ('10 %')"})]


class ResponseCaseBase(StrictModel):
    """Bounds on one step response: its settling time (into ``band`` of the final value), its
    overshoot (percent of the final value), its 10 to 90 % rise time, and how many times it
    may cross the final value from outside the band on one side to outside it on the other
    after its peak. Each is optional; an unbounded one is reported, not judged."""

    settling_time: PositiveTime | None = None
    """The latest time after the step from which the response stays within ``band``."""
    overshoot: Percent | None = None
    """The largest overshoot of the final value, in percent of it."""
    rise_time: PositiveTime | None = None
    """The longest time from 10 % to 90 % of the final value."""
    oscillations: Annotated[int, Field(ge=0, le=10_000, strict=True)] | None = None
    """The most crossings of the final value after the peak, each from outside the band on
    one side to outside it on the other."""
    band: Annotated[Percent, Field(gt=0, lt=100)] = 2.0
    """The settling band, in percent of the final value (2 % by default)."""

    def requirement(self, case: str) -> ResponseRequirement:
        step = getattr(self, "step", None)
        return ResponseRequirement(case, self.settling_time, self.overshoot, self.rise_time,
                                   self.oscillations, self.band, step)


class MotionCaseTranslational(ResponseCaseBase):
    """A step of the commanded position (``step``: its size; the axis's position error by
    default, else 1 m)."""

    step: Annotated[float, _convert("position", "pos"),
                    _quantity_schema("position", "pos")] | None = None
    """The step of the commanded position."""


class MotionCaseRotational(ResponseCaseBase):
    """A step of the commanded angle (``step``: its size; the axis's position error by
    default, else 1 rad)."""

    step: PositiveAngle | None = None
    """The step of the commanded angle."""


class DisturbanceCaseTranslational(ResponseCaseBase):
    """A step of external force on the end-effector (``step``: its size; the axis's force
    limit by default, else 1 N)."""

    step: PositiveForce | None = None
    """The step of external force."""


class DisturbanceCaseRotational(ResponseCaseBase):
    """A step of external torque on the end-effector (``step``: its size; the axis's torque
    limit by default, else 1 N*m)."""

    step: PositiveTorque | None = None
    """The step of external torque."""


class ResponseTranslational(StrictModel):
    """The transient a translational axis needs (report section 2.2.1): ``motion`` (the
    position after a step of the commanded position, free space), ``disturbance`` (the
    position after a step of external force, free space), ``contact`` (the contact force after
    a step of the commanded position into the spec's environment; its peak is also judged
    against the axis's force limit)."""

    motion: MotionCaseTranslational | None = None
    """The position after a step of the commanded position, in free space."""
    disturbance: DisturbanceCaseTranslational | None = None
    """The position after a step of external force, in free space."""
    contact: MotionCaseTranslational | None = None
    """The contact force after a step of the commanded position into the environment."""

    def requirements(self) -> tuple[ResponseRequirement, ...]:
        return tuple(getattr(self, c).requirement(c) for c in RESPONSE_CASES
                     if getattr(self, c) is not None)


class ResponseRotational(StrictModel):
    """As :class:`ResponseTranslational`, in angles and torques."""

    motion: MotionCaseRotational | None = None
    """The angle after a step of the commanded angle, in free space."""
    disturbance: DisturbanceCaseRotational | None = None
    """The angle after a step of external torque, in free space."""
    contact: MotionCaseRotational | None = None
    """The contact torque after a step of the commanded angle into the environment."""

    def requirements(self) -> tuple[ResponseRequirement, ...]:
        return tuple(getattr(self, c).requirement(c) for c in RESPONSE_CASES
                     if getattr(self, c) is not None)


class TaskAxisTranslational(StrictModel):
    """Task bounds on a translational axis: force limit and error bounds (eqs. 4-3 to 4-6)."""

    max_position_error: Position | None = None
    max_velocity_error: Velocity | None = None
    max_acceleration_error: Acceleration | None = None
    force_limit: PositiveForce | None = None
    response: ResponseTranslational | None = None
    """Transient bounds: step responses the design must meet on its loop."""

    def record(self) -> AxisTask:
        return AxisTask(self.force_limit, self.max_position_error, self.max_velocity_error,
                        self.max_acceleration_error,
                        self.response.requirements() if self.response else ())


class TaskAxisRotational(StrictModel):
    """Task bounds on a rotational axis: torque limit and angular error bounds."""

    max_position_error: AngleError | None = None
    max_velocity_error: AngularVelocity | None = None
    max_acceleration_error: AngularAcceleration | None = None
    force_limit: PositiveTorque | None = None
    response: ResponseRotational | None = None
    """Transient bounds: step responses the design must meet on its loop."""

    def record(self) -> AxisTask:
        return AxisTask(self.force_limit, self.max_position_error, self.max_velocity_error,
                        self.max_acceleration_error,
                        self.response.requirements() if self.response else ())


class SecondOrderTranslational(StrictModel):
    """K, B, J of one axis: an impedance design, a manipulator's or an environment's."""

    stiffness: Stiffness | None = None
    damping: Damping | None = None
    inertia: Inertia | None = None

    def record(self) -> Impedance:
        return Impedance(self.stiffness, self.damping, self.inertia)


class SecondOrderRotational(StrictModel):
    """K, B, J of one rotational axis (N*m/rad, N*m*s/rad, kg*m^2)."""

    stiffness: RotStiffness | None = None
    damping: RotDamping | None = None
    inertia: RotInertia | None = None

    def record(self) -> Impedance:
        return Impedance(self.stiffness, self.damping, self.inertia)


class EndEffectorAxisTranslational(StrictModel):
    """Design options on a translational axis: a compliant element between force sensor and
    environment, and inertia added outboard of the sensor."""

    series_stiffness: PositiveStiffness | None = None
    added_inertia: Inertia | None = None


class EndEffectorAxisRotational(StrictModel):
    """Design options on a rotational axis: series compliance and added inertia."""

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
                # Attributes, not model_dump(): a Span must stay a Span, not become a dict.
                set_here = {k: getattr(own, k) for k in type(own).model_fields
                            if getattr(own, k) is not None}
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
    """Per-axis task bounds: force limit and the largest position, velocity and acceleration errors."""

    def tasks(self) -> dict[Axis, AxisTask]:
        return self.records(lambda v: v.record())


class SecondOrderAxes(Axes[SecondOrderTranslational, SecondOrderRotational]):
    def impedances(self) -> dict[Axis, Impedance]:
        return self.records(lambda v: v.record())


class ImpedanceAxes(SecondOrderAxes):
    """The impedance design Z = K + B s + J s^2 per axis."""


class ManipulatorAxes(SecondOrderAxes):
    """Closed-loop position dynamics Km/(Jm s^2 + Bm s + Km) per axis."""


class EnvironmentTranslational(StrictModel):
    """Ke, Be, Je of one axis of the environment; each may be a range (LO..HI) where it is
    known only roughly: `design` judges every end."""

    stiffness: StiffnessSpan | None = None
    damping: DampingSpan | None = None
    inertia: InertiaSpan | None = None


class EnvironmentRotational(StrictModel):
    """Ke, Be, Je of one rotational axis of the environment (N*m/rad, N*m*s/rad, kg*m^2),
    each a value or a range."""

    stiffness: RotStiffnessSpan | None = None
    damping: RotDampingSpan | None = None
    inertia: RotInertiaSpan | None = None


class EnvironmentAxes(Axes[EnvironmentTranslational, EnvironmentRotational]):
    """Environment impedance Ze = Je s^2 + Be s + Ke per axis, values or ranges."""

    def values(self) -> dict[Axis, dict[str, float | Span]]:
        """Each axis's given stiffness, damping and inertia (a float, or a Span)."""
        return self.records(lambda v: {k: getattr(v, k) for k in type(v).model_fields
                                       if getattr(v, k) is not None})


class EndEffectorAxes(Axes[EndEffectorAxisTranslational, EndEffectorAxisRotational]):
    """Design options at the end-effector, per axis."""

    pass


class Insertion(StrictModel):
    """Chamfered planar insertion (report section 4.1.2, figure 4-2)."""

    insertion_axis: Literal["x", "y", "z"] = "z"
    lateral_axis: Literal["x", "y", "z"] = "y"
    chamfer_angle: Annotated[float | Span, _convert_span("angle", "pos"),
                             _span_schema("angle", "pos", below=math.pi / 2)]
    """Angle between the chamfer face and the insertion axis (a value, or a range LO..HI);
    below 90 deg."""
    friction: NumberSpan
    """Coulomb friction between peg and chamfer (a value, or a range such as 0.2..0.5). Required:
    friction decides jamming, so it is never guessed; write 0 for a frictionless model."""
    lateral_misalignment: LengthSpan
    chamfer_end_depth: LengthSpan
    slot_end_depth: LengthSpan
    reference_final_depth: LengthSpan


class Task(StrictModel):
    """The task: force and torque limits, per-axis error bounds, and the insertion geometry."""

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
    """What `stability` and `check` require of the design: margins, and the dampings of the table."""

    required_stiffness_margin: PositiveNumber | None = None
    required_delay_margin: Time | None = None
    damping: list[PositiveDamping] | None = None


class Coupling(StrictModel):
    """The structure joining the two arms: its stiffness and damping (figure 5-7)."""

    stiffness: PositiveStiffness
    damping: Damping = 0.0


class SecondArm(StrictModel):
    """The dual arm's second arm: its manipulator model and, to fix it, its impedance."""

    manipulator: Manipulator | None = None
    impedance: ImpedanceAxes | None = None


class DualArm(StrictModel):
    """Two arms holding one object (section 5.1.2): the coupling and the second arm."""

    coupling: Coupling
    second_arm: SecondArm = Field(default_factory=SecondArm)


class Controller(StrictModel):
    """The impedance controller as it runs. ``architecture``: position-based (the report's
    loop: the sensed force drives the impedance filter 1/(B s + K), whose output offsets a
    position servo), torque-based (franka, KUKA iiwa: a commanded wrench K (x_ref - x) - D v
    on the arm's Cartesian inertia, ``manipulator.axes.<axis>.inertia``) or admittance
    (ros2_controllers' admittance_controller: the filtered wrench integrated through the mass
    ``impedance.<axis>.inertia``, damping and stiffness once per update, the result commanded
    to the position servo). ``sample_period``: the digital controller's period (absent:
    continuous time; the admittance controller is always digital). ``filter``: how the
    position-based filter is discretised, backward-euler (default) or tustin."""

    architecture: Literal["position-based", "torque-based", "admittance"] = "position-based"
    sample_period: PositiveTime | None = None
    filter: Literal["backward-euler", "tustin"] | None = None
    """How the position-based impedance filter is discretised: backward-euler (the default) or
    tustin."""
    filter_coefficient: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] | None = None
    """The admittance controller's wrench filter (``ft_sensor.filter_coefficient``):
    F_f = alpha F + (1 - alpha) F_f each update; admittance_controller's default 0.05 when
    absent."""


class ExportTarget(StrictModel):
    """The controller the design is exported to, and its update rate: `check` judges the
    exported parameters at that rate."""

    target: Literal["ros2-admittance", "iiwa", "franka", "crisp"]
    rate: PositiveFrequency | None = None


class Verification(StrictModel):
    """How closely a measured impedance must match the spec's (`verify`, `check`)."""

    magnitude_tolerance_db: float | None = Field(default=3.0, ge=0, allow_inf_nan=False)
    """Largest |Z| departure from the spec over the coherent band (dB)."""
    phase_tolerance: Angle | None = None
    parameter_tolerance_percent: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    """Largest departure of each fitted parameter from the spec's (percent)."""
    coherence_threshold: float = Field(default=0.9, gt=0, lt=1, allow_inf_nan=False)
    excitation: Literal["force", "position"] = "force"
    measurements: list[str] | None = None
    """Measurement files (CSV or NPZ), relative to the spec file."""
    model: Literal["K,B", "K,B,T", "K,B,J", "K,B,J,T"] | None = None
    """The parameters fitted (as `verify --model`); unset, the model selection chooses."""


class Peg(StrictModel):
    """The simulated peg: width, length, mass and rotational inertia."""

    width: PositiveLength = 0.02
    length: PositiveLength = 0.08
    mass: Mass = 0.5
    rotational_inertia: PositiveRotInertia = 3e-4


class Contact(StrictModel):
    """The contact model of the simulated peg and hole: normal stiffness and damping. Unset, the
    spec's environment on the insertion axis is the contact (the defaults where it has none)."""

    stiffness: PositiveStiffness = 1e5
    damping: Damping = 20.0


class AppliedLoad(StrictModel):
    """A constant load on the peg at its tip, beside the impedance's: Whitney's setting of a peg
    pushed by given forces (with a zero impedance, the loads alone)."""

    lateral: SignedForce = 0.0
    """Positive pushes the peg's tip along +lateral."""
    insertion: SignedForce = 0.0
    """Positive pushes the peg into the slot."""
    moment: SignedTorque = 0.0
    """Positive turns the lateral axis toward the insertion axis (the tilt's sense)."""


class InitialPose(StrictModel):
    """Where the peg starts instead of the reference's start: its tip's centre and its tilt."""

    lateral: SignedLength
    """From the slot's axis."""
    depth: SignedLength
    """Below the top of the chamfer (negative: above it)."""
    tilt: SignedAngle = 0.0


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
    manipulator_loop: bool | None = None
    """Simulate the impedance as the spec's manipulator and controller run it (the arm's
    dynamics, the controller's architecture and sample period, the delay; chapter 5); false
    simulates the ideal impedance instead. Unset: the loop wherever the spec has a manipulator
    with an inertia on the insertion axis."""
    applied: AppliedLoad | None = None
    initial_pose: InitialPose | None = None


MAX_CONFIGURATIONS = 10_000
"""Poses of a workspace: bounded before any work (each costs about 3 ms per axis on a core: at
most a minute or two on two cores, with a progress bar)."""
MAX_REGION_POINTS = 1000
"""Positions of a workspace region, each solved by inverse kinematics (a few ms each)."""


class JointServo(StrictModel):
    """A joint's position servo (the position-based architecture): tau = Kp (q_cmd - q) - Kd
    qdot, gravity held."""

    stiffness: PositiveRotStiffness
    """Kp (N*m/rad; N/m for a slide joint)."""
    damping: RotDamping = 0.0
    """Kd (N*m*s/rad; N*s/m for a slide joint)."""


def _joint_position(value: object) -> tuple[float, str | None]:
    """A joint's position: a length (a slide joint) or an angle (a hinge), with the dimension
    it was written in so that the robot layer can check it against the joint's type (a plain
    number is SI either way: m or rad)."""
    if isinstance(value, bool):
        raise PydanticCustomError("quantity", f"expected a joint position, got {value!r}")
    if isinstance(value, int | float):
        if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
            raise PydanticCustomError("quantity", f"expected a finite joint position, got "
                                                  f"{value!r}")
        return float(value), None
    for dimension in ("length", "angle"):
        try:
            return to_si(value, KINDS[dimension]), dimension
        except QuantityError:
            continue
    raise PydanticCustomError("quantity", (
        f"expected a joint position: a length for a slide joint ('0.04 m') or an angle for a "
        f"hinge ('30 deg'), got {value!r}"))


JointPosition = Annotated[tuple[float, str | None],
                          BeforeValidator(_joint_position, json_schema_input_type=float | str),
                          WithJsonSchema({"anyOf": [{"type": "number"}, {"type": "string"}],
                                          "description": "a length (slide joint) or an angle "
                                                         "(hinge joint), e.g. '0.04 m'"})]


class RobotJoint(StrictModel):
    """One joint of the robot's model, by the model's joint name."""

    torque_limit: PositiveTorque | None = None
    """A hinge joint's torque limit (N*m); default the model's effort limit."""
    force_limit: PositiveForce | None = None
    """A slide joint's force limit (N); default the model's effort limit."""
    locked: JointPosition | None = None
    """Hold the joint still at this position (m for a slide joint, rad for a hinge). Joints
    off the path from the base to the end-effector (a gripper's fingers) are locked without
    it, at their value in configurations that list every joint, else at the model's qpos0;
    a locked joint takes no limit, friction or servo."""
    friction: RotDamping | None = None
    """Viscous friction (N*m*s/rad; N*s/m for a slide joint); default the model's joint damping."""
    servo: JointServo | None = None
    """The joint's position loop, which the position-based architecture commands (each joint
    needs one there)."""


class TaskFrame(StrictModel):
    """The task axes' orientation relative to the robot's base."""

    rpy: tuple[SignedAngle, SignedAngle, SignedAngle] = (0.0, 0.0, 0.0)
    """Roll, pitch, yaw about the base's fixed x, y, z (URDF's convention): R = Rz Ry Rx."""


GridCount = Annotated[int, Field(ge=1, le=1000, strict=True)]


class Region(StrictModel):
    """A box of end-effector positions at one orientation, each solved for the joints by
    inverse kinematics (damped least squares within the joints' ranges, from the neighbour's
    solution and from ``seed``, the nearer to ``seed`` kept; then from 32 fixed starts)."""

    low: tuple[SignedLength, SignedLength, SignedLength]
    """The box's lowest corner in the base frame (m)."""
    high: tuple[SignedLength, SignedLength, SignedLength]
    """The box's highest corner in the base frame (m)."""
    points: tuple[GridCount, GridCount, GridCount] = (2, 2, 2)
    """Grid points along x, y, z (1: the low end only)."""
    rpy: tuple[SignedAngle, SignedAngle, SignedAngle] | None = None
    """The end-effector's orientation in the base frame: roll, pitch, yaw (R = Rz Ry Rx);
    omitted, the orientation is free (the position alone is solved for)."""
    seed: list[SignedAngle] | None = None
    """The joints the first solve starts from (default: the first configuration)."""


class Workspace(StrictModel):
    """The poses of the task: joint vectors, and a region of positions solved for them."""

    configurations: Annotated[list[list[SignedAngle]],
                              Field(min_length=1, max_length=MAX_CONFIGURATIONS)] | None = None
    """Joint positions (rad; m for a slide joint), one list per pose, in the model's joint
    order."""
    region: Region | None = None
    nominal: Annotated[int, Field(ge=0, strict=True)] = 0
    """The pose whose per-axis values the single-loop commands use (derive's responses,
    export, simulate's peg): its index among the configurations, then the region's points in
    order (x fastest, then y, then z)."""


class Robot(StrictModel):
    """The arm's own model: a URDF or MJCF file, its end-effector and the task's workspace."""

    model: str = Field(min_length=1)
    """The URDF or MJCF file, relative to this spec (inside its project, as measurements)."""
    end_effector: str = Field(min_length=1)
    """The site, body or link whose pose the task axes describe."""
    task_frame: TaskFrame | None = None
    """The task axes' orientation in the base frame (default: the base's own axes)."""
    joints: dict[str, RobotJoint] | None = None
    """Per joint, by the model's joint name: its torque limit and viscous friction."""
    workspace: Workspace
    """The poses of the task, at each of which the design is judged."""


class Spec(StrictModel):
    """One spec file: a task, a proposed impedance design, and the models it is judged with."""

    name: str = Field(min_length=1)
    """The spec's name, as reports show it."""
    description: str | None = None
    """Free text for people."""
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
    robot: Robot | None = None
