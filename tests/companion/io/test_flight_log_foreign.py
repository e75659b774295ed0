"""Foreign bags in: the deck pose from ROS 1 and ROS 2 bags built here with rosbags' writers."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from companion.io.flight_log import ForeignBagError, read_foreign_deck
from companion.io.flight_log.messages import quat_enu_flu_from_euler_ned_frd

N = 200
RATE_HZ = 20.0


def truth(k: int) -> tuple[float, float, float, float]:
    """(t_s, roll_rad, pitch_rad, heave_up_m) of sample k, NED/FRD angles."""
    t = k / RATE_HZ
    return t, 0.2 * math.sin(2 * math.pi * 0.1 * t), 0.1 * math.cos(2 * math.pi * 0.15 * t), 0.5 * math.sin(t)


def pose_fields(store: Any, k: int, *, t_base_s: float = 1_700_000_000.0) -> tuple[Any, Any]:
    t, roll, pitch, up = truth(k)
    types = store.types
    qx, qy, qz, qw = quat_enu_flu_from_euler_ned_frd(roll, pitch, 0.4)
    ns = round((t_base_s + t) * 1e9)
    header_kwargs: dict[str, Any] = {
        "stamp": types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
        "frame_id": "map",
    }
    if "seq" in types["std_msgs/msg/Header"].__dataclass_fields__:
        header_kwargs["seq"] = k
    header = types["std_msgs/msg/Header"](**header_kwargs)
    pose = types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=3.0, y=4.0, z=up),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
    )
    return header, pose


def check_matches_truth(obs: tuple[Any, ...], *, heave: bool = True) -> None:
    assert len(obs) == N
    for k, o in enumerate(obs):
        t, roll, pitch, up = truth(k)
        assert o.t_s == pytest.approx(t, abs=1e-6)
        assert o.roll_rad == pytest.approx(roll, abs=1e-9)
        assert o.pitch_rad == pytest.approx(pitch, abs=1e-9)
        if heave:
            assert o.pos_ned_m == pytest.approx((4.0, 3.0, -up), abs=1e-12)  # ENU -> NED


def test_ros1_bag_posestamped(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "boat.bag"
    with Writer1(path) as w:
        conn = w.add_connection("/ship/deck_pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        other = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        w.write(
            other,
            1,
            store.serialize_ros1(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"),
        )
        for k in range(N):
            header, pose = pose_fields(store, k)
            msg = store.types["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
            w.write(conn, 10 + k, store.serialize_ros1(msg, "geometry_msgs/msg/PoseStamped"))
    deck = read_foreign_deck(path)
    assert deck.topic == "/ship/deck_pose"
    check_matches_truth(deck.observations)


def _ros2_bag(path: Path, storage: StoragePlugin) -> None:
    store = get_typestore(Stores.ROS2_HUMBLE)
    with Writer2(path, version=9, storage_plugin=storage) as w:
        odom_c = w.add_connection("/boat/odom", "nav_msgs/msg/Odometry", typestore=store)
        imu_c = w.add_connection("/boat/imu", "sensor_msgs/msg/Imu", typestore=store)
        types = store.types
        for k in range(N):
            header, pose = pose_fields(store, k)
            cov = np.zeros(36)
            odom = types["nav_msgs/msg/Odometry"](
                header=header,
                child_frame_id="deck",
                pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
                twist=types["geometry_msgs/msg/TwistWithCovariance"](
                    twist=types["geometry_msgs/msg/Twist"](
                        linear=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                        angular=types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    ),
                    covariance=cov,
                ),
            )
            zero = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
            imu = types["sensor_msgs/msg/Imu"](
                header=header,
                orientation=pose.orientation,
                orientation_covariance=np.zeros(9),
                angular_velocity=zero,
                angular_velocity_covariance=np.zeros(9),
                linear_acceleration=zero,
                linear_acceleration_covariance=np.zeros(9),
            )
            w.write(odom_c, 10 + k, store.serialize_cdr(odom, "nav_msgs/msg/Odometry"))
            w.write(imu_c, 10 + k, store.serialize_cdr(imu, "sensor_msgs/msg/Imu"))


@pytest.mark.parametrize("storage", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_ros2_bag_odometry_and_imu(tmp_path: Path, storage: StoragePlugin) -> None:
    path = tmp_path / "bag2"
    _ros2_bag(path, storage)
    odom = read_foreign_deck(path, topic="/boat/odom")
    assert odom.msgtype == "nav_msgs/msg/Odometry"
    check_matches_truth(odom.observations)
    imu = read_foreign_deck(path, topic="/boat/imu")
    assert imu.msgtype == "sensor_msgs/msg/Imu"
    check_matches_truth(imu.observations, heave=False)
    if storage == StoragePlugin.MCAP:  # the bare file, no metadata.yaml
        bare = read_foreign_deck(path / "bag2.mcap", topic="/boat/odom")
        check_matches_truth(bare.observations)


def test_missing_topic_and_wrong_type_name_the_file_and_the_topics(tmp_path: Path) -> None:
    path = tmp_path / "bag2"
    _ros2_bag(path, StoragePlugin.SQLITE3)
    with pytest.raises(ForeignBagError, match=r"bag2.*no topic '/deck'.*/boat/imu \(sensor_msgs/msg/Imu\)"):
        read_foreign_deck(path, topic="/deck")
    not_a_bag = tmp_path / "notes.bag"
    not_a_bag.write_text("not a bag at all")
    with pytest.raises(ForeignBagError, match=r"notes\.bag.*cannot be read as a ROS 1 bag"):
        read_foreign_deck(not_a_bag)
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(ForeignBagError, match=r"empty_dir.*ROS 2 bag"):
        read_foreign_deck(tmp_path / "empty_dir")
