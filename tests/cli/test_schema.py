"""`impedtool schema` is as strict as the tool where JSON Schema can say it: every shipped spec
validates, what the loader refuses for a reason a schema can express is refused by the schema
too, and each property carries its documentation and unit (what an editor shows)."""

from __future__ import annotations

import json
from typing import Any

import pytest
import yaml
from jsonschema import Draft202012Validator

from tests.support import SPECS


@pytest.fixture(scope="module")
def validator(request) -> Draft202012Validator:
    from impedtool.spec.schema import spec_json_schema

    schema = spec_json_schema()
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


@pytest.mark.parametrize("spec", sorted(p.name for p in SPECS.glob("*.yaml")))
def test_every_shipped_spec_validates(validator, spec):
    data = yaml.safe_load((SPECS / spec).read_text())
    errors = [e.message for e in validator.iter_errors(data)]
    assert errors == []


BASE = "name: s\n"
REFUSED = [
    # (spec text, what the tool's message names) -- each a reason JSON Schema can express. Not
    # expressible, and left to the tool: a unit of the wrong dimension within a ratio ('3 s/m'
    # for a stiffness), and a string beyond the tool's 1e15 SI bound ('1e14 km').
    (BASE + "impedance:\n  z: {stiffness: -5 N/m}\n", "must not be negative"),
    (BASE + "impedance:\n  z: {stiffness: -5}\n", "must not be negative"),
    (BASE + "impedance:\n  z: {stiffness: 3 kg}\n", "expected a stiffness"),
    (BASE + "impedance:\n  z: {stiffness: soft}\n", "expected a stiffness"),
    (BASE + "impedance:\n  q: {stiffness: 5}\n", "q"),
    (BASE + "impedance:\n  z: {stifness: 5}\n", "stifness"),
    (BASE + "controller: {sample_period: 0 ms}\n", "must be positive"),
    (BASE + "controller: {filter: zoh}\n", "zoh"),
    (BASE + "controller: {architecture: joint-based}\n", "joint-based"),
    (BASE + "export: {target: kuka}\n", "kuka"),
    (BASE + "export: {target: franka, rate: 0 Hz}\n", "must be positive"),
    (BASE + "task: {force_limit: 0 N}\n", "must be positive"),
    (BASE + "unknown_section: 1\n", "unknown_section"),
    ("description: no name\n", "name"),
    # Issue 26's cases a pattern can see: a decimal comma, a leading zero, an angle in a
    # translational unit, a power tower, a power above 12, an exponent no float holds.
    (BASE + "impedance:\n  z: {stiffness: '1,5 N/m'}\n", "stiffness"),
    (BASE + "impedance:\n  z: {stiffness: '05 N/m'}\n", "stiffness"),
    (BASE + "impedance:\n  z: {stiffness: 100 N/m/rad}\n", "stiffness"),
    (BASE + "impedance:\n  z: {stiffness: '10**10**10 N/m'}\n", "stiffness"),
    (BASE + "impedance:\n  z: {stiffness: '1 N*m**13/m**14'}\n", "stiffness"),
    (BASE + "impedance:\n  z: {stiffness: 1e-400 N/m}\n", "stiffness"),
    (BASE + "impedance:\n  z: {stiffness: 1e123 N/m}\n", "stiffness"),
    # YAML's .nan, which every JSON Schema bound lets through unless the schema says so.
    (BASE + "impedance:\n  z: {stiffness: .nan}\n", "stiffness"),
    # A right-angle chamfer, in degrees.
    (BASE + "task:\n  insertion: {chamfer_angle: 90 deg, friction: 0.2,\n"
            "    lateral_misalignment: 1 cm, chamfer_end_depth: 1 cm, slot_end_depth: 2 cm,\n"
            "    reference_final_depth: 3 cm}\n", "chamfer"),
    # A range written high..low, in SI, with the unit once, and with the same unit twice.
    (BASE + "task:\n  insertion: {chamfer_angle: 45 deg, friction: 0.5..0.2,\n"
            "    lateral_misalignment: 1 cm, chamfer_end_depth: 1 cm, slot_end_depth: 2 cm,\n"
            "    reference_final_depth: 3 cm}\n", "LO <= HI"),
    (BASE + "task:\n  insertion: {chamfer_angle: 49..41 deg, friction: 0.2,\n"
            "    lateral_misalignment: 1 cm, chamfer_end_depth: 1 cm, slot_end_depth: 2 cm,\n"
            "    reference_final_depth: 3 cm}\n", "LO <= HI"),
    (BASE + "environment:\n  axes:\n    z: {stiffness: 3.5 kN/m..3 kN/m}\n", "LO <= HI"),
    # A right-angle chamfer, given in radians as a plain number.
    (BASE + "task:\n  insertion: {chamfer_angle: 1.5707963267948966, friction: 0.2,\n"
            "    lateral_misalignment: 1 cm, chamfer_end_depth: 1 cm, slot_end_depth: 2 cm,\n"
            "    reference_final_depth: 3 cm}\n", "chamfer"),
]


@pytest.mark.parametrize(("text", "named"), REFUSED)
def test_what_the_tool_refuses_the_schema_refuses(cli, tmp_path, validator, text, named):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    run = cli("derive", spec)
    assert run.exit_code == 2 and named in run.stderr
    assert list(validator.iter_errors(yaml.safe_load(text))), "the schema accepts it"


def _properties(node: Any, path: str = "") -> list[tuple[str, dict[str, Any]]]:
    out = []
    if isinstance(node, dict):
        for name, prop in (node.get("properties") or {}).items():
            out.append((f"{path}.{name}", prop))
        for key, value in node.items():
            out += _properties(value, f"{path}.{key}" if key != "properties" else path)
    elif isinstance(node, list):
        for item in node:
            out += _properties(item, path)
    return out


def test_each_property_has_its_description_and_quantities_their_unit(cli):
    schema = json.loads(cli("schema").stdout)
    props = _properties(schema)
    assert len(props) > 80
    for where, prop in props:
        if set(prop) <= {"$ref"} or ("$ref" in prop and "description" not in prop):
            continue  # a section: its model's own description applies
        assert prop.get("description"), where
        branches = prop.get("anyOf", [])
        if any(b.get("type") == "string" and "pattern" in b for b in branches):
            assert prop.get("x-unit"), where
            assert prop["x-unit"] in prop["description"], where


def test_the_schema_tells_a_descending_range_as_the_loader_does():
    # Reference: the loader's own comparison of the two ends (exact decimals here), on ranges
    # a pattern can compare: plain decimals, in SI or with the same unit. hypothesis draws the
    # ends (derandomised in CI), half of them sharing leading digits with the other end.
    import re
    from decimal import Decimal

    from hypothesis import given, settings
    from hypothesis import strategies as st

    from impedtool.spec.models import descending_range_pattern

    pattern = re.compile(descending_range_pattern())
    integer = st.one_of(st.just("0"), st.integers(1, 10**12).map(str))
    fraction = st.text("0123456789", min_size=1, max_size=6)
    decimal = st.builds(lambda i, f, has: f"{i}.{f}" if has else i, integer, fraction,
                        st.booleans())

    @settings(max_examples=1000)
    @given(decimal, decimal, st.integers(0, 12), st.booleans(),
           st.sampled_from(["{a}..{b}", "{a} .. {b} N/m", "{a} cm..{b} cm", "{a}..{b}deg"]))
    def check(a: str, b: str, keep: int, share: bool, form: str) -> None:
        if share:  # the high end starts with the low end's first digits
            b = a[:keep] + b[min(keep, len(b)):]
            if not re.fullmatch(r"(0|[1-9]\d*)(\.\d+)?", b):
                return
        assert bool(pattern.search(form.format(a=a, b=b))) == (Decimal(a) > Decimal(b))

    check()
    # What a pattern cannot compare is left to the loader (which refuses it): two units,
    # exponents, signs.
    for text in ("3.5 cm..30 mm", "5e-1..2e-1", "+0.5..0.2"):
        assert not pattern.search(text)
