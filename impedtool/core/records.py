"""The vocabulary every layer shares: axes, impedances, arms, environments, tasks, geometry.

Each concept is defined once here, in SI units, and used by the spec loader, the analyses,
the exports and the simulation alike. Records are frozen dataclasses; nothing here imports
numpy, pint, pydantic, typer or rich.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING, ClassVar, TypeVar

from impedtool.core.jsonfields import figure_data

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


@dataclass(frozen=True)
class AxisUnits:
    """The SI units of the per-axis quantities of one kind of axis, as a person reads them."""

    stiffness: str
    damping: str
    inertia: str
    force: str
    position: str
    velocity: str
    acceleration: str
    force_name: str
    """'force' or 'torque'."""


TRANSLATIONAL_UNITS = AxisUnits("N/m", "N*s/m", "kg", "N", "m", "m/s", "m/s^2", "force")
ROTATIONAL_UNITS = AxisUnits("N*m/rad", "N*m*s/rad", "kg*m^2", "N*m", "rad", "rad/s", "rad/s^2",
                             "torque")


class Axis(StrEnum):
    """A Cartesian axis of the end-effector; ``rx ry rz`` are rotations about x, y, z."""

    X = "x"
    Y = "y"
    Z = "z"
    RX = "rx"
    RY = "ry"
    RZ = "rz"

    @property
    def rotational(self) -> bool:
        return self in ROTATIONAL_AXES

    @property
    def units(self) -> AxisUnits:
        return ROTATIONAL_UNITS if self.rotational else TRANSLATIONAL_UNITS

    @classmethod
    def parse(cls, name: str) -> Axis | None:
        """The axis called ``name``, or None when there is none."""
        try:
            return cls(name)
        except ValueError:
            return None


TRANSLATIONAL_AXES: tuple[Axis, ...] = (Axis.X, Axis.Y, Axis.Z)
ROTATIONAL_AXES: tuple[Axis, ...] = (Axis.RX, Axis.RY, Axis.RZ)
AXES: tuple[Axis, ...] = TRANSLATIONAL_AXES + ROTATIONAL_AXES
AXIS_GROUPS: dict[str, tuple[Axis, ...]] = {"translational": TRANSLATIONAL_AXES,
                                            "rotational": ROTATIONAL_AXES}
ROTATION_OF_PLANE: dict[frozenset[Axis], Axis] = {
    frozenset((Axis.Y, Axis.Z)): Axis.RX, frozenset((Axis.X, Axis.Z)): Axis.RY,
    frozenset((Axis.X, Axis.Y)): Axis.RZ}
"""The rotation normal to a plane of two translational axes."""


@dataclass(frozen=True)
class Impedance:
    """Z = K + B s + J s^2 along one axis (SI); None where a design leaves a term unset."""

    stiffness: float | None = None
    damping: float | None = None
    inertia: float | None = None

    @property
    def k(self) -> float:
        return self.stiffness or 0.0

    @property
    def b(self) -> float:
        return self.damping or 0.0

    @property
    def j(self) -> float:
        return self.inertia or 0.0

    def filled(self) -> Impedance:
        """The same impedance with unset terms as 0."""
        return Impedance(self.k, self.b, self.j)


@dataclass(frozen=True)
class Span:
    """An uncertain parameter known only to lie in [low, high] (SI): the report's friction
    "very dependent on the surface finish", its slot angle "known to about 4 deg" (section
    4.1.2). `design` meets every constraint at the worst end of each span."""

    low: float
    high: float

    def ends(self) -> tuple[float, float]:
        return (self.low, self.high)


RecordT = TypeVar("RecordT", bound="DataclassInstance")


def span_corners(base: RecordT, spans: dict[str, Span]) -> list[tuple[RecordT, dict[str, str]]]:
    """``base`` (a frozen record) at every corner of the ranged fields ``spans`` (2^n of them),
    each with which end ('min' or 'max') of each range it takes."""
    names = sorted(spans)
    out = []
    for ends in itertools.product((0, 1), repeat=len(names)):
        changes = {n: spans[n].ends()[e] for n, e in zip(names, ends, strict=True)}
        out.append((replace(base, **changes),
                    {n: ("max" if e else "min") for n, e in zip(names, ends, strict=True)}))
    return out


RESPONSE_CASES: tuple[str, ...] = ("motion", "disturbance", "contact")
"""The step responses a task can bound (report section 2.2.1's dynamic requirements):
motion, the end-effector position after a step of the commanded position in free space;
disturbance, the position after a step of external force in free space; contact, the contact
force after a step of the commanded position into the environment."""


@dataclass(frozen=True)
class ResponseRequirement:
    """Bounds on one step response of one axis (SI, the overshoot and band in percent; None
    where not bounded)."""

    case: str
    settling_time: float | None = None
    overshoot: float | None = None
    """Percent of the final value."""
    rise_time: float | None = None
    """10 % to 90 % of the final value."""
    oscillations: int | None = None
    """The most crossings of the final value, from outside the band on one side to outside it
    on the other, after the peak."""
    band: float = 2.0
    """The settling band, percent of the final value."""
    step: float | None = None
    """The step's size: m or rad (motion, contact), N or N*m (disturbance); None: the case's
    default (see `impedtool.analysis.response`)."""


@dataclass(frozen=True)
class AxisTask:
    """Force limit and worst-case errors along one axis (SI; None where not given)."""

    force_limit: float | None
    max_position_error: float | None = None
    max_velocity_error: float | None = None
    max_acceleration_error: float | None = None
    response: tuple[ResponseRequirement, ...] = field(default=(), metadata={"json": "skip"})
    """The transient bounds (judged and reported by `impedtool.analysis.response`)."""


@dataclass(frozen=True)
class ArmDynamics:
    """Closed-loop position dynamics Km/(Jm s^2 + Bm s + Km) of one axis, and its delay (SI)."""

    inertia: float
    damping: float
    stiffness: float
    delay: float = 0.0


@dataclass(frozen=True)
class Environment:
    """Environment impedance Ze = Je s^2 + Be s + Ke (SI)."""

    inertia: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0


@dataclass(frozen=True)
class EndEffectorOptions:
    """Design options at the end-effector: a compliant element between force sensor and
    environment, and inertia added outboard of the sensor (section 5.1.1)."""

    series_stiffness: float | None = None
    added_inertia: float = 0.0


@dataclass(frozen=True)
class InsertionGeometry:
    """Chamfered planar insertion, report figure 4-2 (lengths in m, angle in rad).

    ``chamfer_angle`` is the angle between the chamfer face and the insertion axis.
    """

    chamfer_angle: float
    friction: float
    lateral_misalignment: float
    chamfer_end_depth: float
    slot_end_depth: float
    reference_final_depth: float
    json_properties: ClassVar[tuple[str, ...]] = ("chamfer_angle_deg",)

    @property
    def geometry_factor(self) -> float:
        """Y_mis / (Z_R(t_f) - Z_D): the 0.684 of eq. 4-18 for the report's example."""
        return self.lateral_misalignment / (self.reference_final_depth - self.chamfer_end_depth)

    @property
    def chamfer_angle_deg(self) -> float:
        return math.degrees(self.chamfer_angle)


@dataclass(frozen=True)
class InsertionAxes:
    """Which axes an insertion uses: along the slot, across it, and the rotation in its plane."""

    insertion: Axis
    lateral: Axis
    json_properties: ClassVar[tuple[str, ...]] = ("rotation",)

    @property
    def rotation(self) -> Axis:
        return ROTATION_OF_PLANE[frozenset((self.insertion, self.lateral))]


@dataclass(frozen=True)
class TaskDesign:
    """A task and a proposed design, per axis (SI), with the values the spec left to defaults."""

    task: dict[Axis, AxisTask]
    impedance: dict[Axis, Impedance]
    insertion: InsertionGeometry | None
    inferred: dict[str, str]
    """``axis.field`` -> the spec key it was taken from, for values the user did not set."""
    insertion_axes: InsertionAxes | None = figure_data()
    insertion_ranges: dict[str, Span] = field(default_factory=dict)
    """The insertion's fields given as ranges; ``insertion`` holds their low ends, and the
    analyses judge each condition at its worst end."""


FILTERS: tuple[str, ...] = ("backward-euler", "tustin")
"""How a digital controller discretises the impedance filter 1/(B s + K)."""
ARCHITECTURES: tuple[str, ...] = ("position-based", "torque-based", "admittance")
"""position-based: the report's loop (a force-driven impedance filter commanding a position
servo); torque-based: a commanded wrench K (x_ref - x) - D v on the arm's Cartesian inertia
(franka, KUKA iiwa)."""


@dataclass(frozen=True)
class Controller:
    """The impedance controller as it runs: its architecture, and for a digital controller its
    sample period (s) and filter discretisation; ``sample_period`` None is continuous time."""

    architecture: str = "position-based"
    sample_period: float | None = None
    filter: str = "backward-euler"
    filter_coefficient: float = 0.05
    """The admittance controller's wrench filter coefficient (admittance_controller's default
    0.05)."""

    @property
    def sampled(self) -> bool:
        return self.sample_period is not None

    @property
    def torque_based(self) -> bool:
        return self.architecture == "torque-based"

    @property
    def admittance(self) -> bool:
        return self.architecture == "admittance"


@dataclass(frozen=True)
class ContactLoop:
    """One arm on one axis in contact with its environment: the single-arm loop of figure 5-4
    (position-based), or a torque-controlled arm's Cartesian impedance loop (torque-based)."""

    arm: ArmDynamics
    environment: Environment
    end_effector: EndEffectorOptions = EndEffectorOptions()
    controller: Controller = Controller()
    admittance_mass: float = 0.0
    """The admittance controller's mass on this axis (the design's J; the admittance
    architecture only)."""

    @property
    def sensed_environment(self) -> Environment:
        """The environment as the force sensor sees it at zero delay (added inertia included)."""
        e = self.environment
        return Environment(e.inertia + self.end_effector.added_inertia, e.damping, e.stiffness)


@dataclass(frozen=True)
class DualArmLoop:
    """Two arms on one axis joined by a spring-damper (figure 5-7); arm 2's impedance fixed,
    or None for both arms at the same (B, K)."""

    arm1: ArmDynamics
    arm2: ArmDynamics
    coupling: Environment
    second_impedance: Impedance | None


@dataclass(frozen=True)
class Tolerances:
    """How closely a measured impedance must match the design (spec `verification`)."""

    magnitude_db: float | None = 3.0
    phase_deg: float | None = None
    parameter_percent: float | None = None
    coherence_threshold: float = 0.9


@dataclass(frozen=True)
class WorkspaceRegion:
    """A box of end-effector positions (m, the base frame) at one orientation, to be solved
    for the joints."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]
    points: tuple[int, int, int]
    rotation: tuple[float, ...] | None
    """The end-effector's orientation in the base frame, 3 x 3 row-major (None: free)."""
    seed: tuple[float, ...] | None = None

    def positions(self) -> list[tuple[float, float, float]]:
        """The grid's points, x fastest, then y, then z."""
        axes = [[lo + (hi - lo) * i / (n - 1) if n > 1 else lo for i in range(n)]
                for lo, hi, n in zip(self.low, self.high, self.points, strict=True)]
        return [(x, y, z) for z in axes[2] for y in axes[1] for x in axes[0]]


@dataclass(frozen=True)
class RobotSetup:
    """The spec's `robot`: the arm's own model, its end-effector, the task frame and the
    workspace of the task (SI; joint names as the model's)."""

    model: str
    """The URDF or MJCF file (an absolute path, resolved against the spec)."""
    end_effector: str
    """The site, body or link whose pose the task axes describe."""
    task_rotation: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    """The task axes in the base frame: a 3 x 3 rotation, row-major, its columns the task's
    x, y, z."""
    torque_limits: tuple[tuple[str, float], ...] = ()
    """(hinge joint, N*m) where the spec gives one (else the model's effort limit)."""
    force_limits: tuple[tuple[str, float], ...] = ()
    """(slide joint, N) where the spec gives one (else the model's effort limit)."""
    locked: tuple[tuple[str, float, str | None], ...] = ()
    """(joint, position, its dimension as written: 'length', 'angle' or None for a plain SI
    number): joints held still at that position. Joints off the kinematic path from the base
    to the end-effector are locked at the model's qpos0 where the spec names none."""
    friction: tuple[tuple[str, float], ...] = ()
    """(joint, viscous friction) where the spec gives one (else the model's joint damping)."""
    servos: tuple[tuple[str, float, float], ...] = ()
    """(joint, Kp, Kd) of each joint's position servo (the position-based architecture)."""
    configurations: tuple[tuple[float, ...], ...] = ()
    nominal: int = 0
    """The configuration that the single-loop commands (derive, export, simulate's peg) take the
    arm's per-axis values from."""
    region: WorkspaceRegion | None = None
    """Positions still to solve; :func:`impedtool.evaluation.robot.robot_arm` appends their
    solutions to ``configurations``."""
