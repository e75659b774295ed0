"""The gimbal's attitude over MAVLink: the SITL's GIMBAL_DEVICE_ATTITUDE_STATUS, the companion's
decoding and telemetry buffer, and the fusion of each frame with the platform tilt at its capture."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m

from companion.app import NO_GIMBAL_ATTITUDE, camera_tilt_at_capture
from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.core.pipeline import fuse_pad_pose, init_core, make_core
from companion.core.records import DeckObservation
from companion.io.mavlink_link import decode_message
from companion.io.telemetry import GimbalAttitude, TelemetryBuffer
from sitl_sim.camera import SimFrame
from sitl_sim.lockstep import LockstepSim


def _cfg(gimbal_mode: str, *, wind_m_s: float = 0.0) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {
            "wind_mean_m_s": wind_m_s,
            "scenario": "calm",
            "boat_pos_ned_m": [0.0, 0.0, 0.0],
            "start_alt_m": 3.0,
            "camera_mode": "pose",
            "gimbal_mode": gimbal_mode,
        }
    )
    data["camera"]["mount"] = "gimbal" if gimbal_mode == "stabilised" else "fixed"
    return config_from_mapping(data)


def _buffer() -> TelemetryBuffer:
    return TelemetryBuffer(window_s=5.0, offset_window_s=5.0, max_extrapolation_s=0.1)


def _fly(
    sim: LockstepSim, duration_s: float, buffer: TelemetryBuffer
) -> tuple[list[m.MAVLink_message], list]:  # type: ignore[type-arg]
    """Step the SITL, pass every telemetry packet through the companion's decoder into ``buffer``
    (companion clock = simulated time); the gimbal messages and the camera's frames."""
    dec = m.MAVLink(None, srcSystem=1, srcComponent=191)
    gimbal: list[m.MAVLink_message] = []
    frames: list[SimFrame] = []
    t_end = sim.t_s + duration_s
    while sim.t_s < t_end:
        sim.step(0.01)
        for packet in sim.link.poll():
            for msg in dec.parse_buffer(packet) or []:
                record = decode_message(msg, sim.t_s)
                if record is None:
                    continue
                t_boot = getattr(record, "t_boot_s", None)
                if t_boot is not None:
                    buffer.observe_boot_time(t_boot_s=t_boot, t_local_s=sim.t_s)
                buffer.add(record)
                if msg.get_type() == "GIMBAL_DEVICE_ATTITUDE_STATUS":
                    gimbal.append(msg)
        frames.extend(sim.camera_output())
    return gimbal, frames


def test_the_sitl_reports_the_platform_attitude_only_with_a_gimbal() -> None:
    sim = LockstepSim(_cfg("stabilised", wind_m_s=10.0))
    gimbal, _ = _fly(sim, 1.0, _buffer())
    rate = sim.cfg.sim.rate_gimbal_device_attitude_status_hz
    assert len(gimbal) == pytest.approx(rate, abs=2), f"{len(gimbal)} reports in 1 s at {rate:g} Hz"
    last = decode_message(gimbal[-1], sim.t_s)
    assert isinstance(last, GimbalAttitude)
    true_roll, true_pitch = sim.world.gimbal_tilt_rad() or (math.nan, math.nan)
    drone = sim.world.drone
    assert abs(drone.pitch_rad) > math.radians(8.0), "10 m/s from the north: the drone leans into it"
    # the report is the (noisy) platform tilt, held near level, not the drone's lean
    assert last.pitch_rad == pytest.approx(true_pitch, abs=0.01)
    assert last.roll_rad == pytest.approx(true_roll, abs=0.01)
    assert not last.yaw_in_earth_frame
    assert last.yaw_rad == pytest.approx(0.0, abs=1e-6)
    assert gimbal[-1].delta_yaw == pytest.approx(drone.yaw_rad, abs=1e-3)

    fixed = LockstepSim(_cfg("fixed"))
    none, _ = _fly(fixed, 0.5, _buffer())
    assert none == []
    peer = m.MAVLink(None, srcSystem=255, srcComponent=190)
    ask = peer.command_long_encode(
        1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, m.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS, 0, 0, 0, 0, 0, 0
    )
    replies = [x for p in fixed.mavlink_exchange(bytes(ask.pack(peer))) for x in (peer.parse_buffer(p) or [])]
    acks = [(x.command, x.result) for x in replies if x.get_type() == "COMMAND_ACK"]
    assert acks == [(m.MAV_CMD_REQUEST_MESSAGE, m.MAV_RESULT_DENIED)]


def _tilt_error_rad(obs: DeckObservation, sim: LockstepSim, t_s: float) -> float:
    pad = sim.world.boat.pose(t_s)
    return math.hypot(obs.roll_rad - pad.roll_rad, obs.pitch_rad - pad.pitch_rad)


def test_the_companion_fuses_each_frame_with_the_reported_gimbal_angle() -> None:
    """12 m/s: the drone leans ~20 deg into the wind while the gimbal holds the camera level. Frames
    fused with the reported platform tilt (interpolated to their capture) give the deck's true tilt to
    the pose noise; the same frames fused as if the camera were fixed to the body are off by the lean;
    with ``camera.mount = "gimbal"`` and no report the frame is refused, not fused with the lean."""
    cfg = _cfg("stabilised", wind_m_s=12.0)
    sim = LockstepSim(cfg)
    buffer = _buffer()
    _, frames = _fly(sim, 2.0, buffer)
    setup = make_core(cfg)
    fixed_setup = make_core(dataclasses.replace(cfg, camera=dataclasses.replace(cfg.camera, mount="fixed")))
    errors, fixed_errors = [], []
    for frame in frames:
        if frame.pose is None:
            continue
        t = buffer.boot_to_local_s(frame.t_capture_s)
        tilt = camera_tilt_at_capture(cfg.camera, buffer, t)
        assert isinstance(tilt, tuple), f"no gimbal report around {t:.3f} s"
        pose = dataclasses.replace(frame.pose, t_s=t)
        samples = buffer.samples_around(t)
        _, obs = fuse_pad_pose(setup, init_core(setup, 0.0), pose, samples, camera_tilt_rad=tilt)
        assert isinstance(obs, DeckObservation)
        errors.append(_tilt_error_rad(obs, sim, frame.t_capture_s))
        no_tilt = camera_tilt_at_capture(fixed_setup.cfg.camera, buffer, t)
        assert no_tilt is None
        _, wrong = fuse_pad_pose(
            fixed_setup, init_core(fixed_setup, 0.0), pose, samples, camera_tilt_rad=no_tilt
        )
        assert isinstance(wrong, DeckObservation)
        fixed_errors.append(_tilt_error_rad(wrong, sim, frame.t_capture_s))
    assert len(errors) > 40
    lean = math.hypot(sim.world.drone.roll_rad, sim.world.drone.pitch_rad)
    assert lean > math.radians(15.0)
    assert float(np.median(errors)) < 0.03, (
        f"median deck tilt error {np.median(errors):.3f} rad with the gimbal"
    )
    assert float(np.median(fixed_errors)) > 0.5 * lean, f"{np.median(fixed_errors):.3f} rad as if fixed"
    assert camera_tilt_at_capture(cfg.camera, _buffer(), 1.0) == NO_GIMBAL_ATTITUDE


def _report(t_boot_s: float, roll: float, pitch: float) -> GimbalAttitude:
    return GimbalAttitude(
        t_s=t_boot_s,
        t_boot_s=t_boot_s,
        roll_rad=roll,
        pitch_rad=pitch,
        yaw_rad=0.0,
        yaw_in_earth_frame=False,
        failure_flags=0,
    )


def test_gimbal_reports_are_interpolated_to_the_capture_time_and_gaps_are_not() -> None:
    buf = _buffer()
    buf.observe_boot_time(t_boot_s=0.0, t_local_s=100.0)  # companion clock = boot + 100 s
    for t, roll, pitch in ((1.00, 0.00, 0.10), (1.02, 0.02, 0.00), (1.50, 0.10, 0.10)):
        buf.add(_report(t, roll, pitch))
    buf.add(_report(1.01, 9.0, 9.0))  # out of order: dropped and counted
    assert buf.out_of_order == 1
    roll, pitch = buf.gimbal_tilt_at(101.015, 0.1) or (math.nan, math.nan)
    assert roll == pytest.approx(0.015)
    assert pitch == pytest.approx(0.025)
    assert buf.gimbal_tilt_at(101.03, 0.1) == pytest.approx((0.02, 0.0))  # 10 ms after: the last one held
    assert buf.gimbal_tilt_at(101.2, 0.1) is None  # 0.48 s between reports: no guess
    assert buf.gimbal_tilt_at(101.6, 0.1) is None  # stream stalled
    assert _buffer().gimbal_tilt_at(1.0, 0.1) is None


def test_a_gimbal_report_decodes_its_frame_and_a_bad_quaternion_is_refused() -> None:
    enc = m.MAVLink(None, srcSystem=1, srcComponent=154)
    half = 0.5 * 0.2
    q = (math.cos(half), 0.0, math.sin(half), 0.0)  # pitch 0.2 rad
    msg = enc.gimbal_device_attitude_status_encode(
        0, 0, 2500, m.GIMBAL_DEVICE_FLAGS_YAW_LOCK, q, math.nan, math.nan, math.nan, 0, 0.0, math.nan, 0
    )
    back = m.MAVLink(None).parse_buffer(bytes(msg.pack(enc)))
    assert back is not None
    rec = decode_message(back[0], 7.0)
    assert isinstance(rec, GimbalAttitude)
    assert rec.t_boot_s == pytest.approx(2.5)
    assert rec.pitch_rad == pytest.approx(0.2)
    assert rec.yaw_in_earth_frame  # YAW_LOCK without a frame flag: earth frame (the message's rule)
    bad = enc.gimbal_device_attitude_status_encode(
        0, 0, 2500, 0, (math.nan, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0, 0.0, 0.0, 0
    )
    parsed = m.MAVLink(None).parse_buffer(bytes(bad.pack(enc)))
    assert parsed is not None
    with pytest.raises(ValueError, match="non-finite"):
        decode_message(parsed[0], 7.0)
