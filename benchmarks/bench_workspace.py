"""Benchmark: the design judged over a workspace of many poses, as `stability` does it.

Run:  python benchmarks/bench_workspace.py [POSES]
The shipped iiwa example (specs/iiwa_peg_workspace.yaml: a KUKA iiwa 14 from its URDF, the
torque-based law at 1 kHz with a 1 ms delay, three task axes against 20 kN/m) at POSES random
configurations within the joints' ranges (default 1000, seed 0). Measured in the same run:

- impedtool, all of it: per pose Lambda, the effective inertia, friction, force capacity and
  condition, and per axis the exact sampled verdict, stiffness margin and delay margin
  (`impedtool.analysis.workspace.analyse_poses`), on 1 process and on all cores;
- the dynamics alone (MuJoCo's M(q) and J(q), Lambda per pose);
- what a user would otherwise write for the verdict alone: per pose and axis, python-control's
  `c2d` of the arm's axis with the delay as states, the law closed around it, and its poles
  (no margins).

The verdicts of the two are compared pose by pose. Then the same 1000 configurations as a spec
(`robot.workspace.configurations`): the workspace as `stability` judges it
(`impedtool.evaluation.workspace.spec_workspace`: each pose's dynamics and per-axis values,
the verdicts and margins, the worst poses and the coupled loop at them), and the whole
`impedtool stability SPEC --json -` as a new process (start-up, the nominal pose's analysis,
the report).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from impedtool.analysis.stability.analysis import StabilityOptions  # noqa: E402
from impedtool.analysis.workspace import PoseTask, analyse_poses, pose_loops  # noqa: E402
from impedtool.core.parallel import default_jobs  # noqa: E402
from impedtool.evaluation import robot as spec_robot  # noqa: E402
from impedtool.spec import load_spec, resolve  # noqa: E402


def python_control_stable(inertia: float, friction: float, k_env: float, k: float, d: float,
                          period: float, samples: int) -> bool:
    """The user's script: the axis x'' = (u - Ke x - b x') / m, ZOH-sampled by python-control,
    the whole-sample delay as z^-samples, u = -(K x + D v), its closed-loop poles."""
    import control

    plant = control.ss([[0, 1], [-k_env / inertia, -friction / inertia]], [[0], [1 / inertia]],
                       np.eye(2), [[0], [0]])
    sampled = control.c2d(plant, period, "zoh")
    delay = control.tf([1], [1] + [0] * samples, period)
    gain = control.ss([], [], [], [[k, d]], period)
    loop = control.feedback(control.series(delay, sampled), gain)  # u = r - (K x + D v)
    return bool(np.all(np.abs(control.poles(loop)) < 1.0))


def judged(loaded):  # type: ignore[no-untyped-def]
    """The spec's controller, its loops at the nominal pose, designs and required margins."""
    control_section = resolve.controller(loaded)
    loops = spec_robot.contact_loops(loaded, None, control_section)
    designs = {a: resolve.stability_design(loaded, a) for a in loops}
    st = loaded.spec.stability
    assert st is not None
    options = StabilityOptions(required_stiffness_margin=st.required_stiffness_margin,
                               required_delay_margin=st.required_delay_margin)
    return control_section, loops, designs, options


def main() -> None:
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    loaded = load_spec(ROOT / "specs" / "iiwa_peg_workspace.yaml")
    arm = spec_robot.robot_arm(loaded)
    assert arm is not None
    control_section, base, designs, options = judged(loaded)
    rng = np.random.default_rng(0)
    ranges = np.array(list(arm.joint_ranges()))
    configurations = rng.uniform(0.8 * ranges[:, 0], 0.8 * ranges[:, 1], size=(count, arm.dof))
    tasks_of = resolve.task_design(loaded).task

    start = time.perf_counter()
    poses = [arm.pose(q) for q in configurations]
    dynamics = time.perf_counter() - start
    tasks = []
    for i, pose in enumerate(poses):
        try:
            values = spec_robot.robot_axes(loaded, pose, i)
        except Exception:  # noqa: BLE001  (a singular pose: left out of both)
            continue
        tasks.append(PoseTask(i, pose, pose_loops(base, values), designs, tasks_of, options))
    analyse_poses(tasks[:5], jobs=1)  # imports and caches warmed, as in a worker
    one = time.perf_counter()
    serial = analyse_poses(tasks[:100], jobs=1)
    one = (time.perf_counter() - one) * len(tasks) / 100
    start = time.perf_counter()
    verdicts = analyse_poses(tasks, jobs=default_jobs())
    parallel = time.perf_counter() - start

    import control  # noqa: F401  (imported once, outside the timing)

    period = control_section.sample_period or 1e-3
    samples = round(next(iter(base.values())).arm.delay / period)
    start = time.perf_counter()
    agree = 0
    checked = min(len(tasks), 200)
    for task, verdict in zip(tasks[:checked], verdicts[:checked], strict=True):
        ok = all(python_control_stable(loop.arm.inertia, loop.arm.damping,
                                       loop.environment.stiffness, designs[a].k, designs[a].b,
                                       period, samples)
                 for a, loop in task.loops.items())
        agree += ok == all(verdict.stable.values())
    baseline = (time.perf_counter() - start) * len(tasks) / checked
    print(f"poses: {len(tasks)} of {count} (singular ones left out), {len(base)} axes each, "
          f"{default_jobs()} cores")
    print(f"  MuJoCo dynamics (M, J, Lambda) for every pose: {dynamics:.3f} s")
    print(f"  impedtool, verdicts and margins, 1 process (from 100 poses): {one:.2f} s")
    print(f"  impedtool, verdicts and margins, {default_jobs()} processes: {parallel:.2f} s "
          f"({parallel / len(tasks) * 1e3:.2f} ms per pose)")
    print(f"  python-control script, verdicts only, 1 process (from {checked} poses): "
          f"{baseline:.2f} s")
    print(f"  verdicts agree at {agree} of {checked} poses")
    assert serial[0].stable == verdicts[0].stable
    as_spec(configurations)


def as_spec(configurations: np.ndarray) -> None:
    """The configurations as the shipped spec's workspace: spec_workspace in this process, and
    the whole command as a new one."""
    import shutil
    import subprocess
    import tempfile

    from impedtool.evaluation.workspace import spec_workspace

    text = (ROOT / "specs" / "iiwa_peg_workspace.yaml").read_text().split("    configurations:")[0]
    rows = "\n".join("      - [" + ", ".join(f"{v:.6f}" for v in q) + "]" for q in configurations)
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "robots").mkdir()
        shutil.copy(ROOT / "specs" / "robots" / "iiwa14.urdf", Path(tmp) / "robots")
        spec = Path(tmp) / "workspace.yaml"
        spec.write_text(text + "    configurations:\n" + rows + "\n")
        loaded = load_spec(spec)
        _, loops, designs, options = judged(loaded)
        times = []
        for _ in range(3):
            spec_robot._loaded_arm.cache_clear()  # the model loaded anew, as in a new process
            start = time.perf_counter()
            workspace = spec_workspace(loaded, loops, designs, options)
            times.append(time.perf_counter() - start)
        assert workspace is not None
        whole = []
        for _ in range(3):
            start = time.perf_counter()
            run = subprocess.run([sys.executable, "-m", "impedtool", "stability", str(spec),
                                  "--json", "-"], capture_output=True, check=False)
            whole.append(time.perf_counter() - start)
            assert run.returncode in (0, 1), run.stderr
    print(f"as a spec of {len(configurations)} configurations ({default_jobs()} cores, best of 3):")
    print(f"  the workspace as stability judges it (spec_workspace): {min(times):.2f} s")
    print(f"  the whole `impedtool stability SPEC --json -`, a new process: {min(whole):.2f} s")


if __name__ == "__main__":
    main()
