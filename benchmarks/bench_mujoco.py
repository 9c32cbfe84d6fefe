"""Benchmark: the report's experiment 1 in impedtool and in MuJoCo, at the same 1 ms step.

Run:  pip install mujoco; python benchmarks/bench_mujoco.py
(MuJoCo is a benchmark-only extra; impedtool does not use it.)

The task of specs/planar_insertion.yaml: a 2 cm x 8 cm peg of 0.5 kg (3e-4 kg*m^2 about its
tip) held at its tip by the impedance K_y = 62 N/m, K_z = 3.5 N/m, B = 150 N*s/m on both,
1000 N*m/rad and 100 N*m*s/rad on the tilt, its reference at 2 mm/s from 1 cm above a 45 deg
chamfer 3.25 cm wide and deep into a slot 0.5 mm wider than the peg, 3.25 cm misaligned;
friction 0.3. In MuJoCo: slide joints for the lateral and axial motion and a hinge for the
tilt at the tip, the impedance as affine actuators (force K (ctrl - q) - B qdot, the
reference's speed folded into ctrl), the slot as boxes, contacts condim 3 with an elliptic
cone and solref (-1e5, -20), impedtool's contact stiffness and damping. Each runs the 55 s of
the experiment (the ramp and a 10 s hold). Measured, in the same run:

- the integration alone (impedtool's compiled step loop; MuJoCo's Python loop of mj_step with the
  reference set each step, as a user writes it, and the same with the ramp's control set once
  per 10 steps and mj_step(nstep=10));
- each as a whole process (`/usr/bin/time`, best of 5 rounds taken in turn): for impedtool the command a user
  runs, `impedtool simulate specs/planar_insertion.yaml` (the spec read and validated, its
  units converted, the report printed); for MuJoCo
  this script's run of the model above (interpreter, import, model from XML, run);
- the outcome each gives: inserted or not, and when.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "planar_insertion.yaml"

W, L = 0.02, 0.08
CLEARANCE = 0.0005
HALF = (W + CLEARANCE) / 2
CHAMFER = 0.0325
SLOT_END = 0.05
START = 0.01
OFFSET = 0.0325 + CLEARANCE / 2
SPEED = 0.002
FINAL = 0.08
DURATION = (FINAL + START) / SPEED + 10.0
K_LAT, K_INS, B_LAT, B_INS, K_ROT, B_ROT = 3.5, 62.0, 150.0, 150.0, 1000.0, 100.0


def mjcf() -> str:
    """The task as MJCF (x lateral, z up: depth d is z = -d)."""
    c = math.sqrt(0.5)
    mid_x, mid_z = HALF + CHAMFER / 2, -CHAMFER / 2
    t = 0.01
    face = math.hypot(CHAMFER, CHAMFER) / 2
    boxes = []
    for side in (1, -1):
        boxes.append(f'<geom type="box" pos="{side * (HALF + 0.02)} 0 {-(CHAMFER + SLOT_END) / 2}" '
                     f'size="0.02 0.05 {(SLOT_END - CHAMFER) / 2}"/>')
        boxes.append(f'<geom type="box" pos="{side * (mid_x + t * c)} 0 {mid_z - t * c}" '
                     f'euler="0 {-45 * side} 0" size="{face} 0.05 {t}"/>')
        boxes.append(f'<geom type="box" pos="{side * (HALF + CHAMFER + 0.05)} 0 -0.005" '
                     f'size="0.05 0.05 0.005"/>')
    boxes.append(f'<geom type="box" pos="0 0 {-SLOT_END - 0.005}" size="0.03 0.05 0.005"/>')
    return f"""
<mujoco>
  <option timestep="0.001" gravity="0 0 0" cone="elliptic" integrator="implicitfast"/>
  <default><geom condim="3" friction="0.3 0.005 0.0001" solref="-1e5 -20"/></default>
  <worldbody>
    {"".join(boxes)}
    <body name="peg" pos="{OFFSET} 0 {START}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="tilt" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="3e-4 3e-4 3e-4"/>
      <geom type="box" pos="0 0 {L / 2}" size="{W / 2} 0.01 {L / 2}" mass="0"/>
    </body>
  </worldbody>
  <actuator>
    <general joint="x" biastype="affine" gainprm="{K_LAT}" biasprm="0 {-K_LAT} {-B_LAT}"/>
    <general joint="z" biastype="affine" gainprm="{K_INS}" biasprm="0 {-K_INS} {-B_INS}"/>
    <general joint="tilt" biastype="affine" gainprm="{K_ROT}" biasprm="0 {-K_ROT} {-B_ROT}"/>
  </actuator>
</mujoco>"""


def reference_z(t: float) -> float:
    """ctrl for the axial actuator: the reference position plus B v_ref / K (the damping acts
    on the velocity relative to the reference's)."""
    depth, speed = (-START + SPEED * t, SPEED) if t < (FINAL + START) / SPEED else (FINAL, 0.0)
    return -depth - B_INS * speed / K_INS


def mujoco_run(every: int = 1) -> tuple[float, float | None, float]:
    """(seconds of computing, time to insert, final depth); ctrl set every ``every`` steps."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf())
    data = mujoco.MjData(model)
    steps = round(DURATION / model.opt.timestep)
    inserted = None
    tolerance = 0.25 * CLEARANCE + 1e-4
    start = time.perf_counter()
    data.ctrl[0] = 0.0
    for step in range(0, steps, every):
        data.ctrl[1] = reference_z(step * model.opt.timestep) - START
        mujoco.mj_step(model, data, nstep=every)
        if inserted is None and -(data.qpos[1] + START) >= SLOT_END - tolerance:
            inserted = data.time
    elapsed = time.perf_counter() - start
    return elapsed, inserted, -(float(data.qpos[1]) + START)


def impedtool_run() -> tuple[float, float | None, float]:
    sys.path.insert(0, str(ROOT))
    from impedtool.evaluation.simulate import _run, build_case
    from impedtool.spec.loader import load_spec

    case = build_case(load_spec(SPEC))
    _run(case, duration=1.0)  # imports the step loop's module, outside the timing
    start = time.perf_counter()
    outcome, _ = _run(case)
    return time.perf_counter() - start, outcome.time_to_insert, outcome.final_depth


def whole_process(command: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one process."""
    proc = subprocess.run(["/usr/bin/time", "-f", "%e %M", *command], capture_output=True,
                          text=True, cwd=ROOT, check=False, env=env)
    wall, peak = proc.stderr.strip().splitlines()[-1].split()
    return float(wall), float(peak) / 1024


ROUNDS = 5
"""Whole processes are run in turn, this many rounds, and each keeps its best: the machine's
other load only ever adds time, and taking turns gives each the same chances."""


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "mujoco":  # a child of whole_process
        print(mujoco_run(every=int(sys.argv[2]) if len(sys.argv) > 2 else 1))
        return
    ours = impedtool_run()
    theirs = mujoco_run()
    batched = mujoco_run(every=10)
    print(f"experiment 1, {DURATION:.0f} s simulated at a 1 ms step:")
    for name, (seconds, inserted, depth) in (("impedtool (compiled step loop)", ours),
                                             ("MuJoCo, ctrl each step", theirs),
                                             ("MuJoCo, ctrl each 10 steps", batched)):
        when = f"inserted at {inserted:.2f} s" if inserted is not None else "not inserted"
        print(f"  {name}: {seconds * 1e3:.1f} ms of computing "
              f"({seconds / DURATION * 1e3:.3f} ms per simulated second); {when}, final depth "
              f"{depth * 1e3:.2f} mm")
    here = str(Path(__file__).resolve())
    cli = str(Path(sys.executable).with_name("impedtool"))
    subprocess.run([cli, "simulate", str(SPEC)], capture_output=True, check=False)  # pint's cache
    processes = (
        ("`impedtool simulate SPEC` (spec, units, validation, report)", [cli, "simulate",
         str(SPEC)]),
        ("MuJoCo script, ctrl each step", [sys.executable, here, "mujoco"]),
        ("MuJoCo script, ctrl each 10 steps", [sys.executable, here, "mujoco", "10"]),
    )
    best: dict[str, tuple[float, float]] = {}
    for _ in range(ROUNDS):
        for name, command in processes:
            wall, peak = whole_process(command, None)
            if name not in best or wall < best[name][0]:
                best[name] = (wall, peak)
    print(f"whole processes (best of {ROUNDS}, in turn):")
    for name, (wall, peak) in best.items():
        print(f"  {name}: {wall:.2f} s, peak RSS {peak:.0f} MB")


if __name__ == "__main__":
    main()
