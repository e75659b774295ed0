"""Flight log: round trip, independent MCAP validation, frames at the ROS boundary, bad input."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

from companion import __version__
from companion.config import Config, dump_toml, loads_config
from companion.config.sections.flight_log import FlightLogConfig
from companion.core.mission.records import Landed, MissionCommand, ModeRequest, Reference
from companion.core.pipeline import VehicleStatus
from companion.core.records import (
    DeckObservation,
    DeckPrediction,
    PadPoseInCamera,
    UavState,
    VelocitySetpoint,
)
from companion.io.flight_log import (
    CameraFrame,
    ControlTick,
    CoreStart,
    FlightLogger,
    FlightLogWriter,
    FrameEvent,
    HealthReport,
    Identification,
    IdentificationStarted,
    LogReadError,
    MissionTransition,
    ModeEstimate,
    MpcSolution,
    PredictionRecord,
    RunInfo,
    Topic,
    build_typestore,
    new_log_path,
    read_flight_log,
)
from companion.io.flight_log.messages import (
    TOPIC_TYPES,
    _Codec,
    decode,
    encode,
    euler_ned_frd_from_quat_enu_flu,
    quat_enu_flu_from_euler_ned_frd,
)

EPOCH_NS = 1_765_000_000_123_456_789


def run_info(command: str = "test") -> RunInfo:
    return RunInfo(
        software_version=__version__,
        config_toml=dump_toml(Config()),
        command=command,
        epoch_offset_ns=EPOCH_NS,
    )


def deck(t_s: float) -> DeckObservation:
    return DeckObservation(
        t_s=t_s,
        pos_ned_m=(1.5, -2.0, 0.25 * math.sin(t_s)),
        roll_rad=0.2 * math.sin(0.6 * t_s),
        pitch_rad=0.1 * math.cos(0.8 * t_s),
        yaw_rad=0.3,
        tilt_noise_rad=0.01,
        pos_noise_m=0.02,
    )


def every_kind(t_s: float) -> list[object]:
    pred = DeckPrediction(
        t0_s=t_s,
        dt_s=0.01,
        roll_rad=np.linspace(0.0, 0.1, 101),
        pitch_rad=np.linspace(0.0, -0.1, 101),
        z_ned_m=np.full(101, 0.3),
    )
    return [
        deck(t_s),
        UavState(
            t_s=t_s,
            pos_ned_m=(0.1, 0.2, -5.0),
            vel_ned_m_s=(1.0, -0.5, 0.2),
            roll_rad=0.05,
            pitch_rad=-0.04,
            yaw_rad=1.2,
            yaw_rate_rad_s=0.1,
            acc_ned_m_s2=(0.0, 0.1, -0.2),
        ),
        VelocitySetpoint(t_s=t_s, vel_ned_m_s=(0.5, 0.0, 0.3), yaw_rate_rad_s=-0.2),
        VelocitySetpoint.hold_at(t_s),
        PadPoseInCamera(
            t_s=t_s, t_cam_pad_m=(0.1, -0.2, 4.0), rvec_cam_pad=(0.01, 0.02, 3.1), n_tags=3, reproj_err_px=0.4
        ),
        PredictionRecord(t_s=t_s, method="paper-fft-kf", prediction=pred),
        PredictionRecord(t_s=t_s, method="lsq-kf", prediction=pred, n_observations=1234, n_identifications=5),
        IdentificationStarted(t_s=t_s, method="paper-fft-kf"),
        IdentificationStarted(t_s=t_s, method="paper-fft-kf", n_observations=77),
        Identification(
            t_s=t_s,
            t_started_s=t_s - 0.03,
            n_observations=80,
            method="paper-fft-kf",
            accuracy=0.93,
            modes=(
                ModeEstimate(axis="roll", frequency_hz=0.1, amplitude=0.18, phase_rad=0.5),
                ModeEstimate(axis="pitch", frequency_hz=0.15, amplitude=0.03, phase_rad=-2.0),
            ),
        ),
        MpcSolution(
            t_s=t_s,
            solve_time_s=0.012,
            cost=41.5,
            iterations=17,
            status="ok",
            j2_enabled=True,
            vel_cmd_ned_m_s=(0.1, 0.0, 0.4),
            yaw_rate_cmd_rad_s=0.0,
            plan_z_ned_m=(-1.1, -1.0, -0.9),
        ),
        MissionTransition(t_s=t_s, from_state="gather", to_state="land", reason="confidence 0.93 >= 0.9"),
        HealthReport(t_s=t_s, name="vision", level="warn", message="slow", values=(("fps", "12.5"),)),
        CoreStart(
            t_s=t_s, method="mpc-ne", waves_method="lsq-kf", seed=3, prediction_n=101, code_digest="ab12"
        ),
        FrameEvent(t_s=t_s, t_capture_s=t_s - 0.04, event="arrived"),
        FrameEvent(t_s=t_s, t_capture_s=t_s - 0.04, event="no_pad", reason="no_tags"),
        control_tick(t_s),
        ControlTick(
            vehicle=VehicleStatus(
                t_s=t_s,
                uav=None,
                heartbeat_age_s=math.inf,
                telemetry_age_s=math.inf,
                armed=False,
                offboard=False,
                landed=Landed.UNKNOWN,
            ),
            n_frames=0,
            n_observations=0,
            n_ident_started=0,
            n_ident_applied=0,
            setpoint=None,
            command=None,
            error="RuntimeError: solver exploded",
        ),
    ]


def control_tick(
    t_s: float,
    *,
    heartbeat_age_s: float = 0.12,
    battery_frac: float | None = 0.83,
    want_armed: bool | None = True,
    counts: tuple[int, int, int, int] = (41, 37, 2, 1),
) -> ControlTick:
    uav = UavState(
        t_s=t_s - 0.007,
        pos_ned_m=(0.1, 0.2, -5.0),
        vel_ned_m_s=(1.0, -0.5, 0.2),
        roll_rad=0.05,
        pitch_rad=-0.04,
        yaw_rad=1.2,
        yaw_rate_rad_s=0.1,
        acc_ned_m_s2=(0.0, 0.1, -0.2),
    )
    return ControlTick(
        vehicle=VehicleStatus(
            t_s=t_s,
            uav=uav,
            heartbeat_age_s=heartbeat_age_s,
            telemetry_age_s=0.007,
            armed=True,
            offboard=True,
            landed=Landed.IN_AIR,
            battery_frac=battery_frac,
        ),
        n_frames=counts[0],
        n_observations=counts[1],
        n_ident_started=counts[2],
        n_ident_applied=counts[3],
        setpoint=VelocitySetpoint(t_s=t_s, vel_ned_m_s=(0.3, -0.1, 0.25), yaw_rate_rad_s=0.01),
        command=MissionCommand(
            reference=Reference.LAND_ON_PAD,
            stream=True,
            want_mode=ModeRequest.OFFBOARD,
            want_armed=want_armed,
            j2_enabled=True,
            height_above_pad_m=0.6,
        ),
        prediction_source="estimator",
        hold_reason="none",
        compute_s=0.0043,
        wall_s=0.0051,
        cpu_s=0.0043,
    )


def same(a: object, b: object) -> bool:
    if isinstance(a, PredictionRecord) and isinstance(b, PredictionRecord):
        pa, pb = a.prediction, b.prediction
        return (
            (a.t_s, a.method, a.n_observations, a.n_identifications, pa.t0_s, pa.dt_s)
            == (b.t_s, b.method, b.n_observations, b.n_identifications, pb.t0_s, pb.dt_s)
            and np.array_equal(pa.roll_rad, pb.roll_rad)
            and np.array_equal(pa.pitch_rad, pb.pitch_rad)
            and np.array_equal(pa.z_ned_m, pb.z_ned_m)
        )
    if isinstance(a, HealthReport) and isinstance(b, HealthReport):
        # health rides on the standard DiagnosticArray: time is the stamp, exact to the nanosecond
        return abs(a.t_s - b.t_s) < 1e-9 and a == HealthReport(
            t_s=a.t_s, name=b.name, level=b.level, message=b.message, values=b.values
        )
    return a == b


def write_log(path: Path, records: list[object], *, flush_every: int = 0, compression: str = "zstd") -> None:
    with FlightLogWriter(path, run_info=run_info(), compression=compression) as w:
        for i, r in enumerate(records):
            w.write(r)  # type: ignore[arg-type]
            if flush_every and (i + 1) % flush_every == 0:
                w.flush()


def test_round_trip_every_record_kind(tmp_path: Path) -> None:
    records = [r for k in range(5) for r in every_kind(12.5 + 0.05 * k)]
    write_log(tmp_path / "log", records)
    log = read_flight_log(tmp_path / "log")
    assert log.complete
    assert log.problems == ()
    assert log.run_info == replace(run_info(), t_start_s=12.5)  # the first record's time
    assert len(log.records) == len(records)
    mismatched = [(a, b) for a, b in zip(records, log.records, strict=True) if not same(a, b)]
    assert mismatched == []
    assert loads_config(log.run_info.config_toml) == Config()


def test_log_validates_with_the_independent_mcap_reader(tmp_path: Path) -> None:
    records = [r for k in range(20) for r in every_kind(0.1 * k)]
    write_log(tmp_path / "log", records, flush_every=7)
    with (tmp_path / "log" / "log.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True)  # our chunks carry CRCs; rosbags' alone do not
        summary = reader.get_summary()
        assert summary is not None
        assert summary.statistics is not None
        n = summary.statistics.message_count
        msgs = list(reader.iter_messages())
    assert len(msgs) == n
    topics = {channel.topic: schema.name for schema, channel, _ in msgs}
    assert topics[Topic.DECK_POSE] == "geometry_msgs/msg/PoseStamped"
    assert topics[Topic.SETPOINT_VELOCITY] == "geometry_msgs/msg/TwistStamped"
    assert topics[Topic.DIAGNOSTICS] == "diagnostic_msgs/msg/DiagnosticArray"
    assert topics[Topic.DECK_PREDICTION] == "zerotilt_msgs/msg/DeckPrediction"
    assert all(ch.message_encoding == "cdr" for _, ch, _ in msgs)
    # log times are the process clock plus the recorded epoch offset
    first_deck = next(m for _, ch, m in msgs if ch.topic == Topic.DECK_OBSERVATION)
    assert first_deck.log_time == EPOCH_NS
    # rosbags' rosbag2 reader (what `ros2 bag info` reads) sees metadata.yaml and the same counts
    with Rosbag2Reader(tmp_path / "log") as bag:
        assert bag.message_count == n
    meta = (tmp_path / "log" / "metadata.yaml").read_text()
    assert f"zerotilt.software_version: {__version__}" in meta


def test_standard_pose_topics_are_enu_flu(tmp_path: Path) -> None:
    obs = DeckObservation(
        t_s=1.0,
        pos_ned_m=(10.0, 20.0, -3.0),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=math.pi / 2,  # facing east
        tilt_noise_rad=0.0,
        pos_noise_m=0.0,
    )
    write_log(tmp_path / "log", [obs])
    store = build_typestore()
    with AnyReader([tmp_path / "log"], default_typestore=store) as reader:
        conn = next(c for c in reader.connections if c.topic == Topic.DECK_POSE)
        _, _, data = next(reader.messages(connections=[conn]))
        msg = reader.deserialize(data, conn.msgtype)
    p, q = msg.pose.position, msg.pose.orientation  # type: ignore[attr-defined]
    assert (p.x, p.y, p.z) == (20.0, 10.0, 3.0)  # east, north, up
    # facing east in NED is ENU's zero heading: identity orientation
    assert np.allclose([q.x, q.y, q.z, q.w], [0.0, 0.0, 0.0, 1.0], atol=1e-12)


def test_roll_and_pitch_map_to_flu_rotations_in_closed_form() -> None:
    r, p = 0.3, 0.2
    # facing east, right wing down (NED roll +r) is left wing up: +r about FLU x
    assert np.allclose(
        quat_enu_flu_from_euler_ned_frd(r, 0.0, math.pi / 2), [math.sin(r / 2), 0, 0, math.cos(r / 2)]
    )
    # nose up (NED pitch +p) is a negative rotation about FLU y (left)
    assert np.allclose(
        quat_enu_flu_from_euler_ned_frd(0.0, p, math.pi / 2), [0, -math.sin(p / 2), 0, math.cos(p / 2)]
    )


@settings(max_examples=200, deadline=None)
@given(
    roll=st.floats(-math.pi + 1e-6, math.pi - 1e-6),
    pitch=st.floats(-1.5, 1.5),
    yaw=st.floats(-math.pi + 1e-6, math.pi - 1e-6),
)
def test_euler_quaternion_round_trip(roll: float, pitch: float, yaw: float) -> None:
    back = euler_ned_frd_from_quat_enu_flu(*quat_enu_flu_from_euler_ned_frd(roll, pitch, yaw))
    diff = [math.remainder(a - b, 2 * math.pi) for a, b in zip(back, (roll, pitch, yaw), strict=True)]
    assert np.allclose(diff, 0.0, atol=1e-9), (back, (roll, pitch, yaw))


@pytest.mark.parametrize("cut", ["half", "inside a record header"])
def test_truncated_log_reads_up_to_the_cut(tmp_path: Path, cut: str) -> None:
    records = [deck(0.1 * k) for k in range(300)]
    write_log(tmp_path / "log", records, flush_every=20)
    mcap = tmp_path / "log" / "log.mcap"
    data = mcap.read_bytes()
    # where half the file falls depends on the chunk sizes; the other case cuts 4 bytes into the
    # 9-byte header of the first record at or after the middle (found by walking the records)
    end = len(data) // 2
    if cut != "half":
        pos = 8  # after the magic
        while pos + 9 <= len(data):
            length = int.from_bytes(data[pos + 1 : pos + 9], "little")
            if pos >= len(data) // 2:
                break
            pos += 9 + length
        end = pos + 4
    mcap.write_bytes(data[:end])
    (tmp_path / "log" / "metadata.yaml").unlink()
    log = read_flight_log(tmp_path / "log")
    assert not log.complete
    n = len(log.records)
    assert 80 <= n < 300, n
    assert list(log.records) == records[:n]
    assert any(str(mcap) in p and "cut short" in p for p in log.problems), log.problems
    if cut != "half":
        assert any("inside a record header" in p for p in log.problems), log.problems


def test_corrupt_chunk_stops_there_with_a_message(tmp_path: Path) -> None:
    records = [deck(0.1 * k) for k in range(300)]
    write_log(tmp_path / "log", records, flush_every=20)
    mcap = tmp_path / "log" / "log.mcap"
    data = bytearray(mcap.read_bytes())
    chunks = []  # (start, length) of each Chunk record (opcode 0x06), from the MCAP layout
    pos = 8
    while pos < len(data) and data[pos] != 0x0F:
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        if data[pos] == 0x06:
            chunks.append((pos, length))
        pos += 9 + length
    start, _ = chunks[len(chunks) // 2]
    # a garbled record length (rosbags writes no chunk CRC, so garbled payload bytes go unseen)
    data[start + 1 : start + 9] = b"\xff" * 8
    mcap.write_bytes(bytes(data))
    log = read_flight_log(tmp_path / "log")
    n = len(log.records)
    assert 40 <= n < 300, n
    assert list(log.records) == records[:n]
    assert any(str(mcap) in p for p in log.problems), log.problems


def test_damaged_chunk_payload_is_caught_by_its_crc(tmp_path: Path) -> None:
    records = [deck(0.1 * k) for k in range(300)]
    write_log(tmp_path / "log", records, flush_every=20, compression="none")
    mcap = tmp_path / "log" / "log.mcap"
    data = bytearray(mcap.read_bytes())
    pos, chunks = 8, []
    while pos < len(data) and data[pos] != 0x0F:
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        if data[pos] == 0x06:
            chunks.append((pos, length))
        pos += 9 + length
    start, length = chunks[len(chunks) // 2]
    data[start + 9 + length - 5] ^= 0x01  # one bit of a float in the chunk's last message
    mcap.write_bytes(bytes(data))
    log = read_flight_log(tmp_path / "log")
    n = len(log.records)
    assert 40 <= n < 300, n
    assert list(log.records) == records[:n]
    assert any("checksum" in p for p in log.problems), log.problems


def test_not_a_log_names_the_file(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not mcap")
    with pytest.raises(LogReadError, match=r"junk\.mcap.*not an MCAP file"):
        read_flight_log(junk)
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(LogReadError, match=r"empty\.mcap.*empty"):
        read_flight_log(empty)
    with pytest.raises(LogReadError, match="no such file"):
        read_flight_log(tmp_path / "missing")


@settings(max_examples=15, deadline=None)
@given(
    cut=st.floats(0.0, 1.0), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=4)
)
def test_reader_never_crashes_on_damage(
    tmp_path_factory: pytest.TempPathFactory, cut: float, flips: list[tuple[float, int]]
) -> None:
    base = tmp_path_factory.getbasetemp() / "damage-source"
    if not base.exists():
        write_log(base, [r for k in range(10) for r in every_kind(0.1 * k)], flush_every=9)
    data = bytearray((base / "damage-source.mcap").read_bytes())
    for where, value in flips:
        data[int(where * (len(data) - 1))] = value
    data = data[: int(cut * len(data))]
    target = tmp_path_factory.mktemp("damaged") / "x.mcap"
    target.write_bytes(bytes(data))
    message = ""
    try:
        log = read_flight_log(target)
    except LogReadError as err:
        message = str(err)
    else:
        assert len(log.records) <= 10 * len(every_kind(0.0))
        message = str(target)
    assert "x.mcap" in message


async def test_logger_queues_without_blocking_and_writes_everything(tmp_path: Path) -> None:
    cfg = FlightLogConfig(image_rate_hz=2.0, image_max_width_px=320)
    logger = FlightLogger(tmp_path / "run", run_info=run_info("sim"), cfg=cfg)
    frame = np.zeros((480, 640, 3), dtype=np.uint8)
    frame[100:200, 100:300] = 255
    taken = 0
    for k in range(300):  # 10 s of a 30 Hz stream
        t_s = k / 30.0
        assert logger.log(deck(t_s))
        taken += logger.log_image(t_s, frame)
    stats = await logger.aclose()
    assert stats.written == 300 + taken
    assert taken == 20  # 2 Hz over 10 s
    assert not logger.log(deck(11.0))  # closed: refused and counted
    log = read_flight_log(tmp_path / "run", images=True)
    frames = log.of_type(CameraFrame)
    assert len(frames) == 20
    import cv2

    img = cv2.imdecode(np.frombuffer(frames[0].jpeg, dtype=np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (240, 320, 3)
    assert len(log.of_type(DeckObservation)) == 300


def test_new_log_path_never_reuses_a_directory(tmp_path: Path) -> None:
    first = new_log_path(tmp_path, "sim")
    first.mkdir()
    second = new_log_path(tmp_path, "sim")
    assert second != first
    assert second.name.startswith(first.name)


def test_full_queue_drops_and_counts_instead_of_blocking(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import threading

    release = threading.Event()
    real_write = FlightLogWriter.write

    def stalled_write(self: FlightLogWriter, record: object) -> None:
        release.wait(30.0)  # a disk that has stopped answering
        real_write(self, record)  # type: ignore[arg-type]

    logger = FlightLogger(tmp_path / "run", run_info=run_info(), cfg=FlightLogConfig(queue_max_messages=100))
    monkeypatch.setattr(FlightLogWriter, "write", stalled_write)
    accepted = sum(logger.log(deck(0.01 * k)) for k in range(150))
    stats = logger.stats()
    assert accepted == stats.queued
    assert stats.dropped_queue_full == 150 - accepted
    assert 100 <= accepted <= 101  # the queue, plus the one the stalled thread holds
    release.set()
    final = logger.close()
    assert final.written == accepted
    assert len(read_flight_log(tmp_path / "run").records) == accepted


def test_write_failure_is_counted_not_raised(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from companion.io.flight_log import LogWriteError

    def broken_write(self: FlightLogWriter, record: object) -> None:
        raise LogWriteError(f"{self.path}: No space left on device")

    logger = FlightLogger(tmp_path / "run", run_info=run_info(), cfg=FlightLogConfig())
    monkeypatch.setattr(FlightLogWriter, "write", broken_write)
    for k in range(20):
        assert logger.log(deck(0.1 * k))  # the caller never sees the failure
    stats = logger.close()
    assert stats.written == 0
    assert stats.failed == 20


def test_wave_health_and_identification_records_from_the_estimator(tmp_path: Path) -> None:
    from companion.core.waves import make_estimator
    from companion.io.flight_log import identification_record, wave_health_record

    est = make_estimator(Config().waves)
    state = est.init()
    for k in range(360):  # 12 s of a clean deck at 30 Hz
        state = est.observe(state, deck(k / 30.0))
    h = wave_health_record(est.health(state, 12.0))
    assert h.name == "waves"
    assert h.level == "error"  # nothing identified yet
    assert dict(h.values)["n_observations"] == "360"
    state, window = est.begin_identification(state, 12.0)
    modes = est.identify(window)
    rec = identification_record(12.0, modes, t_started_s=12.0, n_observations=state.n_obs)
    assert {m.axis for m in rec.modes} <= {"roll", "pitch", "heave"}
    assert rec.modes
    write_log(tmp_path / "log", [h, rec])
    back = read_flight_log(tmp_path / "log").records
    assert back[1] == rec
    assert same(h, back[0])


@settings(max_examples=60, deadline=None)
@given(
    t_s=st.floats(-1e6, 1e6),
    heartbeat_age_s=st.one_of(st.floats(0.0, 1e6), st.just(math.inf)),
    battery_frac=st.one_of(st.none(), st.floats(0.0, 1.0)),
    want_armed=st.sampled_from([None, False, True]),
    counts=st.tuples(*[st.integers(0, 2**40)] * 4),
)
def test_control_tick_round_trips_bit_exactly(
    t_s: float,
    heartbeat_age_s: float,
    battery_frac: float | None,
    want_armed: bool | None,
    counts: tuple[int, int, int, int],
) -> None:
    """Replay re-runs ticks on the logged VehicleStatus: every field must come back as it went in,
    including infinite ages ("never") and the absent battery, arming wish and vehicle state."""
    store = build_typestore()
    codec = _Codec(store, EPOCH_NS)
    rec = control_tick(
        t_s, heartbeat_age_s=heartbeat_age_s, battery_frac=battery_frac, want_armed=want_armed, counts=counts
    )
    ((topic, msg),) = encode(codec, rec)
    assert topic == Topic.CONTROL_TICK
    raw = store.serialize_cdr(msg, TOPIC_TYPES[topic])
    assert decode(topic, store.deserialize_cdr(raw, TOPIC_TYPES[topic]), EPOCH_NS) == [rec]


def test_an_unknown_landed_state_in_a_tick_is_a_decode_error_naming_it() -> None:
    """(The reader turns decode errors into a problem naming the topic; it never crashes.)"""
    store = build_typestore()
    codec = _Codec(store, EPOCH_NS)
    ((topic, msg),) = encode(codec, control_tick(1.0))
    msg.landed = "levitating"
    with pytest.raises(ValueError, match="levitating"):
        decode(topic, msg, EPOCH_NS)
