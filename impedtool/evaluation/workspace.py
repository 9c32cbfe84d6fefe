"""A spec's design over its robot's workspace (`stability`, `check` and every command's shared
stability verdict): the poses of `robot.workspace` through :mod:`impedtool.analysis.workspace`."""

from __future__ import annotations

from pathlib import Path

from impedtool.analysis.stability.analysis import StabilityOptions
from impedtool.analysis.workspace import (
    PoseTask,
    WorkspaceStability,
    analyse_poses,
    coupled_check,
    inertia_ranges,
    pose_loops,
    worst_cases,
)
from impedtool.core.parallel import Progress
from impedtool.core.records import Axis, ContactLoop, Impedance
from impedtool.evaluation import robot as spec_robot
from impedtool.spec import LoadedSpec, resolve


def spec_workspace(loaded: LoadedSpec, loops: dict[Axis, ContactLoop],
                   designs: dict[Axis, Impedance | None], options: StabilityOptions,
                   progress: Progress | None = None) -> WorkspaceStability | None:
    """Every pose of the spec's workspace, on the axes of ``loops`` (the spec's loops at the
    nominal pose) that have a design; None without a robot or a design to judge."""
    arm = spec_robot.robot_arm(loaded)
    if arm is None:
        return None
    judged = {a: d for a, d in designs.items() if d is not None}
    base = {a: loop for a, loop in loops.items() if a in judged}
    if not base:
        return None
    setup = arm.setup
    tasks_of = resolve.task_design(loaded).task
    tasks = []
    values_at = spec_robot.robot_axes_of(loaded)
    for index, q in enumerate(setup.configurations):
        pose = arm.pose(q)
        values = values_at(pose, index)
        tasks.append(PoseTask(index, pose, pose_loops(base, values), judged, tasks_of, options))
    verdicts = analyse_poses(tasks, options.jobs, progress)
    worst = worst_cases(verdicts, setup.nominal)
    coupled_at = sorted({w.pose for w in worst} | {setup.nominal})
    coupled = tuple(coupled_check(i, tasks[i].pose, tasks[i].loops, judged,
                                  all(verdicts[i].stable.values()))
                    for i in coupled_at)
    from impedtool.analysis.robot import describe_engine

    engine = describe_engine()
    return WorkspaceStability(
        f"{engine['engine']} {engine['version']}", resolve.display_path(Path(setup.model)),
        setup.end_effector, tuple(base), setup.nominal, tuple(verdicts), tuple(worst), coupled,
        inertia_ranges(verdicts), arm.torque_limits_from_model, arm.reading)
