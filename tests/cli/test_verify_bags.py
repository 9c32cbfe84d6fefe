"""`verify` reads ROS 2 records directly (issue 39): a rosbag2 folder or file, sqlite3 or MCAP,
gives the same verdict and values as the same data in a CSV; a wrong topic is refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.synthetic import record

pytest.importorskip("rosbags")

SPEC = """\
name: bag
impedance:
  x: {stiffness: 1500 N/m, damping: 600 N*s/m}
verification:
  magnitude_tolerance_db: 3
  parameter_tolerance_percent: 10
"""
START_NS = 1_734_000_000_000_000_000
"""A recording's epoch stamp (2024): seconds of 1.7e9 that the reader must not round."""
STEP_NS = 1_000_000


def _data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    _, x, f = record(1500.0, 600.0, fs=1000.0, duration=30.0, seed=11, cutoff=20.0)
    return np.arange(x.size) * STEP_NS, x, f


def _bag(path: Path, plugin: str, wrench_type: str = "geometry_msgs/msg/WrenchStamped") -> Path:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    Header, Time = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    Vector3, Point = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Point"]
    Quaternion, Pose = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Pose"]
    stamps, x, f = _data()
    with Writer(path, version=9, storage_plugin=getattr(StoragePlugin, plugin)) as writer:
        wrench = writer.add_connection("/ft_sensor/wrench", wrench_type, typestore=store)
        pose = writer.add_connection("/ee_pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        for ns, xi, fi in zip(stamps, x, f, strict=True):
            at = START_NS + int(ns)
            header = Header(stamp=Time(sec=at // 1_000_000_000, nanosec=at % 1_000_000_000),
                            frame_id="tool0")
            if wrench_type.endswith("WrenchStamped"):
                message = types[wrench_type](header=header, wrench=types["geometry_msgs/msg/Wrench"](
                    force=Vector3(x=float(fi), y=0.0, z=0.0),
                    torque=Vector3(x=0.0, y=0.0, z=0.0)))
            else:
                message = types[wrench_type](header=header, point=Point(x=float(fi), y=0.0, z=0.0))
            writer.write(wrench, at, store.serialize_cdr(message, wrench_type))
            posed = types["geometry_msgs/msg/PoseStamped"](header=header, pose=Pose(
                position=Point(x=float(xi), y=0.0, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))
            writer.write(pose, at, store.serialize_cdr(posed, "geometry_msgs/msg/PoseStamped"))
    return path


def _csv(path: Path) -> Path:
    stamps, x, f = _data()
    t = stamps.astype(float) * 1e-9  # as the reader takes them: from the first stamp, in ns
    with path.open("w") as handle:
        handle.write("t,x,fx\n")
        for row in zip(t, x, f, strict=True):
            handle.write(",".join(repr(float(v)) for v in row) + "\n")
    return path


def _verified(cli, tmp_path: Path, record_path: Path) -> dict:
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    run = cli("verify", record_path, "--spec", spec, "--json", "-")
    assert run.exit_code == 0, run.stdout + run.stderr
    return run.json()["results"]["axes"]["x"]


@pytest.mark.parametrize("plugin", ["MCAP", "SQLITE3"])
def test_a_bag_and_the_same_csv_give_the_same_verdict_and_values(cli, tmp_path, plugin):
    bag = _bag(tmp_path / f"run_{plugin.lower()}", plugin)
    from_bag = _verified(cli, tmp_path, bag)
    from_csv = _verified(cli, tmp_path, _csv(tmp_path / "run.csv"))
    for key in ("verdict", "fit", "fit_ci", "coherent_band", "chosen_model", "comparison"):
        assert from_bag[key] == from_csv[key], key
    assert from_bag["fit"]["stiffness"] == pytest.approx(1500, rel=0.02)


def test_the_mcap_file_itself_reads_too(cli, tmp_path):
    bag = _bag(tmp_path / "folder", "MCAP")
    files = list(bag.glob("*.mcap"))
    assert len(files) == 1
    assert _verified(cli, tmp_path, files[0])["verdict"] == "pass"


def test_a_topic_of_the_wrong_type_is_refused_with_its_name(cli, tmp_path):
    bag = _bag(tmp_path / "wrong", "MCAP", wrench_type="geometry_msgs/msg/PointStamped")
    run = cli("verify", bag, "--force-topic", "/ft_sensor/wrench")
    assert run.exit_code == 2
    assert "topic /ft_sensor/wrench is geometry_msgs/msg/PointStamped" in run.stderr
    assert "expected geometry_msgs/msg/WrenchStamped" in run.stderr
    unnamed = cli("verify", bag)
    assert unnamed.exit_code == 2 and "no topics of geometry_msgs/msg/WrenchStamped" in unnamed.stderr
