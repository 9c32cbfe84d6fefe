"""What the three response rules share: one case's verdict, reported at the case's key."""

from __future__ import annotations

from collections.abc import Iterator

from impedtool.check.context import RuleContext, RuleFinding
from impedtool.core.errors import SpecError
from impedtool.core.records import RESPONSE_CASES
from impedtool.evaluation.response import response_path


def case_findings(ctx: RuleContext, case: str) -> Iterator[RuleFinding]:
    """A finding per axis whose ``case`` response fails or cannot be decided; the models'
    problem where the responses cannot be computed."""
    task = ctx.spec.task
    if task is None or task.axes is None:
        return
    wanted = [a for a, t in ctx.task_design.task.items()
              if any(r.case == case for r in t.response)]
    if not wanted:
        return
    found = ctx.responses
    if isinstance(found, SpecError):
        # Reported once, by the rule of the case it names (or by every case's rule when it
        # is the models', not a case's).
        for problem in found.problems:
            path = tuple(problem.path.split(".")) if problem.path else ()
            named = [c for c in RESPONSE_CASES if path[-1:] == (c,)]
            if not named or named == [case]:
                yield RuleFinding(path, f"not judged: {problem.problem}")
        return
    for axis in wanted:
        where = response_path(ctx.loaded, axis, case)
        judged = found.axes.get(axis, {}).get(case)
        if judged is None:
            said = [n for n in found.notes if n.startswith(f"{axis}")] or list(found.notes)
            yield RuleFinding(where, "not judged: " + ("; ".join(said) or "no design"))
        elif judged.passed is not True:
            word = "undecided" if judged.passed is None else "not met"
            yield RuleFinding(where, f"{axis} {case} response {word} on {judged.model}: "
                              + "; ".join(judged.problems))
