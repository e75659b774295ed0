"""Foreign bags through the same prediction analysis: ROS 1 PoseStamped, ROS 2 Odometry."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from companion.cli import main
from companion.io.flight_log.messages import quat_enu_flu_from_euler_ned_frd

RATE_HZ = 30.0
DURATION_S = 35.0


def deck_pose(store: Typestore, k: int) -> object:
    """A boat's deck pose (ENU/FLU) at sample k: two roll modes, one pitch mode, heave; stamped."""
    t = k / RATE_HZ
    roll = 0.15 * math.sin(2 * math.pi * 0.09 * t) + 0.05 * math.sin(2 * math.pi * 0.21 * t + 1.0)
    pitch = 0.08 * math.sin(2 * math.pi * 0.13 * t + 0.4)
    qx, qy, qz, qw = quat_enu_flu_from_euler_ned_frd(roll, pitch, 0.0)
    ty = store.types
    ns = 1_700_000_000 * 10**9 + round(t * 1e9)
    hdr = {"stamp": ty["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), "frame_id": "map"}
    if "seq" in ty["std_msgs/msg/Header"].__dataclass_fields__:
        hdr["seq"] = k
    pose = ty["geometry_msgs/msg/Pose"](
        position=ty["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.3 * math.sin(2 * math.pi * 0.1 * t)),
        orientation=ty["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
    )
    return ty["std_msgs/msg/Header"](**hdr), pose


def n_samples() -> int:
    return int(DURATION_S * RATE_HZ)


def check_summary(out: Path) -> dict[str, object]:
    s = json.loads((out / "summary.json").read_text())
    assert s["kind"] == "foreign"
    assert s["config_source"] == "defaults"
    assert s["schedule"] == "synchronous"
    assert s["n_observations"] == n_samples()
    assert s["n_identifications"] >= 2
    for h in s["horizons"]:
        assert h["n"] > 50, h
        # noise-free poses from a few clean modes: the default estimator predicts them closely
        assert h["rms_roll_rad"] < math.radians(1.0), h
    return s


def test_ros1_bag(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    bag = tmp_path / "ship.bag"
    with Writer1(bag) as w:
        conn = w.add_connection("/ship/pad_pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        for k in range(n_samples()):
            header, pose = deck_pose(store, k)  # type: ignore[misc]
            msg = store.types["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
            w.write(conn, 1 + k, store.serialize_ros1(msg, "geometry_msgs/msg/PoseStamped"))
    out = tmp_path / "out"
    assert main(["replay", str(bag), "--out", str(out), "--quiet", "--no-plots"]) == 0
    s = check_summary(out)
    assert s["source_topic"] == "/ship/pad_pose"


def test_ros2_bag_odometry_by_topic_option(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    bag = tmp_path / "bag2"
    ty = store.types
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        odom_c = w.add_connection("/vessel/odometry", "nav_msgs/msg/Odometry", typestore=store)
        w.add_connection("/drone/pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        zero = ty["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        for k in range(n_samples()):
            header, pose = deck_pose(store, k)  # type: ignore[misc]
            odom = ty["nav_msgs/msg/Odometry"](
                header=header,
                child_frame_id="deck",
                pose=ty["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
                twist=ty["geometry_msgs/msg/TwistWithCovariance"](
                    twist=ty["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
                ),
            )
            w.write(odom_c, 1 + k, store.serialize_cdr(odom, "nav_msgs/msg/Odometry"))
    out = tmp_path / "out"
    assert (
        main(["replay", str(bag), "--topic", "/vessel/odometry", "--out", str(out), "--quiet", "--no-plots"])
        == 0
    )
    check_summary(out)


def test_missing_topic_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    bag = tmp_path / "chatter.bag"
    with Writer1(bag) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        w.write(
            conn,
            1,
            store.serialize_ros1(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"),
        )
    assert main(["replay", str(bag), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "chatter.bag" in err
    assert "no deck-pose topic" in err
    assert "/chatter (std_msgs/msg/String)" in err
