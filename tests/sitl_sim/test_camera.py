"""The SITL camera: frame timing, the pose-noise mode against the truth, rendered frames a detector reads."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config
from companion.core.vision.detect import apriltag_detector
from companion.core.vision.geometry import pad_pose_in_camera, pad_pose_in_world, rpy_from_rotation
from sitl_sim.lockstep import LockstepSim


def make_cfg(**sim: object) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(
        {
            "wind_mean_m_s": 0.0,
            "scenario": "paper-gazebo",
            "boat_pos_ned_m": [0.0, 0.0, 0.0],
            "start_alt_m": 4.0,
            **sim,
        }
    )
    return config_from_mapping(data)


def hover_and_collect(sim: LockstepSim, duration_s: float) -> tuple[list, dict[float, tuple]]:  # type: ignore[type-arg]
    frames = []
    states: dict[float, tuple] = {}  # type: ignore[type-arg]
    while sim.t_s < duration_s:
        sim.step(0.01)
        s = sim.uav_state()
        states[round(s.t_s, 2)] = (s.pos_ned_m, (s.roll_rad, s.pitch_rad, s.yaw_rad))
        frames.extend(sim.camera_output())
    return frames, states


def test_pose_mode_delivers_frames_without_a_pose_while_the_pad_is_out_of_view() -> None:
    # the pad 30 m beside the drone, out of the image: a camera still delivers its frames
    sim = LockstepSim(make_cfg(camera_mode="pose", boat_pos_ned_m=[30.0, 0.0, 0.0]))
    frames, _ = hover_and_collect(sim, 2.0)
    rate_hz = len(frames) / 2.0
    assert rate_hz > 0.8 * sim.cfg.vision.frame_rate_hz, f"{rate_hz:.1f} Hz of frames, pad out of view"
    assert all(f.pose is None for f in frames)


def test_pose_mode_timing_drops_latency_and_noise_match_the_config() -> None:
    cfg = make_cfg(camera_mode="pose")
    sim = LockstepSim(cfg)
    frames, states = hover_and_collect(sim, 60.0)
    c = cfg.sim
    t_cap = np.array([f.t_capture_s for f in frames])
    seqs = np.array([f.seq for f in frames])
    period = 1.0 / cfg.vision.frame_rate_hz
    # sequence numbers count captures: intervals per capture average the nominal period
    per_capture = np.diff(t_cap) / np.diff(seqs)
    assert abs(per_capture.mean() / period - 1.0) < 0.01
    consecutive = np.diff(t_cap)[np.diff(seqs) == 1]
    assert abs(consecutive.std() - c.camera_jitter_s) < 0.001, f"jitter std {consecutive.std() * 1e3:.2f} ms"
    drop = 1.0 - len(frames) / seqs[-1]
    assert abs(drop - c.camera_drop_prob) < 0.015, f"dropped {drop:.3f}"
    latency = np.array([f.t_delivery_s - f.t_capture_s for f in frames])
    assert abs(latency.mean() - c.camera_latency_s) < 0.002
    assert np.all(np.diff([f.t_delivery_s for f in frames]) >= 0.0)
    # the deck attitude recovered from each pose (with the drone's state at that time) is the truth +- noise
    errs = []
    for f in frames:
        assert f.pose is not None
        pos, rpy = states[round(f.t_capture_s + 0.005, 2)]  # the state at the end of the capture's step
        r_cam_pad, _ = _rodrigues(f.pose.rvec_cam_pad)
        _, r_ned_pad = pad_pose_in_world(r_cam_pad, np.array(f.pose.t_cam_pad_m), pos, rpy, cfg.camera)
        roll, pitch, _ = rpy_from_rotation(r_ned_pad)
        true_roll, true_pitch, _ = sim.world.boat.deck.sample(np.array([f.t_capture_s]))
        errs.append((roll - float(true_roll[0]), pitch - float(true_pitch[0])))
    e = np.abs(np.array(errs))
    assert e.max() < 0.05, f"worst deck-angle error {e.max():.3f} rad"
    assert 0.006 < e.mean() < 0.02, f"mean |error| {e.mean():.4f} rad (uniform +-0.02 gives ~0.01)"


def _rodrigues(rvec: tuple[float, float, float]) -> tuple[np.ndarray, None]:  # type: ignore[type-arg]
    import cv2

    r, _ = cv2.Rodrigues(np.array(rvec, dtype=np.float64))
    return r, None


def test_rendered_frames_show_the_tags_where_the_truth_puts_them() -> None:
    pytest.importorskip("pupil_apriltags")
    cfg = make_cfg(camera_mode="image", camera_drop_prob=0.0, image_noise_std=3.0)
    sim = LockstepSim(cfg)
    detector = apriltag_detector(families="tag36h11", quad_decimate=2.0)
    cam = cfg.camera
    tags = {t.tag_id: t for t in cfg.vision.pad_tags}
    checked = 0
    states: dict[float, tuple] = {}  # type: ignore[type-arg]
    while checked < 3 and sim.t_s < 3.0:
        sim.step(0.01)
        s = sim.uav_state()
        states[round(s.t_s, 2)] = (s.pos_ned_m, (s.roll_rad, s.pitch_rad, s.yaw_rad))
        for f in sim.camera_output():
            if f.seq % 10:
                continue
            assert f.image is not None
            assert f.image.shape == (cam.height_px, cam.width_px)
            pad = sim.world.boat.pose(f.t_capture_s)
            pos, rpy = states[round(f.t_capture_s + 0.005, 2)]
            r_cp, t_cp = pad_pose_in_camera(
                pos,
                rpy,
                pad.pos_ned_m,
                (pad.roll_rad, pad.pitch_rad, pad.yaw_rad),
                cam,
            )
            dets = detector.detect(f.image)
            big = [d for d in dets if d.tag_id in tags and tags[d.tag_id].size_m >= 0.5]
            assert len(big) >= 3, f"only {[d.tag_id for d in dets]} detected at t={f.t_capture_s:.2f} s"
            for d in big:
                tag = tags[d.tag_id]
                p = r_cp @ np.array([tag.x_m, tag.y_m, 0.0]) + t_cp
                u = cam.fx_px * p[0] / p[2] + cam.cx_px
                v = cam.fy_px * p[1] / p[2] + cam.cy_px
                err_px = math.hypot(d.center[0] - u, d.center[1] - v)
                assert err_px < 3.0, f"tag {d.tag_id} centre {err_px:.1f} px from the truth"
            checked += 1
    assert checked == 3


def test_scalar_true_pose_agrees_with_the_vision_geometry() -> None:
    from sitl_sim.camera import CameraPoseInputs, SimCamera

    cfg = make_cfg()
    cam = SimCamera(cfg, mode="pose", seed=0)
    rng = np.random.default_rng(5)
    for _ in range(20):
        uav_pos, pad_pos = tuple(rng.normal(0, 3, 3)), tuple(rng.normal(0, 3, 3))
        uav_rpy, pad_rpy = tuple(rng.uniform(-0.5, 0.5, 3)), tuple(rng.uniform(-0.5, 0.5, 3))
        r, t = cam._true_pose(
            CameraPoseInputs(
                uav_pos_ned_m=uav_pos,
                uav_rpy_rad=uav_rpy,
                uav_body_rate_rad_s=0.0,
                pad_pos_ned_m=pad_pos,
                pad_rpy_rad=pad_rpy,
            )
        )
        r_ref, t_ref = pad_pose_in_camera(uav_pos, uav_rpy, pad_pos, pad_rpy, cfg.camera)
        np.testing.assert_allclose(np.array(r), r_ref, atol=1e-12)
        np.testing.assert_allclose(np.array(t), t_ref, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    axis=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
        lambda a: math.hypot(*a) > 1e-3
    ),
    angle=st.floats(0.0, math.pi),
)
def test_scalar_rodrigues_matches_opencv_up_to_180_degrees(
    axis: tuple[float, float, float], angle: float
) -> None:
    import cv2

    from sitl_sim.camera import rodrigues_from_rotation

    a = np.array(axis) / np.linalg.norm(axis) * angle
    r, _ = cv2.Rodrigues(a)
    got = np.array(rodrigues_from_rotation(r.tolist()))
    r_back, _ = cv2.Rodrigues(got)
    np.testing.assert_allclose(r_back, r, atol=1e-9)  # same rotation (at 180 deg the sign is free)
    if angle < math.pi - 1e-6:
        np.testing.assert_allclose(got, a, atol=1e-7)


def _truth(pitch_rad: float, pitch_rate_rad_s: float = 0.0) -> object:
    from sitl_sim.camera import CameraPoseInputs

    return CameraPoseInputs(
        uav_pos_ned_m=(0.0, 0.0, -3.0),
        uav_rpy_rad=(0.0, pitch_rad, 0.0),
        uav_body_rate_rad_s=abs(pitch_rate_rad_s),
        pad_pos_ned_m=(0.0, 0.0, 0.0),
        pad_rpy_rad=(0.0, 0.0, 0.0),
        uav_pitch_rate_rad_s=pitch_rate_rad_s,
    )


def test_a_gimbal_keeps_the_pad_centred_where_the_fixed_camera_loses_it() -> None:
    """A drone pitched 40 deg nose down 3 m over the pad: the fixed camera's long half-field of view is
    34 deg, so the pad is out of the image; the gimbal holds it in the centre. Beyond the gimbal's
    travel the camera tilts by the excess, and a pitch rate leaves the lag's tilt."""
    from sitl_sim.camera import CameraPoseInputs, SimCamera

    pitch = math.radians(-40.0)
    fixed = SimCamera(make_cfg(), mode="pose", seed=1)
    stab_cfg = make_cfg(gimbal_mode="stabilised")
    gimbal = SimCamera(stab_cfg, mode="pose", seed=1)
    truth = _truth(pitch)
    assert isinstance(truth, CameraPoseInputs)
    u, _, _ = fixed.pad_centre_in_image(truth)
    assert u > stab_cfg.camera.width_px  # off the image's long side
    u, v, depth = gimbal.pad_centre_in_image(truth)
    # the mount's 0.1 m below the centre of mass swings 6 cm forward: ~30 px along the long side
    assert math.isclose(u, stab_cfg.camera.cx_px, abs_tol=40.0)
    assert math.isclose(v, stab_cfg.camera.cy_px, abs_tol=1.0)
    assert depth > 2.5
    assert gimbal.platform_tilt_rad(truth) == (0.0, 0.0)
    beyond = _truth(-(stab_cfg.sim.gimbal_range_rad + 0.1))
    assert isinstance(beyond, CameraPoseInputs)
    assert math.isclose(gimbal.platform_tilt_rad(beyond)[1], -0.1, abs_tol=1e-12)
    moving = _truth(math.radians(-20.0), pitch_rate_rad_s=1.0)
    assert isinstance(moving, CameraPoseInputs)
    assert math.isclose(gimbal.platform_tilt_rad(moving)[1], stab_cfg.sim.gimbal_tau_s, abs_tol=1e-12)


def test_gimballed_frames_carry_the_camera_tilt_and_fixed_ones_none() -> None:
    sims = {m: LockstepSim(make_cfg(camera_mode="pose", gimbal_mode=m)) for m in ("fixed", "stabilised")}
    frames = {m: hover_and_collect(sim, 2.0)[0] for m, sim in sims.items()}
    assert frames["fixed"]
    assert all(f.camera_tilt_rad is None for f in frames["fixed"])
    tilts = [f.camera_tilt_rad for f in frames["stabilised"]]
    assert tilts
    assert all(t is not None and abs(t[0]) < 0.02 and abs(t[1]) < 0.02 for t in tilts)


def test_a_windowed_frame_equals_the_whole_frame_inside_its_window() -> None:
    """Rendering only a window (what a tracking detector reads) gives the whole frame's pixels
    there to the last bit, at any blur, near the frame's edges and with tags cut by the window."""
    import cv2

    from sitl_sim.camera import OUTSIDE_WINDOW_LEVEL, RenderJob, SimCamera

    cfg = make_cfg(camera_mode="image")
    camera = SimCamera(cfg, mode="image", seed=3)
    w, h = cfg.camera.width_px, cfg.camera.height_px
    rng = np.random.default_rng(7)
    for kernel in (0, 3, 9, 31, 0, 5, 0, 15):
        r_cam_pad, _ = cv2.Rodrigues(rng.normal(0.0, 0.15, 3))
        t_cam_pad = np.array([rng.uniform(-0.8, 0.8), rng.uniform(-0.5, 0.5), rng.uniform(0.8, 6.0)])
        job = RenderJob(
            r_cam_pad=r_cam_pad,
            t_cam_pad_m=t_cam_pad,
            blur_kernel_px=kernel,
            gain=float(rng.uniform(0.5, 1.6)),
            noise_offset_px=(int(rng.integers(0, 64)), int(rng.integers(0, 64))),
        )
        whole = camera.render(job)
        x0, y0 = int(rng.integers(-40, w - 100)), int(rng.integers(-40, h - 100))
        window = (x0, y0, x0 + int(rng.integers(20, 900)), y0 + int(rng.integers(20, 600)))
        part = camera.render(job, window=window)
        a0, b0, a1, b1 = max(0, window[0]), max(0, window[1]), min(w, window[2]), min(h, window[3])
        differ = np.count_nonzero(part[b0:b1, a0:a1] != whole[b0:b1, a0:a1])
        assert differ == 0, f"{differ} pixels differ in window {window} (blur {kernel} px)"
        outside = part.copy()
        outside[b0:b1, a0:a1] = OUTSIDE_WINDOW_LEVEL
        assert np.all(outside == OUTSIDE_WINDOW_LEVEL), "outside the window the frame is flat grey"
