"""A spec's transient requirements (``task.axes.<axis>.response``) judged on its own design and
loop (:mod:`impedtool.analysis.response`): shared by `derive`, `check` and `design`."""

from __future__ import annotations

from dataclasses import dataclass, field

from impedtool.analysis.response import CaseResponse, case_response
from impedtool.core.errors import SpecError
from impedtool.core.records import (
    Axis,
    AxisTask,
    ContactLoop,
    Environment,
    Impedance,
    ResponseRequirement,
    Span,
    span_corners,
)
from impedtool.evaluation import robot as spec_robot
from impedtool.spec import LoadedSpec, resolve


@dataclass(frozen=True)
class SpecResponses:
    """Per axis and case, the spec's design's response; the notes on what was assumed or could
    not be judged, and whether a stated requirement went unjudged."""

    axes: dict[Axis, dict[str, CaseResponse]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    unjudged: tuple[str, ...] = ()

    @property
    def passed(self) -> bool | None:
        verdicts = [r.passed for cases in self.axes.values() for r in cases.values()]
        if not verdicts and not self.unjudged:
            return None
        if any(v is False for v in verdicts):
            return False
        return not (self.unjudged or any(v is None for v in verdicts))


def response_path(loaded: LoadedSpec, axis: Axis, case: str) -> tuple[str, ...]:
    """Where the spec sets ``axis``'s ``case`` (its own key or its group's)."""
    task = loaded.spec.task
    assert task is not None and task.axes is not None
    return ("task", "axes", *task.axes.source(axis, "response"), case)


def case_step(loaded: LoadedSpec, axis: Axis, task: AxisTask, req: ResponseRequirement
          ) -> tuple[float, str]:
    u = axis.units
    if req.step is not None:
        return req.step, "the case's step"
    if req.case in ("motion", "contact") and task.max_position_error:
        return task.max_position_error, "the axis's max_position_error"
    if req.case == "disturbance" and task.force_limit is not None:
        return task.force_limit, f"the axis's {u.force_name} limit"
    if req.case == "contact":
        raise SpecError([loaded.problem(response_path(loaded, axis, req.case), (
            "expected a 'step' (how far the command steps into the environment) or the "
            "axis's max_position_error: the contact force scales with it"))])
    unit = u.position if req.case == "motion" else u.force
    return 1.0, f"a unit step (1 {unit}): the case gives no step"


def contact_environments(loaded: LoadedSpec, axis: Axis,
                         envs: dict[Axis, tuple[Environment, dict[str, Span]]]
                         ) -> tuple[tuple[Environment, dict[str, str]], ...]:
    """The contact case's environments: every end of the ranges of the spec's environment on
    ``axis``, each with which end it takes; refused at the case where there is none."""
    if axis not in envs:
        raise SpecError([loaded.problem(response_path(loaded, axis, "contact"), (
            f"expected environment.axes.{axis}: the contact case steps into the spec's "
            "environment"))])
    base, spans = envs[axis]
    return tuple((e, {f"environment.{n}": end for n, end in c.items()})
                 for e, c in span_corners(base, spans))


def loop_on_axis(loaded: LoadedSpec, axis: Axis) -> tuple[ContactLoop | None, Impedance | None]:
    """The axis's loop (its environment the low end of its ranges, free space where none) and
    the design judged on it; (None, design) where the spec has no manipulator model there."""
    spec = loaded.spec
    design = resolve.designs(loaded).get(axis)
    arms = spec_robot.manipulator_axes(loaded) if spec.manipulator is not None else {}
    if axis not in arms:
        return None, design
    envs = resolve.environment_ranges(loaded)
    env = envs[axis][0] if axis in envs else Environment()
    loop = spec_robot.contact_loops(loaded, axis, environments={axis: env})[axis]
    return loop, resolve.stability_design(loaded, axis)


def spec_responses(loaded: LoadedSpec) -> SpecResponses:
    """Every response requirement of the spec judged on its own design."""
    inputs = resolve.task_design(loaded)
    wanted = {a: t for a, t in inputs.task.items() if t.response}
    if not wanted:
        return SpecResponses()
    notes: list[str] = []
    unjudged: list[str] = []
    out: dict[Axis, dict[str, CaseResponse]] = {}
    if loaded.spec.dual_arm is not None:
        names = " ".join(wanted)
        return SpecResponses({}, (f"{names}: response requirements not judged: the coupled "
                                  "two-arm loop's transient is not computed",), tuple(wanted))
    envs = resolve.environment_ranges(loaded)
    for axis, task in wanted.items():
        loop, design = loop_on_axis(loaded, axis)
        u = axis.units
        if design is None or design.stiffness is None or (loop is not None
                                                           and not design.damping):
            what = "a stiffness and a damping" if loop is not None else "a stiffness"
            notes.append(f"{axis}: response requirements not judged: the design gives no "
                         f"{what} (impedance.{axis})")
            unjudged.append(str(axis))
            continue
        if loop is None:
            notes.append(f"{axis}: no manipulator model on this axis: its responses are the "
                         "ideal impedance's (J s^2 + B s + K, continuous, no delay)")
        cases: dict[str, CaseResponse] = {}
        for req in task.response:
            step, source = case_step(loaded, axis, task, req)
            corners = (contact_environments(loaded, axis, envs) if req.case == "contact"
                       else ((Environment(), {}),))
            cases[req.case] = case_response(loop, design, req, step, source, corners,
                                            task.force_limit, u.force, u.force_name)
            if req.step is None:
                notes.append(f"{axis} {req.case}: step {step:.4g} "
                             f"{u.position if req.case != 'disturbance' else u.force} "
                             f"({source})")
        out[axis] = cases
    return SpecResponses(out, tuple(notes), tuple(unjudged))
