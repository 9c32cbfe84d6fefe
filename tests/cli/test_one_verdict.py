"""One spec, one verdict (issue 24), over random specs: whenever `derive`, `stability`,
`simulate` or `verify` fails the spec's own design, `check` fails it, and `derive` and
`stability` agree on its stability, design by design.

The specs are the new user's insertion of issue 24 with every number drawn: the design, the
geometry and friction, the force limit, the arm's delay and rate, the environment. Hypothesis,
derandomised (tests/conftest.py's profile): the same specs every run.
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from tests.support import SPECS

SPEC = """\
name: random-peg
task:
  force_limit: {force} N
  axes:
    x: {{max_position_error: 1 mm}}
    z: {{max_position_error: 1 cm}}
  insertion:
    insertion_axis: z
    lateral_axis: x
    chamfer_angle: {angle} deg
    friction: {friction}
    lateral_misalignment: {misalignment} mm
    chamfer_end_depth: 2 mm
    slot_end_depth: 3 cm
    reference_final_depth: 4 cm
controller:
  sample_period: {period} ms
manipulator:
  delay: {delay} ms
  axes:
    translational: {{inertia: 8 kg, damping: 400 N*s/m, stiffness: 20 kN/m}}
environment:
  axes:
    translational: {{stiffness: {environment} N/m}}
impedance:
  translational: {{damping: {damping} N*s/m}}
  z: {{stiffness: {k_z} N/m}}
  x: {{stiffness: {k_x} N/m}}
simulation:
  peg: {{width: 20 mm, length: 8 cm}}
  hold_time: 4 s
"""


NEW_USER = {"force": 20.0, "angle": 45, "friction": 0.3, "misalignment": 1.0, "period": 30,
            "delay": 30, "environment": 1e4, "k_z": 500.0, "k_x": 200.0}


def _log(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log(lo), math.log(hi)).map(lambda v: float(f"{math.exp(v):.3g}"))


specs = st.fixed_dictionaries({
    "force": _log(5.0, 60.0), "angle": st.sampled_from([35, 45, 55]),
    "friction": st.sampled_from([0.1, 0.3, 0.6]), "misalignment": _log(0.3, 2.5),
    "period": st.sampled_from([1, 10, 30]), "delay": st.sampled_from([0, 10, 30]),
    "environment": _log(2e3, 5e4), "damping": _log(50.0, 2000.0),
    "k_z": _log(100.0, 5000.0), "k_x": _log(50.0, 3000.0),
})


# The cli fixture holds no state between runs (each call is a fresh CliRunner invocation).
# No shrinking: a failing spec is printed as drawn, at once (each example runs six commands).
@settings(max_examples=8, suppress_health_check=[HealthCheck.function_scoped_fixture],
          phases=[Phase.explicit, Phase.generate])
@given(values=specs)
# The issue's own spec (every command but check used to disagree: unstable at B = 100) and
# the same spec with a damping the loop holds (every command passes).
@example(values=dict(NEW_USER, damping=100.0))
@example(values=dict(NEW_USER, damping=300.0))
def test_check_fails_whatever_another_command_fails(values, cli, tmp_path_factory):
    spec = tmp_path_factory.mktemp("spec") / "random.yaml"
    spec.write_text(SPEC.format(**values))
    codes = {c: cli(c, spec).exit_code for c in ("derive", "stability", "simulate", "check")}
    assert set(codes.values()) <= {0, 1}, codes
    if values == dict(NEW_USER, damping=100.0):
        assert codes == dict.fromkeys(codes, 1)
    if values == dict(NEW_USER, damping=300.0):
        assert codes == dict.fromkeys(codes, 0)
    failed = [c for c in ("derive", "stability", "simulate") if codes[c] == 1]
    if failed:
        assert codes["check"] == 1, (values, codes)
    derived = cli("derive", spec, "--json", "-").json()["results"]["stability"]["axes"]
    judged = cli("stability", spec, "--json", "-").json()["results"]["axes"]
    assert set(derived) == set(judged)
    for axis, entry in judged.items():
        mine, theirs = derived[axis].get("design") or {}, entry.get("design") or {}
        assert mine.get("stable") == theirs.get("stable"), (values, axis)


def test_check_fails_a_spec_whose_measurements_fail_verify(cli, tmp_path):
    # verify's side: the spec's design against a record of another impedance fails verify, and
    # check (rule measured-evidence), whose run is verify's.
    spec = tmp_path / "s.yaml"
    (tmp_path / "measurements").mkdir()
    record = (SPECS / "measurements" / "testbed_x_force.csv").read_text()
    (tmp_path / "measurements" / "x.csv").write_text(record)
    spec.write_text("name: wrong\nimpedance:\n  x: {stiffness: 10 lbf/in, damping: 3 lbf*s/in}\n"
                    "verification:\n  parameter_tolerance_percent: 10\n"
                    "  measurements: [measurements/x.csv]\n")
    assert cli("verify", "--spec", spec).exit_code == 1
    assert cli("check", spec).exit_code == 1


def test_design_gives_the_same_remedies_beside_a_busy_process(tmp_path):
    # Remedies used to be searched under wall-clock budgets (10 s each, 30 s in all): a loaded
    # machine gave other remedies. They are bounded by solves now: the JSON of an idle run and
    # of a run beside a CPU-bound process are byte-identical.
    import subprocess
    import sys

    spec = tmp_path / "jam.yaml"
    spec.write_text((SPECS / "planar_insertion_uncertain.yaml").read_text().replace(
        "friction: 0.2..0.5", "friction: 0.2..0.95"))
    args = [sys.executable, "-m", "impedtool", "design", str(spec), "--json", "-"]
    idle = subprocess.run(args, capture_output=True, text=True, timeout=120)
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        busy = subprocess.run(args, capture_output=True, text=True, timeout=120)
    finally:
        for b in burners:
            b.kill()
            b.wait()
    assert idle.returncode == busy.returncode == 1
    assert '"remedies": [' in idle.stdout and '"option": "friction"' in idle.stdout
    assert busy.stdout == idle.stdout
