"""`zerotilt bench vision`: pad detection rate, world-frame deck pose error and time per frame.

Frames are rendered by :mod:`sitl_sim.render` from known poses across altitude bands 0.3-15 m,
deck tilt up to 0.5 rad, drone tilt up to 0.3 rad, any headings, the pad centre anywhere in the
inner 90 % of the image; then degraded here (gain/offset, Gaussian and motion blur, sensor noise).
Each scene is a pair of frames 1/30 s apart with the drone and deck moving: frame A is searched on
the full frame (``full`` timing, pose error), frame B through the tracking pipeline with the ROI
predicted from A (``roi`` timing, detection rate, with full-frame fallback when the ROI misses).
Every detector configuration runs on the same frames in the same run.

A second table shows the tilt leak: a drone tilted 0.3 rad and rolling at 1 rad/s, its attitude
taken at the capture time (interpolated from 100 Hz telemetry) versus the newest sample when the
frame is processed 40 ms later.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import VisionConfig
from companion.core.frames import rotation_ned_from_body
from companion.core.records import UavState
from companion.core.vision.detect import TagDetector
from companion.core.vision.errors import VisionRejection
from companion.core.vision.geometry import pad_pose_in_camera, rpy_from_rotation
from companion.core.vision.pipeline import TrackState, VisionContext, make_context, process_frame
from companion.core.vision.pose import PoseEstimate
from companion.core.vision.world import deck_observation, interpolate_uav_state
from companion.io.calibration import camera_model_from_config
from sitl_sim.render import PadRenderer

__all__ = ["register"]

FloatArray = npt.NDArray[np.float64]
BANDS_M: tuple[tuple[float, float], ...] = (
    (0.3, 0.5),
    (0.5, 1.0),
    (1.0, 2.0),
    (2.0, 5.0),
    (5.0, 8.0),
    (8.0, 12.0),
    (12.0, 15.0),
)
PAD_POS_NED_M = (2.0, -1.0, 0.3)
FRAME_DT_S = 1.0 / 30.0
DEFAULT_DETECTOR = "aruco-edges"


@dataclass(frozen=True, kw_only=True)
class DetectorConfig:
    name: str
    detector: str
    refinement: str
    search_decimation: int
    max_decimation: int = 4


CONFIGS: tuple[DetectorConfig, ...] = (
    # the baseline: OpenCV's detector at full resolution (ROI, no decimation), its own corners
    DetectorConfig(
        name="aruco-fullres-none", detector="aruco", refinement="none", search_decimation=1, max_decimation=1
    ),
    DetectorConfig(name="aruco-subpix", detector="aruco", refinement="subpix", search_decimation=2),
    DetectorConfig(name="aruco-edges", detector="aruco", refinement="edges", search_decimation=2),
    DetectorConfig(name="apriltag", detector="apriltag", refinement="none", search_decimation=2),
)


@dataclass(frozen=True, kw_only=True)
class Scene:
    alt_m: float
    uav_a: UavState
    uav_b: UavState
    deck_rpy_a: tuple[float, float, float]
    deck_rpy_b: tuple[float, float, float]
    frame_a: npt.NDArray[np.uint8]
    frame_b: npt.NDArray[np.uint8]


def _tilt(rng: np.random.Generator, max_rad: float) -> tuple[float, float]:
    mag = max_rad * math.sqrt(rng.uniform())
    az = rng.uniform(-math.pi, math.pi)
    return mag * math.cos(az), mag * math.sin(az)


def degrade(img: npt.NDArray[np.uint8], rng: np.random.Generator) -> npt.NDArray[np.uint8]:
    """Exposure gain/offset, Gaussian blur 0.4-1.2 px, motion blur 0-4 px, noise 1.5-4 DN (1 sigma)."""
    f = np.asarray(img, np.float32) * np.float32(rng.uniform(0.75, 1.15)) + np.float32(
        rng.uniform(-10.0, 10.0)
    )
    f = np.asarray(cv2.GaussianBlur(f, (0, 0), rng.uniform(0.4, 1.2)), np.float32)
    length = rng.uniform(0.0, 4.0)
    if length > 1.0:
        k = math.ceil(length) | 1
        kernel = np.zeros((k, k), np.float32)
        ang = rng.uniform(0.0, math.pi)
        c = k // 2
        for s in np.linspace(-length / 2, length / 2, 4 * k):
            kernel[round(c + s * math.sin(ang)), round(c + s * math.cos(ang))] += 1.0
        f = np.asarray(cv2.filter2D(f, -1, kernel / kernel.sum()), np.float32)
    f += rng.standard_normal(f.shape, dtype=np.float32) * np.float32(rng.uniform(1.5, 4.0))
    return np.asarray(np.clip(f, 0, 255), dtype=np.uint8)


def _uav(
    t_s: float, pos: FloatArray, vel: FloatArray, rpy: Sequence[float], yaw_rate: float = 0.0
) -> UavState:
    return UavState(
        t_s=t_s,
        pos_ned_m=(float(pos[0]), float(pos[1]), float(pos[2])),
        vel_ned_m_s=(float(vel[0]), float(vel[1]), float(vel[2])),
        roll_rad=float(rpy[0]),
        pitch_rad=float(rpy[1]),
        yaw_rad=float(rpy[2]),
        yaw_rate_rad_s=yaw_rate,
    )


def make_scene(
    rng: np.random.Generator,
    alt_m: float,
    cam: CameraConfig,
    renderer: PadRenderer,
    *,
    uav_tilt_rad: float | None = None,
) -> Scene:
    """A frame pair at camera height ``alt_m`` above the pad centre (the pad centre in view)."""
    mount = np.asarray(cam.mount_pos_body_frd_m)
    pad = np.asarray(PAD_POS_NED_M)
    for _ in range(200):
        deck_rpy = (*_tilt(rng, 0.5), rng.uniform(-math.pi, math.pi))
        if uav_tilt_rad is None:
            uav_rp = _tilt(rng, 0.3)
        else:
            az = rng.uniform(-math.pi, math.pi)
            uav_rp = (uav_tilt_rad * math.cos(az), uav_tilt_rad * math.sin(az))
        uav_rpy = (*uav_rp, rng.uniform(-math.pi, math.pi))
        off = rng.normal(0.0, 0.15 * alt_m, 2)
        p_cam = pad + np.array([off[0], off[1], -alt_m])
        pos = p_cam - rotation_ned_from_body(*uav_rpy) @ mount
        r, t = pad_pose_in_camera(tuple(pos), uav_rpy, tuple(pad), deck_rpy, cam)
        if t[2] <= 0.05:
            continue
        u = cam.fx_px * t[0] / t[2] + cam.cx_px
        v = cam.fy_px * t[1] / t[2] + cam.cy_px
        if abs(u - cam.cx_px) < 0.45 * cam.width_px and abs(v - cam.cy_px) < 0.45 * cam.height_px:
            break
    vel = np.array([*rng.normal(0.0, 0.8, 2), rng.normal(0.0, 0.3)])
    rates = rng.normal(0.0, 0.4, 3)
    deck_rates = rng.normal(0.0, 0.2, 3)
    uav_rpy_b = tuple(a + FRAME_DT_S * w for a, w in zip(uav_rpy, rates, strict=True))
    deck_rpy_b = tuple(a + FRAME_DT_S * w for a, w in zip(deck_rpy, deck_rates, strict=True))
    pos_b = pos + FRAME_DT_S * vel
    uav_a = _uav(0.0, pos, vel, uav_rpy)
    uav_b = _uav(FRAME_DT_S, pos_b, vel, uav_rpy_b)
    seed = int(rng.integers(0, 1 << 16))
    r_b, t_b = pad_pose_in_camera(tuple(pos_b), uav_rpy_b, tuple(pad), deck_rpy_b, cam)
    return Scene(
        alt_m=alt_m,
        uav_a=uav_a,
        uav_b=uav_b,
        deck_rpy_a=deck_rpy,
        deck_rpy_b=deck_rpy_b,
        frame_a=degrade(renderer.render(r, t, sea_seed=seed), rng),
        frame_b=degrade(renderer.render(r_b, t_b, sea_seed=seed), rng),
    )


def _tilt_error_deg(est_roll: float, est_pitch: float, rpy: Sequence[float]) -> tuple[float, float]:
    # compare as rotations (yaw-independent): the deck normal's tilt components
    return math.degrees(est_roll - rpy[0]), math.degrees(est_pitch - rpy[1])


def _pct(xs: Sequence[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


@dataclass
class _Tally:
    """Per (configuration, band) accumulators."""

    full_ms: list[float] = dataclasses.field(default_factory=list)
    roi_ms: list[float] = dataclasses.field(default_factory=list)
    full_cpu_ms: list[float] = dataclasses.field(default_factory=list)
    roi_cpu_ms: list[float] = dataclasses.field(default_factory=list)
    tilt_err: list[float] = dataclasses.field(default_factory=list)
    pos_err: list[float] = dataclasses.field(default_factory=list)
    frames: int = 0
    detected_a: int = 0
    detected_b: int = 0
    roi_used: int = 0

    def row(self, name: str, lo: float, hi: float) -> dict[str, Any]:
        n = max(1, self.frames)
        return {
            "detector": name,
            "alt_lo_m": lo,
            "alt_hi_m": hi,
            "frames": self.frames,
            "detection_rate": self.detected_b / n,
            "full_detection_rate": self.detected_a / n,
            "roi_fraction": self.roi_used / n,
            "tilt_rms_deg": _rms(self.tilt_err),
            "tilt_p95_deg": _pct([abs(x) for x in self.tilt_err], 95),
            "pos_rms_cm": _rms(self.pos_err),
            "full_p50_ms": _pct(self.full_ms, 50),
            "full_p99_ms": _pct(self.full_ms, 99),
            "roi_p50_ms": _pct(self.roi_ms, 50),
            "roi_p99_ms": _pct(self.roi_ms, 99),
            "full_cpu_p99_ms": _pct(self.full_cpu_ms, 99),
            "roi_cpu_p99_ms": _pct(self.roi_cpu_ms, 99),
        }


def _rms(xs: Sequence[float]) -> float:
    return float(np.sqrt(np.mean(np.square(xs)))) if xs else float("nan")


def run_scene(s: Scene, ctx: VisionContext, detector: TagDetector, cam: CameraConfig, tally: _Tally) -> None:
    """Frame A on the full frame (pose error, full timing), frame B tracked from A (ROI timing)."""
    tally.frames += 1
    t0, c0 = time.perf_counter(), time.process_time()
    step_a = process_frame(s.frame_a, 0.0, TrackState(), ctx, detector)
    tally.full_ms.append(1e3 * (time.perf_counter() - t0))
    tally.full_cpu_ms.append(1e3 * (time.process_time() - c0))
    if isinstance(step_a.outcome, PoseEstimate):
        tally.detected_a += 1
        obs = deck_observation(step_a.outcome.pose, s.uav_a, cam, cov_rvec_tvec=step_a.outcome.cov_rvec_tvec)
        r_true = rotation_ned_from_body(*s.deck_rpy_a)
        r_est = rotation_ned_from_body(obs.roll_rad, obs.pitch_rad, obs.yaw_rad)
        # tilt error: roll/pitch of the error rotation expressed in the deck frame (yaw-independent)
        er, ep, _ = rpy_from_rotation(r_true.T @ r_est)
        tally.tilt_err.extend([math.degrees(er), math.degrees(ep)])
        err = np.asarray(obs.pos_ned_m) - np.asarray(PAD_POS_NED_M)
        tally.pos_err.append(100.0 * float(np.linalg.norm(err)))
    t0, c0 = time.perf_counter(), time.process_time()
    step_b = process_frame(s.frame_b, FRAME_DT_S, step_a.state, ctx, detector)
    tally.roi_ms.append(1e3 * (time.perf_counter() - t0))
    tally.roi_cpu_ms.append(1e3 * (time.process_time() - c0))
    tally.roi_used += int(step_b.searched_roi)
    if not isinstance(step_b.outcome, VisionRejection):
        tally.detected_b += 1


def _setup(cfg: DetectorConfig, cam: CameraConfig, vision: VisionConfig) -> tuple[VisionContext, TagDetector]:
    vis = dataclasses.replace(
        vision,
        detector=cfg.detector,
        corner_refinement=cfg.refinement,
        search_decimation=cfg.search_decimation,
        max_decimation=cfg.max_decimation,
    )
    ctx = make_context(cam, vis, camera_model_from_config(cam))
    return ctx, TagDetector(ctx.detector_settings)


def tilt_leak(
    cam: CameraConfig, vision: VisionConfig, renderer: PadRenderer, n: int, seed: int
) -> dict[str, float]:
    """Deck tilt RMS error (deg) with the attitude at capture time vs the newest at +40 ms."""
    rng = np.random.default_rng(seed)
    ctx = make_context(cam, vision, camera_model_from_config(cam))
    detector = TagDetector(ctx.detector_settings)
    rate = 1.0  # rad/s roll rate of the drone
    latency = 0.04
    good: list[float] = []
    late: list[float] = []
    for _ in range(n):
        s = make_scene(rng, float(rng.uniform(1.0, 5.0)), cam, renderer, uav_tilt_rad=0.3)
        step = process_frame(s.frame_a, 0.0, TrackState(), ctx, detector)
        if not isinstance(step.outcome, PoseEstimate):
            continue
        u = s.uav_a
        samples = [
            dataclasses.replace(u, t_s=k * 0.01, roll_rad=u.roll_rad + rate * k * 0.01) for k in range(-5, 6)
        ]
        at_capture = interpolate_uav_state(samples, 0.0)
        newest = dataclasses.replace(u, roll_rad=u.roll_rad + rate * latency)
        r_true = rotation_ned_from_body(*s.deck_rpy_a)
        for uav, sink in ((at_capture, good), (newest, late)):
            if isinstance(uav, VisionRejection):
                continue
            obs = deck_observation(step.outcome.pose, uav, cam)
            er, ep, _ = rpy_from_rotation(
                r_true.T @ rotation_ned_from_body(obs.roll_rad, obs.pitch_rad, obs.yaw_rad)
            )
            sink.extend([math.degrees(er), math.degrees(ep)])
    return {
        "frames": float(len(good) // 2),
        "tilt_rms_deg_capture_time": float(np.sqrt(np.mean(np.square(good)))) if good else float("nan"),
        "tilt_rms_deg_newest_sample": float(np.sqrt(np.mean(np.square(late)))) if late else float("nan"),
    }


def _main(args: argparse.Namespace) -> int:
    cam, vision = CameraConfig(), VisionConfig()
    renderer = PadRenderer(cam, vision)
    rng = np.random.default_rng(args.seed)
    configs = [c for c in CONFIGS if args.detectors is None or c.name in args.detectors]
    runners: list[tuple[DetectorConfig, VisionContext, TagDetector]] = []
    for cfg in configs:
        try:
            runners.append((cfg, *_setup(cfg, cam, vision)))
        except ImportError as err:
            print(f"skipping {cfg.name}: {err}")
    # scenes are streamed (a pair of 2 MP frames at a time) through every configuration in turn
    tallies = {(c.name, band): _Tally() for c, _, _ in runners for band in BANDS_M}
    t_render = 0.0
    n_scenes = 0
    for lo, hi in BANDS_M:
        for _ in range(args.frames):
            t0 = time.perf_counter()
            scene = make_scene(rng, float(rng.uniform(lo, hi)), cam, renderer)
            t_render += time.perf_counter() - t0
            n_scenes += 1
            for cfg, ctx, detector in runners:
                run_scene(scene, ctx, detector, cam, tallies[(cfg.name, (lo, hi))])
    results = [tallies[(c.name, b)].row(c.name, b[0], b[1]) for c, _, _ in runners for b in BANDS_M]
    leak = tilt_leak(cam, vision, renderer, args.leak_frames, args.seed + 1)
    load = os.getloadavg()[0]
    print(
        f"vision benchmark: {n_scenes} scene pairs ({args.frames} per band, "
        f"rendered+degraded in {t_render:.1f} s), "
        f"1920x1080, load average {load:.1f} on {os.cpu_count()} cores (timings are noisy)"
    )
    head = (
        f"{'detector':<20} {'alt band m':>10} {'n':>4} {'det %':>6} {'full %':>6} {'roi %':>6} "
        f"{'tilt rms':>8} "
        f"{'tilt p95':>8} {'pos cm':>7} {'full p50':>8} {'full p99':>8} {'roi p50':>8} {'roi p99':>8} "
        f"{'fullcpu99':>9} {'roicpu99':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in results:
        print(
            f"{r['detector']!s:<20} {r['alt_lo_m']:>4.1f}-{r['alt_hi_m']:<5.1f} {r['frames']:>4} "
            f"{100 * float(r['detection_rate']):>6.1f} {100 * float(r['full_detection_rate']):>6.1f} "
            f"{100 * float(r['roi_fraction']):>6.1f} {r['tilt_rms_deg']:>8.3f} {r['tilt_p95_deg']:>8.3f} "
            f"{r['pos_rms_cm']:>7.2f} {r['full_p50_ms']:>8.1f} {r['full_p99_ms']:>8.1f} "
            f"{r['roi_p50_ms']:>8.1f} {r['roi_p99_ms']:>8.1f} "
            f"{r['full_cpu_p99_ms']:>9.1f} {r['roi_cpu_p99_ms']:>8.1f}"
        )
    print(
        "(det %: pipeline on frame B with ROI from frame A and full-frame fallback; "
        "full %: frame A, full frame;"
    )
    print(" tilt: deck roll/pitch error in the world frame, deg; times: detection + pose, ms, wall clock;")
    print(" cpu99: 99th percentile of the process CPU time per frame, ms (the cost without contention))")
    print(
        f"tilt leak, drone tilted 0.3 rad rolling at 1 rad/s, 1-5 m, {int(leak['frames'])} frames: "
        f"attitude at capture time {leak['tilt_rms_deg_capture_time']:.3f} deg RMS, "
        f"newest sample 40 ms later {leak['tilt_rms_deg_newest_sample']:.3f} deg RMS"
    )
    if args.json:
        with Path(args.json).open("w", encoding="utf-8") as fh:
            json.dump(
                {"results": results, "default_detector": DEFAULT_DETECTOR, "tilt_leak": leak}, fh, indent=2
            )
    return 0


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add `vision` to `zerotilt bench`."""
    p = subparsers.add_parser("vision", help="pad detection rate, deck pose error, time per frame")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the figures as JSON")
    p.add_argument("--frames", type=int, default=100, help="scene pairs per altitude band")
    p.add_argument("--leak-frames", type=int, default=40, help="frames of the tilt-leak comparison")
    p.add_argument("--seed", type=int, default=1, help="random seed of the scenes")
    p.add_argument(
        "--detectors",
        nargs="*",
        default=None,
        choices=[c.name for c in CONFIGS],
        help="only these configurations",
    )
    p.set_defaults(func=_main)
