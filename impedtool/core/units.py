"""Physical quantities at the input boundary: one pint registry for the application.

Spec values are either plain numbers, taken as SI, or strings that pint parses
("0.62 N/cm", "50 lbf/in", "45 deg"). :func:`to_si` checks the dimension and
returns the SI magnitude as a float; nothing past the spec loader sees pint.
Angles are dimensionless in pint, so rotational quantities are checked by their
force, length, mass and time dimensions only ("N*m/rad" is a torque per angle).
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from impedtool.core.errors import excerpt


@dataclass(frozen=True)
class Kind:
    """A kind of quantity: its name for messages and its SI unit (which fixes its dimension)."""

    name: str
    si_unit: str

    def describe(self) -> str:
        return self.name


# Translational and rotational variants of the per-axis kinds.
KINDS: dict[str, Kind] = {
    "stiffness": Kind("a stiffness (force/length)", "N/m"),
    "damping": Kind("a damping (force*time/length)", "N*s/m"),
    "inertia": Kind("a mass", "kg"),
    "force": Kind("a force", "N"),
    "position": Kind("a length", "m"),
    "velocity": Kind("a velocity (length/time)", "m/s"),
    "acceleration": Kind("an acceleration (length/time^2)", "m/s^2"),
    "rot_stiffness": Kind("a rotational stiffness (torque/angle)", "N*m/rad"),
    "rot_damping": Kind("a rotational damping (torque*time/angle)", "N*m*s/rad"),
    "rot_inertia": Kind("a rotational inertia (mass*length^2)", "kg*m^2"),
    "torque": Kind("a torque (force*length)", "N*m"),
    "angle": Kind("an angle", "rad"),
    "angular_velocity": Kind("an angular velocity (angle/time)", "rad/s"),
    "angular_acceleration": Kind("an angular acceleration (angle/time^2)", "rad/s^2"),
    "time": Kind("a time", "s"),
    "frequency": Kind("a frequency (rate)", "Hz"),
    "length": Kind("a length", "m"),
    "mass": Kind("a mass", "kg"),
    "dimensionless": Kind("a plain number", "1"),
}

ROTATIONAL_KIND = {
    "stiffness": "rot_stiffness",
    "damping": "rot_damping",
    "inertia": "rot_inertia",
    "force": "torque",
    "position": "angle",
    "velocity": "angular_velocity",
    "acceleration": "angular_acceleration",
}
"""Which kind a translational per-axis quantity becomes on a rotational axis."""


class QuantityError(ValueError):
    """A value is not a quantity of the expected kind; the message says what was found."""


PINT_OPTIONAL = ("babel", "dask", "scipy", "uncertainties")
"""Packages pint imports at its own import when they are installed, for features impedtool does
not use (locale formatting, dask arrays of quantities, nothing at all of scipy's, uncertain
magnitudes); with dask, babel and scipy present that is about 0.15 s of every command's start
(`python -X importtime`), and a continuous-time analysis needs no scipy."""


def _import_pint() -> Any:
    """pint, imported with its optional packages hidden from it (each that is not imported
    yet), then visible again: impedtool's own use of dask (Monte-Carlo's ``--scheduler``) and
    scipy imports them as usual afterwards."""
    hidden = [name for name in PINT_OPTIONAL if name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None  # type: ignore[assignment]  # import and find_spec say absent
    try:
        import pint
    finally:
        for name in hidden:
            if sys.modules.get(name, False) is None:
                del sys.modules[name]
    return pint


@lru_cache(maxsize=1)
def registry() -> Any:
    """The application's single pint UnitRegistry (built on first use: pint is slow to load)."""
    pint = _import_pint()

    try:
        # pint's own on-disk cache of its parsed definitions makes a start about 0.2 s faster.
        ureg: Any = pint.UnitRegistry(autoconvert_offset_to_baseunit=True, cache_folder=":auto:")
    except OSError:
        ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    # Users of the report write "Nt" for newtons; accept it.
    ureg.define("Nt = newton")
    return ureg


_ANGLES = {"radian": 1.0, "degree": 1.0, "arcminute": 1.0, "arcsecond": 1.0, "turn": 1.0,
           "revolution": 1.0, "gradian": 1.0}


@dataclass(frozen=True)
class Parsed:
    """What pint made of a text: the SI magnitude, the dimensions (sorted (name, power) pairs:
    pint's dimensionality), the power of angle units, and whether it had no unit at all."""

    magnitude: float
    dimensions: tuple[tuple[str, float], ...]
    angle_power: float
    unitless: bool


def _pint_parse(text: str) -> Parsed:
    ureg = registry()
    quantity = ureg.Quantity(text)
    base = quantity.to_base_units()
    units = dict(quantity.unit_items())
    angle = sum(power for name, power in units.items() if name in _ANGLES)
    dimensions = tuple(sorted((str(k), float(v)) for k, v in quantity.dimensionality.items()))
    return Parsed(float(base.magnitude), dimensions, float(angle), not units)


@lru_cache(maxsize=4096)
def _parse(text: str) -> Parsed:
    return _pint_parse(text)


@lru_cache(maxsize=64)
def _angle_power(unit: str) -> float:
    if unit == "1":
        return 0.0
    return _parse(f"1 {unit}").angle_power


@lru_cache(maxsize=64)
def _dimensions(unit: str) -> tuple[tuple[str, float], ...]:
    if unit == "1":
        return ()
    return _parse(f"1 {unit}").dimensions


MAX_MAGNITUDE = 1e15
"""The largest |value| in SI units a quantity may have: the analyses raise values to the sixth
power and beyond, which overflows floats near 1e300; no manipulator quantity comes near 1e15."""
MIN_MAGNITUDE = 1.0 / MAX_MAGNITUDE
"""The smallest nonzero |value| in SI units: the analyses divide by errors and stiffnesses
(K_max = F / dx), so a value below it would give a bound beyond MAX_MAGNITUDE, or infinity for
a denormal (1e-320 m); no manipulator quantity comes near 1e-15 in SI."""
MAX_EXPONENT = 12
"""Unit expressions may raise to powers up to this; pint evaluates '10**10**10' exactly, for
minutes, so anything beyond is refused before pint sees it."""
_POWER = re.compile(r"(\*\*|\^)\s*\(?\s*([-+]?[\d.]+)")
_TOWER = re.compile(r"(\*\*|\^)\s*\(?\s*[-+]?[\d.]+\s*\)?\s*(\*\*|\^)")
_HYPHENATED = re.compile(r"(?<=[A-Za-z])-(?=[A-Za-z])")
"""'Nt-sec' as the report writes units: a product."""
_LEADING_ZERO = re.compile(r"^[-+]?0\d")
_NUMBER_START = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")


def _refuse_text(text: str, kind: Kind, value: object) -> None:
    """Forms that pint would read as something other than the user meant, or slowly."""
    shown = _excerpt(value)
    if "\u2212" in text:
        raise QuantityError(f"expected {kind.describe()}, got {shown} (it has a Unicode minus "
                            "sign U+2212; write '-')")
    if "," in text:
        raise QuantityError(f"expected {kind.describe()}, got {shown} (a comma is not a decimal "
                            "point or a thousands separator here; write 1.5, not 1,5)")
    if _LEADING_ZERO.match(text):
        raise QuantityError(f"expected {kind.describe()}, got {shown} (a leading zero: YAML 1.1 "
                            "reads it as octal; write the number without it)")
    powers = _POWER.findall(text)
    if any(abs(float(p)) > MAX_EXPONENT for _, p in powers if p.replace(".", "", 1).lstrip(
            "+-").isdigit()) or _TOWER.search(text):
        raise QuantityError(f"expected {kind.describe()}, got {shown} (powers above "
                            f"{MAX_EXPONENT}, or powers of powers, are refused)")


def _excerpt(value: object) -> str:
    return excerpt(repr(value), 40)


def to_si(value: object, kind: Kind) -> float:
    """Convert a spec value to the SI magnitude of ``kind``.

    Parameters
    ----------
    value : int, float or str
        A plain number (already SI) or a string with units.
    kind : Kind
        What the value must be.

    Returns
    -------
    float
        The magnitude in ``kind.si_unit``; always finite.

    Raises
    ------
    QuantityError
        When the value is not a number or a string, does not parse, has another
        dimension, or is not finite.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise QuantityError(f"expected {kind.describe()}, got {_show(value)}")
    if isinstance(value, (int, float)):
        try:
            magnitude = float(value)
        except OverflowError:
            raise QuantityError(f"expected {kind.describe()}, got an integer of "
                                f"{len(str(abs(value)))} digits (too large for a float)") from None
    else:
        text = value.strip()
        if not text:
            raise QuantityError(f"expected {kind.describe()}, got an empty string")
        if len(text) > 200:
            raise QuantityError(f"expected {kind.describe()}, got a string of {len(text)} "
                                "characters")
        _refuse_text(text, kind, value)
        text = _HYPHENATED.sub("*", text)
        try:
            parsed = _parse(text)
        except Exception as exc:  # noqa: BLE001 - pint raises many unrelated types on bad text
            raise QuantityError(
                f"expected {kind.describe()}, got {_excerpt(value)} ({_pint_reason(exc)})"
            ) from None
        magnitude = parsed.magnitude
        if parsed.dimensions != _dimensions(kind.si_unit):
            raise QuantityError(f"expected {kind.describe()}, got {_excerpt(value)}")
        if kind.si_unit == "1" and not parsed.unitless:
            raise QuantityError(f"expected {kind.describe()}, got {_excerpt(value)} (a plain "
                                "number takes no unit)")
        # pint takes angles as dimensionless: check them apart.
        if parsed.angle_power != _angle_power(kind.si_unit):
            raise QuantityError(f"expected {kind.describe()} ({kind.si_unit}), got "
                                f"{_excerpt(value)} (its angle units do not match)")
        number = _NUMBER_START.match(text)
        if magnitude == 0 and number and float(number.group(1)) == 0 and any(
                c in "123456789" for c in number.group(1).split("e")[0].split("E")[0]):
            raise QuantityError(f"expected {kind.describe()}, got {_excerpt(value)} (it is "
                                "smaller than the smallest float and would read as 0)")
    if not math.isfinite(magnitude):
        raise QuantityError(f"expected {kind.describe()}, got {_show(value)} (not finite)")
    if abs(magnitude) > MAX_MAGNITUDE:
        raise QuantityError(f"expected {kind.describe()}, got {_excerpt(value)} ({magnitude:.3g} "
                            f"{kind.si_unit}: beyond the {MAX_MAGNITUDE:g} in SI units that the "
                            "analyses compute with)")
    if magnitude != 0 and abs(magnitude) < MIN_MAGNITUDE:
        raise QuantityError(f"expected {kind.describe()}, got {_excerpt(value)} ({magnitude:.3g} "
                            f"{kind.si_unit}: below the {MIN_MAGNITUDE:g} in SI units that the "
                            "analyses compute with; 0 if it is meant to be none)")
    return magnitude


def _pint_reason(exc: Exception) -> str:
    text = str(exc).strip()
    if type(exc).__name__ == "UndefinedUnitError":
        return f"unknown unit: {text}"
    return text.splitlines()[0] if text else type(exc).__name__


def _show(value: object) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, (dict, list)):
        return f"a {'mapping' if isinstance(value, dict) else 'list'}"
    return repr(value)
