"""With a robot model, the design passes at every pose of `robot.workspace`: on the whole arm's
loop in joint space (stable, the required stiffness margin on every stiffness at once and the
required delay margin; sampled controllers), else on each axis's loop with the pose's
effective inertia and joint friction; and the force the joints allow against the force the
task needs (`impedtool stability` shows every pose).

Reported at the configuration that fails.

Passes (the shipped example's arm at one pose, pressing at 1 kHz)::

    impedance: {translational: {stiffness: 1500 N/m, damping: 60 N*s/m}}
    controller: {architecture: torque-based, sample_period: 1 ms}
    manipulator: {delay: 1 ms}
    environment: {axes: {translational: {stiffness: 20000 N/m}}}
    robot:
      model: robots/iiwa14.urdf
      end_effector: tool
      workspace: {configurations: [[0, 0.5, 0, -1.55, 0, 1.0916, 0]]}

At the stretched pose below the joints allow 312 N along z, where K dx needs 375 N (the
nominal pose allows 438 N).

Fails (a pose where the joints cannot give the force the design needs)::

    task: {axes: {z: {max_position_error: 25 cm}}}
    robot:
      model: robots/iiwa14.urdf
      end_effector: tool
      workspace: {configurations: [[0, 0.5, 0, -1.55, 0, 1.0916, 0],
                                   [0, 1.2, 0, -0.2, 0, 1.7416, 0]]}
"""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.analysis.stability.analysis import StabilityReport
from impedtool.check.context import RuleContext, RuleFinding

ID = "workspace-stability"
SEVERITY = "error"


def check(ctx: RuleContext) -> Iterator[RuleFinding]:
    report = ctx.stability
    if not isinstance(report, StabilityReport) or report.robot is None:
        return
    robot = report.robot
    for i, pose in enumerate(robot.poses):
        if not pose.passed:
            yield RuleFinding(("robot", "workspace", "configurations", i),
                              f"pose {pose.index}: " + ("; ".join(pose.problems[:3])
                                                        or "the design fails"))
    for check_ in robot.coupled:
        if check_.stable is not True:
            state = "undecided" if check_.stable is None else "unstable"
            yield RuleFinding(("robot", "workspace", "configurations", check_.pose),
                              f"pose {check_.pose}: the coupled loop of the full Cartesian "
                              f"inertia is {state} ({check_.method})"
                              + (f"; {check_.note}" if check_.note else ""))
