"""Load a spec file: YAML with positions -> validated :class:`Spec`, or a :class:`SpecError`
whose every problem names file, line, column, key path, what was expected and what was found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from impedtool.core.errors import SpecError, SpecProblem
from impedtool.core.records import Span
from impedtool.spec.models import Spec
from impedtool.spec.yamlpos import KeyPath, LoadedYaml, Positions, dotted, load_yaml, parse_yaml


@dataclass(frozen=True)
class LoadedSpec:
    """A validated spec, its file name and where each of its values stands."""

    file: str
    spec: Spec
    positions: Positions

    def problem(self, path: KeyPath, text: str, rule: str = "schema") -> SpecProblem:
        """A problem located at ``path``'s value (or the nearest enclosing key that exists)."""
        mark = self.positions.of_value(path)
        return SpecProblem(self.file, mark.line, mark.column, dotted(path), text, rule)


def load_spec(path: str | Path) -> LoadedSpec:
    """Read, parse and validate a spec file; raise :class:`SpecError` listing every problem."""
    return validate(load_yaml(path))


def load_specs(paths: Sequence[str | Path]) -> list[LoadedSpec]:
    """Load every spec, collecting the problems of all files before failing."""
    loaded, problems = [], []
    for path in paths:
        try:
            loaded.append(load_spec(path))
        except SpecError as exc:
            problems.extend(exc.problems)
    if problems:
        raise SpecError(problems)
    return loaded


def parse_spec(text: str, file: str = "<string>") -> LoadedSpec:
    return validate(parse_yaml(text, file))


def validate(loaded: LoadedYaml) -> LoadedSpec:
    file, data, positions = loaded.file, loaded.data, loaded.positions
    if not isinstance(data, dict):
        mark = positions.of_value(())
        found = "a list" if isinstance(data, list) else f"{data!r}"
        raise SpecError([SpecProblem(file, mark.line, mark.column, "",
                                     f"expected a mapping with at least 'name', got {found}")])
    try:
        spec = Spec.model_validate(data)
    except ValidationError as exc:
        raise SpecError(_problems(file, positions, exc.errors(include_url=False))) from None
    result = LoadedSpec(file, spec, positions)
    problems = semantic_problems(result)
    if problems:
        raise SpecError(problems)
    return result


def _problems(file: str, positions: Positions, errors: Sequence[Any]) -> list[SpecProblem]:
    problems = []
    for err in errors:
        loc = tuple(err["loc"])
        kind = err["type"]
        if kind == "extra_forbidden":
            mark = positions.of_key(loc)
            text = f"unknown key '{loc[-1]}'"
            allowed = _allowed_keys(loc[:-1])
            if allowed:
                text += f"; expected one of: {', '.join(allowed)}"
        elif kind == "missing":
            mark = positions.of_value(loc[:-1])
            text = f"missing required key '{loc[-1]}'"
        elif kind in ("model_type", "dict_type"):
            mark = positions.of_value(loc)
            allowed = _allowed_keys(loc)
            keys = f" with keys among {', '.join(allowed)}" if allowed else ""
            text = f"expected a mapping{keys}, got {_found(err.get('input'))}"
        elif kind == "quantity":
            mark = positions.of_value(loc)
            text = err["msg"]
        else:
            mark = positions.of_value(loc)
            text = f"{_lower_first(err['msg'])}, got {_found(err.get('input'))}"
        problems.append(SpecProblem(file, mark.line, mark.column, dotted(loc), text))
    return problems


def _lower_first(text: str) -> str:
    text = text.replace("Input should be", "expected")
    return text[:1].lower() + text[1:]


def _found(value: object) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "nothing (null)"
    return repr(value)


def _allowed_keys(parent: KeyPath) -> list[str]:
    """The keys a mapping at ``parent`` accepts, from the pydantic models."""
    model: Any = Spec
    for part in parent:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if hasattr(model, "model_fields") else None
        if field is None:
            return []
        model = _model_of(field.annotation)
        if model is None:
            return []
    return list(model.model_fields) if hasattr(model, "model_fields") else []


def _model_of(annotation: Any) -> Any:
    from typing import get_args

    if hasattr(annotation, "model_fields"):
        return annotation
    for arg in get_args(annotation):
        found = _model_of(arg)
        if found is not None:
            return found
    return None


def semantic_problems(loaded: LoadedSpec) -> list[SpecProblem]:
    """Problems that need more than one value to see: the insertion geometry (rule
    'chamfer-geometry')."""
    spec = loaded.spec
    problems: list[SpecProblem] = []
    ins = spec.task.insertion if spec.task else None
    if ins is None:
        return problems

    def add(key: str, text: str) -> None:
        problems.append(loaded.problem(("task", "insertion", key), text, rule="chamfer-geometry"))

    if ins.insertion_axis == ins.lateral_axis:
        add("lateral_axis", f"expected an axis other than the insertion axis "
                            f"'{ins.insertion_axis}', got '{ins.lateral_axis}'")
    # A range must hold at every end: the smallest final depth beyond the deepest chamfer end.
    def low(value: float | Span) -> float:
        return value.low if isinstance(value, Span) else value

    def high(value: float | Span) -> float:
        return value.high if isinstance(value, Span) else value

    for degrees in {math.degrees(low(ins.chamfer_angle)), math.degrees(high(ins.chamfer_angle))}:
        if not 0.0 < degrees < 90.0:
            add("chamfer_angle",
                f"expected an angle strictly between 0 and 90 deg, got {degrees:g} deg")
    z_r, z_d, z_e = ins.reference_final_depth, ins.chamfer_end_depth, ins.slot_end_depth
    if low(z_r) <= high(z_d):
        add("reference_final_depth", "expected a final reference depth beyond the chamfer end "
            f"({high(z_d):g} m), got {low(z_r):g} m")
    if low(z_e) < high(z_d):
        add("slot_end_depth", "expected the slot end at or beyond the chamfer end "
            f"({high(z_d):g} m), got {low(z_e):g} m")
    if low(z_r) <= high(z_e):
        add("reference_final_depth", "expected a final reference depth beyond the slot end "
            f"({high(z_e):g} m), got {low(z_r):g} m")
    return problems
