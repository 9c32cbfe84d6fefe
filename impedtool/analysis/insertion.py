"""Planar peg-in-hole insertion under impedance control (report section 4.2), pure computation.

Coordinates (SI): ``l`` lateral, ``d`` depth (positive into the slot), ``theta`` the tilt
(rad; see :func:`_corners` for its sense). The depth origin is
the top of the chamfer, so the report's Z_D is the chamfer's depth and its Y_mis the lateral
travel of the peg's corner along the chamfer (figure 4-2).

Blocks of the report's simulation model (figure 4-9):

* peg geometry: a w x L rectangle whose compliance point is the centre of its tip;
* task geometry: a slot of width w + clearance between walls from Z_D to the slot end Z_E,
  with 45-deg-style chamfers of the given angle (to the insertion axis) and width above it;
* contact forces: corner-on-edge (peg corners against chamfer faces, walls, bottom, top) and
  edge-on-corner (slot entrance and chamfer-top corners against the peg's sides and tip), so
  one- and two-point contact both arise; normal force k_c delta + c_c d(delta)/dt (never
  pulling); Coulomb friction with stiction from an elastic bristle per contact: the tangential
  force -k_t xi - c_t v_t is kept inside the cone mu f_n, the bristle xi following the sliding
  while it sticks and being cut back to the cone's edge when it slips. A bristle stores at
  most the energy it was given and every clamp removes energy, so the contact model creates
  none (a test checks the energy balance);
* peg dynamics: the spec's impedance Z = K + B s + J s^2 per axis (y/z and the rotation)
  between the peg and its reference trajectory, with the peg's own mass and rotational
  inertia; or, optionally, the position-based impedance loop of chapter 5 (manipulator
  position dynamics and a computational delay in the force path).

Integrator: fixed step (1 ms by default), semi-implicit: each step solves for the new
velocities with every linear force taken implicitly (backward Euler): the impedance (or
manipulator) springs and dampers, and the contacts' normal springs and sticking bristles
linearised at the current pose, so the stiff contact is stable at any step; a bristle whose
force leaves the friction cone is switched to sliding and the step solved again, so
stick-slip switching happens through the bristle state and does not chatter. The step loop
is :mod:`impedtool.analysis.insertion_kernel`, run by its C port where it was built at install.
Deterministic: no randomness, fixed step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from impedtool.core.arrays import FloatArray
from impedtool.core.jsonfields import flattened, renamed
from impedtool.core.records import ArmDynamics, Axis, Controller, Impedance, InsertionGeometry


@dataclass(frozen=True)
class PegTask:
    """The insertion as `derive` sees it (geometry, friction, depths), and what the simulation
    adds: the peg, the slot's clearance, the reference trajectory and the contact (SI, rad)."""

    geometry: InsertionGeometry = flattened()
    peg_width: float = 0.02
    peg_length: float = 0.08
    peg_mass: float = 0.5
    peg_rotational_inertia: float = 3e-4
    clearance: float = 0.0005
    chamfer_width: float | None = None
    """Lateral extent of each chamfer face; default Z_D tan(theta) (the chamfer reaches depth 0)."""
    insertion_speed: float = 0.002
    start_height: float = 0.01
    angular_misalignment: float = 0.0
    hold_time: float = 10.0
    contact_stiffness: float = 1e5
    contact_damping: float = 20.0
    compliance_offset: float = 0.0
    """Distance from the tip, up the peg's axis, to the point where the impedance holds the
    peg (0: the tip, as a remote-centre compliance; the peg's length: held at its top)."""

    @classmethod
    def of(cls, *, chamfer_angle: float, friction: float, lateral_misalignment: float,
           chamfer_end_depth: float, slot_end_depth: float, reference_final_depth: float,
           **simulation: Any) -> PegTask:
        """A task from the geometry's values and the simulation's, as keywords."""
        return cls(InsertionGeometry(chamfer_angle, friction, lateral_misalignment,
                                     chamfer_end_depth, slot_end_depth, reference_final_depth),
                   **simulation)

    @property
    def chamfer_lateral(self) -> float:
        return (self.chamfer_width if self.chamfer_width is not None
                else self.geometry.chamfer_end_depth * math.tan(self.geometry.chamfer_angle))

    @property
    def chamfer_depth(self) -> float:
        return self.chamfer_lateral / math.tan(self.geometry.chamfer_angle)

    def reference(self, t: float) -> tuple[float, float, float, float]:
        """Reference (lateral, depth, depth rate, tilt) at time t."""
        d0 = -self.start_height
        travel = self.geometry.reference_final_depth - d0
        t_end = travel / self.insertion_speed
        if t < t_end:
            return self.lateral_offset, d0 + self.insertion_speed * t, self.insertion_speed, \
                self.angular_misalignment
        return self.lateral_offset, self.geometry.reference_final_depth, 0.0, self.angular_misalignment

    @property
    def lateral_offset(self) -> float:
        """Reference lateral position: the corner lands at the top of the chamfer and travels
        Y_mis along it to the slot entrance."""
        return self.geometry.lateral_misalignment + self.clearance / 2.0

    @property
    def duration(self) -> float:
        return (self.geometry.reference_final_depth + self.start_height) / self.insertion_speed + \
            self.hold_time


@dataclass
class Trajectory:
    t: FloatArray
    lateral: FloatArray
    depth: FloatArray
    tilt: FloatArray
    ref_lateral: FloatArray
    ref_depth: FloatArray
    contact_lateral: FloatArray
    contact_depth: FloatArray
    interface_lateral: FloatArray
    interface_depth: FloatArray
    interface_moment: FloatArray
    contacts: NDArray[Any]
    """Number of active contact points at each sample."""
    energy_dissipated: float = 0.0
    """Energy the contacts dissipated over the run (J): damping and sliding friction."""
    final_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _environment(task: PegTask) -> tuple[list[tuple[float, float, float, float, float, float]],
                                          list[tuple[float, float]]]:
    """Solid boundary segments (a_l, a_d, b_l, b_d, n_l, n_d) with the outward normal n (into free
    space), and the solid's convex corners."""
    half = (task.peg_width + task.clearance) / 2.0
    cw, ch, zd, ze = task.chamfer_lateral, task.chamfer_depth, task.geometry.chamfer_end_depth, \
        task.geometry.slot_end_depth
    top = zd - ch
    far = half + cw + 10.0 * task.peg_width
    segs = []

    def seg(a: tuple[float, float], b: tuple[float, float], n: tuple[float, float]) -> None:
        norm = math.hypot(*n)
        if norm == 0 or a == b:
            return  # a face of zero length (no chamfer, or a slot that ends where it begins)
        segs.append((a[0], a[1], b[0], b[1], n[0] / norm, n[1] / norm))

    for side in (1.0, -1.0):
        # Chamfer face from the top corner (side*(half+cw), top) to the entrance (side*half, zd);
        # free space is toward the slot axis and upward.
        a, b = (side * (half + cw), top), (side * half, zd)
        seg(a, b, (-(b[1] - a[1]), b[0] - a[0]))  # oriented below
        seg((side * half, zd), (side * half, ze), (-side, 0.0))        # slot wall
        seg((side * (half + cw), top), (side * far, top), (0.0, -1.0))  # top surface
    seg((-half, ze), (half, ze), (0.0, -1.0))                           # slot bottom
    corners = [(half, zd), (-half, zd), (half + cw, top), (-(half + cw), top)]
    # Normals must point into free space: check with a point known to be free (the slot axis
    # above the chamfer).
    fixed = []
    for s in segs:
        mid_l, mid_d = (s[0] + s[2]) / 2, (s[1] + s[3]) / 2
        probe = (mid_l + 1e-4 * s[4], mid_d + 1e-4 * s[5])
        if not _free(task, probe):
            s = (s[0], s[1], s[2], s[3], -s[4], -s[5])
        fixed.append(s)
    return fixed, corners


def _free(task: PegTask, p: tuple[float, float]) -> bool:
    """Whether point p is outside the solid (used only to orient normals)."""
    half = (task.peg_width + task.clearance) / 2.0
    cw, ch, zd, ze = task.chamfer_lateral, task.chamfer_depth, task.geometry.chamfer_end_depth, \
        task.geometry.slot_end_depth
    top = zd - ch
    l, d = abs(p[0]), p[1]
    if d < top:
        return True
    if d < zd:
        edge = half + cw * (zd - d) / ch
        return l < edge
    if d < ze:
        return l < half
    return False


@dataclass(frozen=True)
class InsertionOutcome:
    success: bool
    jammed: bool
    jam_location: str | None
    wedged: bool
    final_depth: float
    time_to_insert: float | None
    peak_contact_force: float
    rms_contact_force: float
    peak_force: dict[str, float]
    """Per axis (or role), the peak interface force (N); a rotational axis's is in
    ``peak_torque`` once :meth:`named`."""
    rms_force: dict[str, float]
    limit_cycle_amplitude: float
    """Peak-to-peak/2 of the insertion-axis interface force over the last quarter of the hold."""
    two_point_depth: float | None = renamed("two_point_contact_depth")
    """Depth into the slot (below Z_D) at which two-point contact first occurred, if it did."""
    undecided: bool = False
    """Not inserted, but still moving at the end of the run: neither inserted nor jammed."""
    decided_by: str = ""
    """Why the outcome is what it says: reached the slot end, stopped, or still moving."""
    json_properties: ClassVar[tuple[str, ...]] = ("passed", "outcome")
    unstable: bool = False
    """A sustained or growing oscillation of the interface force, or a peg driven through the
    solid: the loop is unstable in contact, whatever depth it reached."""
    peak_torque: dict[str, float] = field(default_factory=dict)
    """Per rotational axis, the peak interface torque (N*m)."""
    rms_torque: dict[str, float] = field(default_factory=dict)

    def named(self, names: dict[str, str]) -> InsertionOutcome:
        """The same outcome with the per-axis forces keyed by ``names`` (role -> axis name), a
        rotational axis's moved to ``peak_torque`` and ``rms_torque``."""
        def split(values: dict[str, float], rotational: bool) -> dict[str, float]:
            return {names[k]: v for k, v in values.items()
                    if Axis(names[k]).rotational == rotational}

        return replace(self, peak_force=split(self.peak_force, False),
                       rms_force=split(self.rms_force, False),
                       peak_torque=split(self.peak_force, True),
                       rms_torque=split(self.rms_force, True))

    @property
    def passed(self) -> bool:
        """The verdict: inserted (``success``)."""
        return self.success

    @property
    def outcome(self) -> str:
        """inserted, unstable, undecided, wedged, or jammed (chamfer|slot)."""
        return ("unstable" if self.unstable else "inserted" if self.success else
                "undecided" if self.undecided else "wedged" if self.wedged else
                f"jammed ({self.jam_location})")


def loop_step(dt: float, controller: Controller | None) -> tuple[float, int]:
    """The simulation's step (s) and the controller's sample period in steps: ``dt``, or the
    largest step below it that divides the sample period, so that the command is computed
    exactly at the controller's rate."""
    period = controller.sample_period if controller is not None else None
    if period is None:
        return dt, 1
    steps = max(1, math.ceil(period / dt - 1e-9))
    return period / steps, steps


def simulate(task: PegTask, lateral: Impedance, insertion: Impedance,
             rotation: Impedance, loop: ArmDynamics | None = None,
             duration: float | None = None, dt: float = 1e-3, record_every: int = 1,
             initial_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
             initial_pose: tuple[float, float, float] | None = None,
             applied: tuple[float, float, float] = (0.0, 0.0, 0.0),
             controller: Controller | None = None,
             lateral_loop: ArmDynamics | None = None,
             ) -> tuple[InsertionOutcome, Trajectory]:
    """Integrate one insertion; returns its outcome and the recorded time histories.

    Each step solves for the new velocities (l, d, theta) with every linear force taken
    implicitly: the impedance (or manipulator) springs and dampers, and the contacts' normal
    springs and sticking bristles linearised at the current pose (backward Euler, so the stiff
    contact is stable at any step). A bristle whose implicit force leaves the friction cone is
    switched to sliding (force mu f_n against the sliding) and the step solved again.

    Every ``record_every``-th step is recorded (default every step: the peaks judged and the
    time histories written are the forces at the simulation's step). The interface force is
    what a wrist force sensor between the arm and the peg reads: the peg's own inertia less
    the contact and applied loads on it (in free motion, the peg's m a: 0 for a massless peg),
    never the impedance's or the servo's effort, which also moves the arm's inertia.

    ``initial_pose`` (l, d, theta) replaces the reference's start, and ``applied`` adds a
    constant force (lateral, axial) and moment at the tip: with zero impedances this is
    Whitney's quasi-static setting of a peg pushed by given loads.

    With ``loop`` (the insertion axis's arm; ``lateral_loop`` the lateral one's, default the
    same), the arm runs the impedance as ``controller`` says: position-based (its position servo
    commanded by the reference less the impedance filter's response to the sensed force) or
    torque-based (a force on the arm's body from its sensed position and velocity), the command
    computed every sample period (:func:`loop_step`) from sensor readings ``loop.delay`` old
    and held between samples; without a controller, or a continuous one, every step.
    """
    from impedtool.analysis.insertion_kernel import integrate

    dt, sample_steps = loop_step(dt, controller if loop is not None else None)
    t_end = duration if duration is not None else task.duration
    steps = math.ceil(t_end / dt - 1e-9)
    segs, env_corners = _environment(task)
    torque = controller is not None and controller.torque_based
    if loop is None:
        masses = (task.peg_mass + lateral.j, task.peg_mass + insertion.j)
        springs = (lateral.k, insertion.k)
        dampers = (lateral.b, insertion.b)
    else:
        arms = (lateral_loop or loop, loop)
        masses = (task.peg_mass + arms[0].inertia, task.peg_mass + arms[1].inertia)
        springs = (0.0, 0.0) if torque else (arms[0].stiffness, arms[1].stiffness)
        dampers = (arms[0].damping, arms[1].damping)
    l, d, _, th = task.reference(0.0)
    if initial_pose is not None:
        l, d, th = initial_pose
    kc, cc = task.contact_stiffness, task.contact_damping
    d0 = -task.start_height
    ramp_end = (task.geometry.reference_final_depth - d0) / task.insertion_speed
    rec, dissipated, final = integrate(
        np.asarray(segs, dtype=float).reshape(-1, 6),
        np.asarray(env_corners, dtype=float).reshape(-1, 2),
        np.array([task.peg_width, task.peg_length, kc, cc, task.geometry.friction, kc, cc, dt,
                  task.compliance_offset]),
        np.array([masses[0], masses[1], springs[0], springs[1], dampers[0], dampers[1],
                  task.peg_rotational_inertia + rotation.j, rotation.k, rotation.b,
                  applied[0], applied[1], applied[2], task.peg_mass,
                  task.peg_rotational_inertia]),
        np.array([task.lateral_offset, d0, task.insertion_speed,
                  task.geometry.reference_final_depth, ramp_end, task.angular_misalignment]),
        np.array([0.0 if loop is None else 2.0 if torque else 1.0, lateral.b, lateral.k,
                  insertion.b, insertion.k, sample_steps,
                  1.0 if controller is not None and controller.filter == "tustin" else 0.0]),
        np.array([l, d, th, *initial_velocity], dtype=float),
        steps, record_every, round(loop.delay / dt) if loop is not None else 0)
    traj = Trajectory(rec[:, 0], rec[:, 1], rec[:, 2], rec[:, 3], rec[:, 4], rec[:, 5], rec[:, 6],
                      rec[:, 7], rec[:, 8], rec[:, 9], rec[:, 10], rec[:, 11].astype(int),
                      float(dissipated), (float(final[0]), float(final[1]), float(final[2])))
    return _outcome(task, traj, loop is not None), traj


def wedges(task: PegTask, depth: float, tilt: float) -> bool:
    """Whitney's wedging condition, exact: whether the peg in two-point contact, its tip's
    centre ``depth`` (m) below the slot's entrance at ``tilt`` (rad), is in a pose where the
    two contact forces can hold each other inside both friction cones.

    The tip's corner touches its wall D_A = depth - r sin|tilt| below the entrance, w + c
    across from the other wall's entrance corner, which touches the peg's side. The line
    between the two contacts makes atan(D_A / (w + c)) with the wall's normal, and that plus
    the tilt with the side's; it lies inside both cones where
    ``|tilt| + atan(D_A / (w + c)) < atan(mu)``. Whitney's small-angle form is
    depth < mu (w + c); a test holds this condition to the simulated peg, squeezed and then
    released with no load (:func:`impedtool.analysis.jamming.jamming_map`).
    """
    below = depth - task.peg_width / 2 * math.sin(abs(tilt))
    if below <= 0:
        return False  # the tip's corner is not in the slot: not this two-point contact
    across = task.peg_width + task.clearance
    return abs(tilt) + math.atan2(below, across) < math.atan(task.geometry.friction)


COMPLETION_FRACTION = 0.1
"""Of the depth the reference goes past the slot's end (Z_R - Z_E): the most a peg may stop
short of Z_E and count as inserted."""


def completion_tolerance(task: PegTask) -> float:
    """How close to the slot end Z_E (m) counts as inserted: a quarter of the clearance + 0.1
    mm (the contact model's settling at the bottom), but never more than COMPLETION_FRACTION
    of the remaining depth Z_R - Z_E: with the reference only 0.05 mm past the slot's end, a
    peg 0.02 mm short of it has not arrived (0 where the reference does not go past Z_E)."""
    remaining = task.geometry.reference_final_depth - task.geometry.slot_end_depth
    return max(min(0.25 * task.clearance + 1e-4, COMPLETION_FRACTION * remaining), 0.0)


STALL_SPEED = 1e-5
"""m/s: a peg slower than this over the stall window has stopped (0.01 mm/s would take 100 s
for the last millimetre)."""
PATH_SPEED = 1e-4
"""m/s: a peg whose mean speed along its path (sideways or in and out) is above this over the
stall window is still moving, whatever its net speed into the slot (ten times STALL_SPEED: the
contacts' settling under a steady load stays below it)."""
STALL_WINDOW = 2.0
"""s: the window at the end of the run over which the peg's speed is judged."""


def _stall_speed(traj: Trajectory, window: float) -> float:
    """The peg's mean insertion speed (m/s) over the last ``window`` seconds of the run."""
    start = int(np.searchsorted(traj.t, traj.t[-1] - window))
    span = float(traj.t[-1] - traj.t[start])
    return float(traj.depth[-1] - traj.depth[start]) / span if span > 0 else 0.0


OSCILLATION_FLOOR = 0.05
"""N: a force envelope below this (or below 5 % of the mean force) is at rest."""


def _envelope(values: FloatArray) -> float:
    """Half the peak-to-peak of a signal about its mean trend (its oscillation's amplitude)."""
    if values.size < 3:
        return 0.0
    trend = np.linspace(values[0], values[-1], values.size)
    swing = values - trend
    return float((swing.max() - swing.min()) / 2)


def oscillation(traj: Trajectory, window: float) -> tuple[float, float, float]:
    """Over the last ``window`` seconds, split in halves: the interface force's oscillation
    amplitude (N, the larger of the two axes) in the earlier half and in the later one, and the
    mean force magnitude (N) in the later one."""
    start = int(np.searchsorted(traj.t, traj.t[-1] - window))
    middle = (start + traj.t.size) // 2
    halves = []
    for lo, hi in ((start, middle), (middle, traj.t.size)):
        halves.append(max(_envelope(traj.interface_lateral[lo:hi]),
                          _envelope(traj.interface_depth[lo:hi])))
    late = np.hypot(traj.interface_lateral[middle:], traj.interface_depth[middle:])
    return halves[0], halves[1], float(late.mean()) if late.size else 0.0


def passed_through(task: PegTask, traj: Trajectory) -> tuple[float, float] | None:
    """(time, penetration) of the first sample at which the peg's tip lies deeper in the solid
    than the contact model resolves (a fifth of the peg's width): past the slot's bottom, or in
    the slot beside its wall. Only a force far beyond any design's (an unstable loop) gets it
    there; None where it never does."""
    reach = 0.2 * task.peg_width
    bottom = traj.depth - task.geometry.slot_end_depth
    in_slot = traj.depth > task.geometry.chamfer_end_depth
    beside = np.where(in_slot, np.abs(traj.lateral) - task.clearance / 2, 0.0)
    beyond = np.maximum(bottom, beside)
    hit = np.nonzero(beyond > reach)[0]
    if not hit.size:
        return None
    return float(traj.t[hit[0]]), float(beyond[hit[0]])


def _path_speed(traj: Trajectory, window: float) -> float:
    """The tip's mean speed along its path (m/s) over the last ``window`` seconds: a peg that
    oscillates in place has a small net speed but not a small path speed."""
    start = int(np.searchsorted(traj.t, traj.t[-1] - window))
    span = float(traj.t[-1] - traj.t[start])
    if span <= 0:
        return 0.0
    path = np.hypot(np.diff(traj.lateral[start:]), np.diff(traj.depth[start:])).sum()
    return float(path) / span


def _outcome(task: PegTask, traj: Trajectory, active: bool) -> InsertionOutcome:
    """The run's outcome. ``active``: a controller loop drove the peg (it can add energy, so
    an oscillation that does not decay is an unstable loop); an ideal impedance is passive, and
    its oscillations, however slow to decay, are not instability."""
    tol = completion_tolerance(task)
    through = passed_through(task, traj)
    window = min(STALL_WINDOW, max(task.hold_time / 4, traj.t[-1] / 10))
    earlier, later, mean_force = oscillation(traj, 2.0 * window)
    sustained = (active and later > max(OSCILLATION_FLOOR, 0.05 * mean_force)
                 and later >= 0.5 * earlier)
    unstable = through is not None or sustained
    reached = np.nonzero(traj.depth >= task.geometry.slot_end_depth - tol)[0]
    success = bool(reached.size) and not unstable
    final = float(traj.depth[-1])
    t_insert = float(traj.t[reached[0]]) if success else None
    contact = np.hypot(traj.contact_lateral, traj.contact_depth)
    hold = traj.t >= traj.t[-1] - task.hold_time / 4
    tail = traj.interface_depth[hold]
    amplitude = float((tail.max() - tail.min()) / 2) if tail.size else 0.0
    jam_location = None
    speed = _stall_speed(traj, window)
    moving = _path_speed(traj, window)
    undecided = not success and not unstable and (abs(speed) > STALL_SPEED
                                                  or moving > PATH_SPEED)
    if through is not None:
        decided_by = (f"unstable: the contact force grew until the peg passed "
                      f"{through[1] * 1e3:.3g} mm into the solid at t = {through[0]:.4g} s, "
                      "beyond what the contact model resolves")
    elif sustained:
        decided_by = (f"unstable: the interface force oscillates by +-{later:.3g} N over the "
                      f"last {window:.3g} s of the run (+-{earlier:.3g} N over the "
                      f"{window:.3g} s before; at rest it would be below "
                      f"{max(OSCILLATION_FLOOR, 0.05 * mean_force):.3g} N)")
    elif success:
        remaining = task.geometry.reference_final_depth - task.geometry.slot_end_depth
        decided_by = (f"reached the slot end Z_E = {task.geometry.slot_end_depth * 1e3:.4g} mm "
                      f"within {tol * 1e3:.3g} mm at t = {t_insert:.4g} s (the tolerance: a "
                      f"quarter of the clearance + 0.1 mm, at most "
                      f"{COMPLETION_FRACTION:.0%} of the {remaining * 1e3:.4g} mm the reference "
                      "goes past Z_E)")
    elif undecided:
        decided_by = (f"still moving over the last {window:.3g} s of the run (mean "
                      f"{speed * 1e3:.3g} mm/s in, {moving * 1e3:.3g} mm/s along its path; "
                      f"t = {traj.t[-1]:.4g} s, depth {final * 1e3:.4g} mm): neither "
                      "inserted nor jammed; a longer run (--duration, simulation.hold_time) "
                      "decides it")
    else:
        jam_location = "chamfer" if final < task.geometry.chamfer_end_depth else "slot"
        decided_by = (f"stopped: {speed * 1e3:.3g} mm/s into the slot and {moving * 1e3:.3g} "
                      f"mm/s along its path over the last {window:.3g} s, below "
                      f"{STALL_SPEED * 1e3:g} and {PATH_SPEED * 1e3:g} mm/s, with the reference "
                      "still pushing")
    in_slot = traj.depth > task.geometry.chamfer_end_depth
    two = np.nonzero(in_slot & (traj.contacts >= 2) & (np.abs(traj.tilt) > 1e-4))[0]
    two_point = float(traj.depth[two[0]] - task.geometry.chamfer_end_depth) if two.size else None
    # Stuck in a two-point contact that wedges (the contact forces can hold each other with no
    # applied force at all); stuck in one that does not, it is jamming, which other applied
    # forces would clear.
    wedged = bool(not success and jam_location == "slot" and two_point is not None
                  and wedges(task, two_point, float(traj.tilt[two[0]])))
    return InsertionOutcome(
        success=success, jammed=not success and not undecided and not unstable,
        jam_location=jam_location, wedged=wedged,
        final_depth=final, time_to_insert=t_insert,
        peak_contact_force=float(contact.max()), rms_contact_force=float(np.sqrt(np.mean(contact**2))),
        peak_force={"lateral": float(np.max(np.abs(traj.interface_lateral))),
                    "insertion": float(np.max(np.abs(traj.interface_depth))),
                    "rotation": float(np.max(np.abs(traj.interface_moment)))},
        rms_force={"lateral": float(np.sqrt(np.mean(traj.interface_lateral**2))),
                   "insertion": float(np.sqrt(np.mean(traj.interface_depth**2))),
                   "rotation": float(np.sqrt(np.mean(traj.interface_moment**2)))},
        limit_cycle_amplitude=amplitude,
        two_point_depth=two_point, undecided=undecided, decided_by=decided_by,
        unstable=unstable,
    )
