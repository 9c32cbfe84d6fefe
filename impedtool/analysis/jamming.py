"""Whitney's jamming diagram of a peg in two-point contact, exact and simulated (report section
4.2; D. E. Whitney, "Quasi-static assembly of compliantly supported rigid parts", ASME J. Dyn.
Syst. Meas. Control 104, 1982).

Pure: a task in, frozen records out (SI). The peg starts in the exact two-point contact pose
``depth`` into the slot: its tip's corner on one wall, its side on the other wall's entrance
corner. It is pushed by constant loads at its tip and no impedance: an axial force F_a, a
lateral force F_l toward the wall its tip touches, and a moment M. In the ratios of the diagram,
lambda = F_l / F_a and m = M / (r F_a), with r = w/2 half the peg's width.

The exact lines (no small-angle approximation): at tilt theta the side touches the corner
y = (c + w (1 - cos theta)) / sin theta up from the tip. At the verge of sliding in, the wall
pushes (N_A, -mu N_A) on the tip's corner, and the corner pushes N_B (-cos, -sin) +
mu N_B (sin, -cos) on the side. With the loads, the two force balances and the moment about
the tip give

    n_B = (1 + mu lambda) / ((1 - mu^2) sin + 2 mu cos),    n_A = -lambda - n_B (mu sin - cos),
    m = (n_B (y + mu r) - n_A r (mu cos + sin)) / r,

per unit F_a. That **sliding line** is affine in lambda: below it the peg slides in, above it
the contact forces hold the loads inside the friction cones and the peg jams. Where n_B < 0
(lambda < -1/mu) the corner contact lets go and the peg turns into one-point contact; where
n_A < 0 the tip leaves its wall.

**Wedging** (:func:`impedtool.analysis.insertion.wedges`) is a property of the pose, not of the loads:
where the line between the two contacts lies inside both friction cones, the contacts can
squeeze the peg between them and hold it with no load at all. The map checks it by
simulation: the peg is pushed into a jam, then every load is removed; a wedged peg stays
squeezed in two-point contact, any other springs free. Where it stays, every stop of the map
is a wedge, which no change of the pushing loads undoes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from impedtool.analysis.insertion import PegTask, simulate, wedges
from impedtool.core.records import Impedance

SLIDING_SPEED = 1e-3
"""m/s: a peg still moving in faster than this at the end of the run slides."""
STOPPED_SPEED = 1e-4
"""m/s: slower than this, in two-point contact, it is jammed."""
RUN = 0.05
"""s simulated per point of the map: sliding covers about 0.3 mm in it, a jam its contacts'
elastic give (0.02 mm)."""
RELEASE = 0.1
"""s simulated after the loads are removed from a jam: a peg that is not wedged springs free
of a contact within 0.01 to 0.05 s (measured at 5 to 10 mm, friction 0.3)."""


@dataclass(frozen=True)
class TwoPointPose:
    depth: float
    """Of the tip's centre below the slot's entrance (m)."""
    lateral: float
    """Of the tip's centre from the slot's axis (m)."""
    tilt: float
    """rad."""
    contact_height: float
    """y: how far up the peg's side it touches the entrance corner (m)."""


def two_point_pose(task: PegTask, depth: float) -> TwoPointPose:
    """The exact two-point pose with the tip's centre ``depth`` below the entrance: the tilt by
    bisection on depth(theta) = y cos theta - r sin theta (decreasing in theta)."""
    w, clearance = task.peg_width, task.clearance
    r = w / 2

    def pose(theta: float) -> tuple[float, float]:
        c, s = math.cos(theta), math.sin(theta)
        y = (clearance + w * (1 - c)) / s
        return y, y * c - r * s

    if not depth > 0:
        raise ValueError("the two-point pose needs a depth below the entrance > 0")
    lo, hi = 1e-9, 1.2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pose(mid)[1] > depth else (lo, mid)
    theta = 0.5 * (lo + hi)
    y, _ = pose(theta)
    return TwoPointPose(depth, -(w + clearance) / 2 + math.cos(theta) * r, theta, y)


@dataclass(frozen=True)
class SlidingLine:
    """m = intercept + slope lambda, valid for one_point_ratio < lambda < tip_leaves_ratio."""

    intercept: float
    slope: float
    one_point_ratio: float
    """lambda = -1/mu, below which the entrance corner lets go (n_B < 0)."""
    tip_leaves_ratio: float
    """lambda above which the tip leaves its wall (n_A < 0)."""
    jamming_ratio: float
    """|lambda| on the line at m = 0: the jamming ratio of a pure push."""

    def moment_ratio(self, force_ratio: float) -> float:
        return self.intercept + self.slope * force_ratio


def sliding_line(task: PegTask, pose: TwoPointPose) -> SlidingLine:
    """The exact sliding line at ``pose`` (see the module's docstring)."""
    mu, r, y = task.geometry.friction, task.peg_width / 2, pose.contact_height
    c, s = math.cos(pose.tilt), math.sin(pose.tilt)

    def at(lam: float) -> tuple[float, float, float]:
        n_b = (1 + mu * lam) / ((1 - mu * mu) * s + 2 * mu * c)
        n_a = -lam - n_b * (mu * s - c)
        return (n_b * (y + mu * r) - n_a * r * (mu * c + s)) / r, n_a, n_b

    m0, a0, _ = at(0.0)
    m1, a1, _ = at(1.0)
    slope = m1 - m0
    tip_leaves = -a0 / (a1 - a0) if a1 != a0 else math.inf
    return SlidingLine(m0, slope, -1.0 / mu if mu > 0 else -math.inf, tip_leaves,
                       abs(m0 / slope) if slope else math.inf)


@dataclass(frozen=True)
class MapEdge:
    """Along one force ratio, where the simulated peg goes from sliding to jamming."""

    force_ratio: float
    simulated: tuple[float, float] | None
    """(m of the highest point that slides below the lowest one that jams, that one's m): the
    edge lies between (undecided points, still creeping, may sit in the gap). None: no edge."""
    exact: float
    deviation: float | None
    """How far the exact line lies outside the simulated bracket (0 inside it), in m."""
    two_point: bool
    """Whether the exact line holds here (both contacts pushing: one_point_ratio < lambda <
    tip_leaves_ratio); only there is the edge compared."""


@dataclass(frozen=True)
class JammingMap:
    pose: TwoPointPose
    line: SlidingLine
    force_ratios: tuple[float, ...]
    """lambda = F_l / F_a (negative: toward the wall the tip touches)."""
    moment_ratios: tuple[float, ...]
    """m = M / (r F_a)."""
    outcomes: tuple[tuple[str, ...], ...]
    """Rows follow ``moment_ratios``, columns ``force_ratios``: 'slide', 'jam', 'wedge' (a stop
    where the pose wedges: see ``held_when_released``), 'one-point' (the corner contact let
    go) or 'undecided'."""
    edges: tuple[MapEdge, ...]
    largest_deviation: float | None
    """How far the exact line lies outside the simulated brackets, at most (m)."""
    moment_step: float
    """The map's step in m."""
    agrees: bool = False
    """The exact line within one moment step of every compared bracket (and at least one)."""
    wedging: bool = False
    """Whitney's exact wedging condition at this pose (:func:`impedtool.analysis.insertion.wedges`)."""
    held_when_released: bool = False
    """Simulated: pushed into a jam (F_a = 1 N, F_l = 0, M one unit of r F_a above the line),
    then every load removed for ``RELEASE`` s, the peg stayed squeezed in two-point contact
    and still. Where it did, the map's stops are 'wedge'."""
    wedging_depth: float | None = None
    """Exact: the two-point pose wedges from the shallowest pose with the tip's corner in the
    slot down to this depth of the tip's centre below the entrance (m); None: at no depth."""
    small_angle_wedging_depth: float = 0.0
    """Whitney's small-angle form of that depth, mu (w + c) (m)."""
    stops_below_line: int = 0
    """Cells where the exact line says the peg slides (more than half a step below it, with
    both contacts pushing) and the simulated peg stopped: at a wedging pose, where motion can
    squeeze the contacts into holding it, these are wedges."""


def _classify(task: PegTask, pose: TwoPointPose, lam: float, m: float) -> str:
    free = Impedance(0.0, 0.0)
    start = (pose.lateral, task.geometry.chamfer_end_depth + pose.depth, pose.tilt)
    r = task.peg_width / 2
    _, traj = simulate(task, free, free, free, duration=RUN, initial_pose=start,
                       applied=(lam, 1.0, m * r))
    speed = traj.final_velocity[1]
    moved = float(traj.depth[-1] - start[1])
    if moved > 2e-4 and speed > SLIDING_SPEED:
        return "slide"
    if int(traj.contacts[-1]) < 2:
        return "one-point"
    if abs(speed) < STOPPED_SPEED:
        return "jam"
    return "undecided"


def wedging_depth(task: PegTask) -> float | None:
    """The deepest two-point pose (its tip's centre below the entrance, m) that wedges, by
    bisection: the condition holds from the shallowest pose whose tip corner is in the slot
    down to this depth, and not below (a test checks it changes once over a grid)."""
    r = task.peg_width / 2

    def corner_in_slot(depth: float) -> bool:
        return depth - r * math.sin(two_point_pose(task, depth).tilt) > 0

    def wedges_at(depth: float) -> bool:
        pose = two_point_pose(task, depth)
        return wedges(task, pose.depth, pose.tilt)

    lo, hi = 1e-7, task.peg_width
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if corner_in_slot(mid) else (mid, hi)
    shallow = hi * (1 + 1e-9)
    if not wedges_at(shallow):
        return None
    lo, hi = shallow, 10.0 * task.peg_width
    if wedges_at(hi):
        return hi
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if wedges_at(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def _held_when_released(task: PegTask, pose: TwoPointPose, line: SlidingLine) -> bool:
    """Push the peg into a jam at this pose, then remove every load: does it stay squeezed?"""
    free = Impedance(0.0, 0.0)
    start = (pose.lateral, task.geometry.chamfer_end_depth + pose.depth, pose.tilt)
    r = task.peg_width / 2
    _, pushed = simulate(task, free, free, free, duration=RUN, initial_pose=start,
                         applied=(0.0, 1.0, (line.moment_ratio(0.0) + 1.0) * r))
    if int(pushed.contacts[-1]) < 2:
        return False
    jammed = (float(pushed.lateral[-1]), float(pushed.depth[-1]), float(pushed.tilt[-1]))
    _, released = simulate(task, free, free, free, duration=RELEASE, initial_pose=jammed,
                           initial_velocity=pushed.final_velocity)
    return bool(int(released.contacts[-1]) >= 2
                and max(abs(v) for v in released.final_velocity[:2]) < STOPPED_SPEED)


def jamming_map(task: PegTask, depth: float, force_ratios: np.ndarray,
                moment_ratios: np.ndarray) -> JammingMap:
    """Simulate every (lambda, m) of the grid from the exact two-point pose ``depth`` into the
    slot, and compare the slide-to-jam edge of each column with the exact sliding line."""
    task = replace(task, hold_time=0.0)
    pose = two_point_pose(task, depth)
    line = sliding_line(task, pose)
    ms = [float(v) for v in moment_ratios]
    lams = [float(v) for v in force_ratios]
    held = _held_when_released(task, pose, line)
    stop = "wedge" if held else "jam"
    grid = [[stop if (o := _classify(task, pose, lam, m)) == "jam" else o for lam in lams]
            for m in ms]
    edges = []
    for j, lam in enumerate(lams):
        column = [grid[i][j] for i in range(len(ms))]
        jams = [i for i, o in enumerate(column) if o == stop]
        slides = [i for i, o in enumerate(column) if o == "slide" and (not jams or i < jams[0])]
        simulated = (ms[slides[-1]], ms[jams[0]]) if jams and slides else None
        exact = line.moment_ratio(lam)
        two_point = line.one_point_ratio < lam < line.tip_leaves_ratio
        deviation = (None if simulated is None else
                     max(simulated[0] - exact, exact - simulated[1], 0.0))
        edges.append(MapEdge(lam, simulated, exact, deviation, two_point))
    found = [abs(e.deviation) for e in edges if e.deviation is not None and e.two_point]
    step = (ms[-1] - ms[0]) / max(len(ms) - 1, 1)
    largest = max(found) if found else None
    below = sum(1 for i, m in enumerate(ms) for j, lam in enumerate(lams)
                if grid[i][j] == stop and line.one_point_ratio < lam < line.tip_leaves_ratio
                and m < line.moment_ratio(lam) - step / 2)
    return JammingMap(pose, line, tuple(lams), tuple(ms), tuple(tuple(r) for r in grid),
                      tuple(edges), largest, step,
                      agrees=largest is not None and largest <= step,
                      wedging=wedges(task, pose.depth, pose.tilt), held_when_released=held,
                      wedging_depth=wedging_depth(task),
                      small_angle_wedging_depth=task.geometry.friction * (
                          task.peg_width + task.clearance), stops_below_line=below)
