"""What viewers (Foxglove, ros2 bag) expect of a flight log: a timeline starting at the run's start,
/tf, CameraInfo and the text log as rcl_interfaces/Log."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from mcap.reader import make_reader

from companion import __version__
from companion.config import Config, dump_toml
from companion.config.sections.flight_log import FlightLogConfig
from companion.core.records import DeckObservation, UavState
from companion.io.flight_log import (
    FlightLogger,
    RunInfo,
    Topic,
    epoch_offset_ns_now,
    read_flight_log,
)


def uav(t_s: float) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(1.0, 2.0, -3.0),
        vel_ned_m_s=(0.0, 0.0, 0.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=0.0,
    )


def deck(t_s: float) -> DeckObservation:
    return DeckObservation(
        t_s=t_s,
        pos_ned_m=(0.0, 0.0, 0.5),
        roll_rad=0.1,
        pitch_rad=0.0,
        yaw_rad=0.0,
        tilt_noise_rad=0.01,
        pos_noise_m=0.02,
    )


def test_a_log_starts_at_the_run_and_carries_tf_camera_info_and_the_text_log(tmp_path: Path) -> None:
    t0 = time.monotonic()  # the app's clock: seconds since boot, far from UNIX time
    logger = FlightLogger(
        tmp_path / "run",
        run_info=RunInfo(
            software_version=__version__,
            config_toml=dump_toml(Config()),
            command="test",
            epoch_offset_ns=epoch_offset_ns_now(t0),
        ),
        cfg=FlightLogConfig(),
    )
    for k in range(3):
        t = t0 + 0.1 * k
        logger.log(uav(t))
        logger.log(deck(t))
    logging.getLogger("companion.test").warning("deck confidence low", extra={"confidence": 0.4})
    logger.close()

    with (tmp_path / "run" / "run.mcap").open("rb") as f:
        msgs = [(ch.topic, schema.name, m.log_time) for schema, ch, m in make_reader(f).iter_messages()]
    info = read_flight_log(tmp_path / "run").run_info
    assert info is not None
    assert info.t_start_s == t0
    start_ns = info.start_unix_ns
    assert start_ns is not None
    assert abs(start_ns - time.time_ns()) < 60e9  # a UNIX time, not boot time
    assert msgs[0][0] == Topic.RUN_INFO
    assert min(t for _, _, t in msgs) - start_ns < 1e9
    types = {topic: name for topic, name, _ in msgs}
    assert types[Topic.TF] == "tf2_msgs/msg/TFMessage"
    assert types[Topic.CAMERA_INFO] == "sensor_msgs/msg/CameraInfo"
    assert types[Topic.ROSOUT] == "rcl_interfaces/msg/Log"
    assert f"zerotilt.start_unix_ns: '{start_ns}'" in (tmp_path / "run" / "metadata.yaml").read_text()

    lines = read_flight_log(tmp_path / "run").text_log
    assert lines[0].message == f"run started: zerotilt {__version__} test"  # /rosout from the start
    (line,) = [t for t in lines if t.name == "companion.test"]
    assert line.level == "warn"
    assert line.message == "deck confidence low confidence=0.4"
    assert abs(line.t_s - (t0 + 0.2)) < 5.0  # on the process clock


def test_tf_names_the_drone_and_the_deck_frames(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from companion.io.flight_log import build_typestore

    logger = FlightLogger(
        tmp_path / "run",
        run_info=RunInfo(software_version="x", config_toml="", command="t"),
        cfg=FlightLogConfig(),
    )
    logger.log(uav(1.0))
    logger.log(deck(1.0))
    logger.close()
    with AnyReader([tmp_path / "run"], default_typestore=build_typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == Topic.TF]
        frames = []
        for conn, _, data in reader.messages(connections=conns):
            for tr in reader.deserialize(data, conn.msgtype).transforms:  # type: ignore[attr-defined]
                frames.append((tr.header.frame_id, tr.child_frame_id, tr.transform.translation.z))
    # ENU: the drone 3 m up (NED down -3), the deck 0.5 m below the origin
    assert frames == [("map", "base_link", 3.0), ("map", "deck", -0.5)]


def test_the_run_information_reads_alone_from_new_old_and_broken_logs(tmp_path: Path) -> None:
    from companion.io.flight_log import read_run_info

    logger = FlightLogger(
        tmp_path / "run",
        run_info=RunInfo(software_version="x", config_toml="", command="t", t_start_s=5.0),
        cfg=LogsConfig(),
    )
    logger.log(uav(6.0))
    logger.close()
    info = read_run_info(tmp_path / "run")
    assert info == read_flight_log(tmp_path / "run").run_info
    assert info is not None
    assert info.t_start_s == 5.0
    old = read_run_info(Path(__file__).parent / "fixtures" / "log-9397723" / "every-kind")
    assert old is not None
    assert old.t_start_s is None  # written before the start was recorded
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 40)
    assert read_run_info(tmp_path / "junk.mcap") is None
    assert read_run_info(tmp_path / "missing") is None
