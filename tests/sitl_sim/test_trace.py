"""Recorded decks: CSV and ROS 2 bags read, resampled smoothly, clear errors for bad files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sitl_sim.seas import SeaError, make_deck_motion
from sitl_sim.trace import TraceDeck, TraceError, load_trace


def _write_csv(path: Path, header: str, t: np.ndarray, cols: list[np.ndarray]) -> None:
    lines = [header] + [",".join(f"{v:.9g}" for v in row) for row in zip(t, *cols, strict=True)]
    path.write_text("\n".join(lines) + "\n")


def test_csv_in_degrees_and_heave_is_played_in_rad_and_ned(tmp_path: Path) -> None:
    t = np.arange(0.0, 60.0, 1.0 / 30.0) + 0.002 * np.sin(np.arange(1800))  # uneven stamps
    roll_deg = 12.0 * np.sin(2 * math.pi * 0.1 * t)
    pitch_deg = 5.0 * np.cos(2 * math.pi * 0.13 * t)
    heave_m = 0.8 * np.sin(2 * math.pi * 0.08 * t) + 3.0
    path = tmp_path / "deck.csv"
    _write_csv(
        path, "time [s],roll [deg],pitch (deg),heave [m],speed [kn]", t, [roll_deg, pitch_deg, heave_m, t]
    )
    deck = make_deck_motion(f"trace:{path}", 4)
    assert isinstance(deck, TraceDeck)
    assert deck.scenario == "trace:deck.csv"
    q = np.linspace(1.0, 58.0, 200)
    r, p, z = deck.sample(q)
    np.testing.assert_allclose(r, np.radians(12.0 * np.sin(2 * math.pi * 0.1 * q)), atol=2e-4)
    np.testing.assert_allclose(p, np.radians(5.0 * np.cos(2 * math.pi * 0.13 * q)), atol=2e-4)
    # Heave up -> z down, about the record's mean.
    expect = (heave_m.mean() - 3.0) - 0.8 * np.sin(2 * math.pi * 0.08 * q)
    np.testing.assert_allclose(z, expect, atol=5e-3)


def test_beyond_the_record_the_deck_plays_back_continuously(tmp_path: Path) -> None:
    t = np.linspace(0.0, 20.0, 401)
    deck = TraceDeck(
        scenario="x",
        seed=0,
        t_s=t,
        roll_rad=0.1 * np.sin(t),
        pitch_rad=0.05 * t / 20.0,
        z_ned_m=np.zeros_like(t),
    )
    q = np.linspace(0.0, 100.0, 100001)
    r, p, _ = deck.sample(q)
    assert float(np.max(np.abs(np.diff(r)))) < 1e-3  # no jump anywhere, even at 20, 40, 60 s
    assert float(np.max(np.abs(np.diff(p)))) < 1e-3
    np.testing.assert_allclose(deck.sample(np.array([25.0]))[0], deck.sample(np.array([15.0]))[0])
    rr, _, _ = deck.rates(np.array([5.0, 35.0]))
    assert rr[0] == pytest.approx(0.1 * math.cos(5.0), abs=1e-3)
    assert rr[1] == pytest.approx(-0.1 * math.cos(5.0), abs=1e-3)  # 35 s plays 5 s backwards


@pytest.mark.parametrize(
    ("header", "match"),
    [
        ("t [s],roll,pitch [deg],heave [m]", "no unit"),
        ("t [s],roll [grad],pitch [deg],heave [m]", "unknown angle unit"),
        ("t [s],pitch [deg],heave [m],x [m]", "no 'roll'"),
        ("t [s],roll [deg],pitch [deg],x [m]", "heave"),
    ],
)
def test_bad_csv_headers_say_what_is_wrong(tmp_path: Path, header: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    t = np.arange(10.0)
    _write_csv(path, header, t, [t, t, t])
    with pytest.raises(SeaError, match=match):
        make_deck_motion(f"trace:{path}", 0)


def test_bad_values_and_missing_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(SeaError, match="not found"):
        make_deck_motion(f"trace:{tmp_path / 'nope.csv'}", 0)
    path = tmp_path / "nan.csv"
    path.write_text("t [s],roll [rad],pitch [rad],z [m]\n0,0,0,0\n1,nan,0,0\n2,0,0,0\n3,0,0,0\n4,0,0,0\n")
    with pytest.raises(TraceError, match="non-finite"):
        load_trace(str(path))
    path.write_text("t [s],roll [rad],pitch [rad],z [m]\n0,0,0,0\n1,abc,0,0\n")
    with pytest.raises(TraceError, match="not a number"):
        load_trace(str(path))
    path.write_text("t [s],roll [deg],pitch [rad],z [m]\n0,0,0,0\n1,0,0,0\n1,0,0,0\n3,0,0,0\n4,0,0,0\n")
    with pytest.raises(TraceError, match="increasing"):
        load_trace(str(path))
    path.write_text("t [s],roll [rad],pitch [rad],z [m]\n0,30,0,0\n1,0,0,0\n2,0,0,0\n3,0,0,0\n")
    with pytest.raises(TraceError, match="90 deg"):
        load_trace(str(path))


def test_a_ros2_mcap_pose_topic_is_read_in_ned(tmp_path: Path) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    pose_t = ts.types["geometry_msgs/msg/PoseStamped"]
    hdr_t, time_t = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    point_t, quat_t, pose_inner = (
        ts.types["geometry_msgs/msg/Point"],
        ts.types["geometry_msgs/msg/Quaternion"],
        ts.types["geometry_msgs/msg/Pose"],
    )
    bag = tmp_path / "bag"
    times = np.arange(0.0, 10.0, 0.05)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/deck/pose", pose_t.__msgtype__, typestore=ts)
        other = w.add_connection("/other", "std_msgs/msg/Header", typestore=ts)
        for t in times:
            roll, pitch = 0.2 * math.sin(t), 0.1 * math.cos(t)  # ROS ENU/FLU
            cr, sr, cp, sp = math.cos(roll / 2), math.sin(roll / 2), math.cos(pitch / 2), math.sin(pitch / 2)
            q = quat_t(x=sr * cp, y=cr * sp, z=-sr * sp, w=cr * cp)
            stamp = time_t(sec=int(t) + 100, nanosec=round((t % 1.0) * 1e9))
            msg = pose_t(
                header=hdr_t(stamp=stamp, frame_id="map"),
                pose=pose_inner(position=point_t(x=0.0, y=0.0, z=0.5 * math.sin(t)), orientation=q),
            )
            w.write(conn, int(t * 1e9), ts.serialize_cdr(msg, pose_t.__msgtype__))
            w.write(
                other, int(t * 1e9), ts.serialize_cdr(hdr_t(stamp=stamp, frame_id="x"), "std_msgs/msg/Header")
            )
    files = sorted(bag.glob("*.mcap"))
    assert files
    for spec in (str(files[0]), f"{files[0]}@/deck/pose", str(bag)):
        deck = load_trace(spec)
        r, p, _ = deck.sample(np.array([2.0, 5.0]))
        np.testing.assert_allclose(r, 0.2 * np.sin([2.0, 5.0]), atol=2e-3)
        np.testing.assert_allclose(p, -0.1 * np.cos([2.0, 5.0]), atol=2e-3)  # FLU pitch -> FRD pitch
        assert deck.duration_s == pytest.approx(times[-1], abs=1e-6)
    with pytest.raises(TraceError, match="no topic '/nope'"):
        load_trace(f"{files[0]}@/nope")
