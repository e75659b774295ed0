"""The simulated downward camera: frame timing, the fast pose-noise mode, and rendered frames.

Timing: capture instants t_k+1 = t_k + 1/frame_rate + N(0, camera_jitter_s) (never closer than half a
period), each frame lost with probability ``camera_drop_prob``, delivered ``camera_latency_s`` +
N(0, camera_latency_jitter_s) after capture (delivery order = capture order). Capture times are in the
autopilot's boot-time base, the base of MAVLink time_boot_ms.

Pose-noise mode (campaigns): the true pad pose in the OpenCV camera frame from
:func:`companion.core.vision.geometry.pad_pose_in_camera`, perturbed by a rotation of Z-Y-X angles
uniform in +-``pose_noise_rad`` applied in the pad frame (the paper's +-0.02 rad tag-pose noise on each
angle) and a position error N(0, (``pose_noise_range_frac`` * range)^2) per axis. No detection when the
pad centre is behind the camera, outside the image or beyond ``camera_max_range_m``.

Gimbal (``sim.gimbal_mode = "stabilised"``): the camera's roll and pitch are those of a platform held
level by a two-axis gimbal (:meth:`SimCamera.platform_tilt_rad`: lag and travel limit), its heading and
optical centre the drone's; both modes (pose noise and render) see the pad through it, and every
frame carries the platform's tilt as the gimbal measures it.

Image mode: :mod:`sitl_sim.render` draws the ideal frame; this module adds a slowly drifting exposure
gain, motion blur proportional to the body rate and additive pixel noise (one ``cv2.addWeighted``
over a pre-drawn noise field at a random offset, so a 2 MP frame costs a few ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from companion.config.model import Config
from companion.core.frames import Vec3
from companion.core.records import PadPoseInCamera
from companion.core.vision.geometry import rotation_body_from_camera

__all__ = [
    "OUTSIDE_WINDOW_LEVEL",
    "CameraPoseInputs",
    "RenderJob",
    "SimCamera",
    "SimFrame",
    "rodrigues_from_rotation",
]

ImageU8 = npt.NDArray[np.uint8]
_NOISE_MARGIN_PX = 64
_BATCH = 1024
_EXPOSURE_TAU_S = 5.0
OUTSIDE_WINDOW_LEVEL = 128
"""The grey of a windowed frame outside its window (:meth:`SimCamera.render`): mid-range, so a frame
check that samples the whole frame finds it neither black nor saturated."""


@dataclass(frozen=True, kw_only=True, slots=True)
class RenderJob:
    """Everything a rendered frame depends on, fixed at capture (all randomness drawn then), so the
    pixels can be computed later, on any thread, deterministically: :meth:`SimCamera.render`."""

    r_cam_pad: npt.NDArray[np.float64]
    t_cam_pad_m: npt.NDArray[np.float64]
    blur_kernel_px: int
    gain: float
    noise_offset_px: tuple[int, int]


@dataclass(frozen=True, kw_only=True, slots=True)
class SimFrame:
    """One camera output with its capture time: a pose (pose mode; None when the pad is not in view)
    or an image (image mode).

    In image mode the world hands out frames with ``image`` filled in; the real-time driver asks for
    them unrendered (``render_job`` set, ``image`` None) and renders them on a worker thread.
    ``camera_tilt_rad``: with a stabilised gimbal, the camera platform's (roll, pitch) in NED at capture
    as the gimbal reports it (with its measurement error); None for a camera fixed to the body.
    """

    seq: int
    t_capture_s: float
    t_delivery_s: float
    pose: PadPoseInCamera | None = None
    image: ImageU8 | None = None
    render_job: RenderJob | None = None
    camera_tilt_rad: tuple[float, float] | None = None


@dataclass(frozen=True, kw_only=True, slots=True)
class CameraPoseInputs:
    """The true world poses at the capture instant."""

    uav_pos_ned_m: Vec3
    uav_rpy_rad: Vec3
    uav_body_rate_rad_s: float
    pad_pos_ned_m: Vec3
    pad_rpy_rad: Vec3
    uav_roll_rate_rad_s: float = 0.0
    uav_pitch_rate_rad_s: float = 0.0


def _rzyx(roll: float, pitch: float, yaw: float) -> list[list[float]]:
    """Rz(yaw) Ry(pitch) Rx(roll) as nested lists (same matrix as ``rotation_ned_from_body``)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def _matmul(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    b0, b1, b2 = b
    return [
        [
            r[0] * b0[0] + r[1] * b1[0] + r[2] * b2[0],
            r[0] * b0[1] + r[1] * b1[1] + r[2] * b2[1],
            r[0] * b0[2] + r[1] * b1[2] + r[2] * b2[2],
        ]
        for r in a
    ]


def rodrigues_from_rotation(r: list[list[float]]) -> tuple[float, float, float]:
    """Rotation vector (axis * angle, rad) of a 3x3 rotation, via the quaternion (Shepperd's method:
    the largest of w, x, y, z is computed first, so it is exact near 180 degrees too)."""
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > max(r[0][0], r[1][1], r[2][2]):
        w = 0.5 * math.sqrt(max(0.0, 1.0 + tr))
        f = 0.25 / w
        x, y, z = (r[2][1] - r[1][2]) * f, (r[0][2] - r[2][0]) * f, (r[1][0] - r[0][1]) * f
    elif r[0][0] >= r[1][1] and r[0][0] >= r[2][2]:
        x = 0.5 * math.sqrt(max(0.0, 1.0 + r[0][0] - r[1][1] - r[2][2]))
        f = 0.25 / x
        w, y, z = (r[2][1] - r[1][2]) * f, (r[0][1] + r[1][0]) * f, (r[0][2] + r[2][0]) * f
    elif r[1][1] >= r[2][2]:
        y = 0.5 * math.sqrt(max(0.0, 1.0 - r[0][0] + r[1][1] - r[2][2]))
        f = 0.25 / y
        w, x, z = (r[0][2] - r[2][0]) * f, (r[0][1] + r[1][0]) * f, (r[1][2] + r[2][1]) * f
    else:
        z = 0.5 * math.sqrt(max(0.0, 1.0 - r[0][0] - r[1][1] + r[2][2]))
        f = 0.25 / z
        w, x, y = (r[1][0] - r[0][1]) * f, (r[0][2] + r[2][0]) * f, (r[1][2] + r[2][1]) * f
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (x * k, y * k, z * k)


class SimCamera:
    """Capture schedule plus the frame producer of one mode (``pose`` or ``image``)."""

    def __init__(self, cfg: Config, *, mode: str, seed: int) -> None:
        if mode not in ("pose", "image"):
            raise ValueError(f"camera mode must be 'pose' or 'image', got {mode!r}")
        self._cfg = cfg
        self.mode = mode
        self._rng = np.random.default_rng([seed, 0xCA3E])
        self._gimbal_rng = np.random.default_rng([seed, 0x61B])  # its own stream: fixed-mount runs unchanged
        self._period_s = 1.0 / cfg.vision.frame_rate_hz
        self.next_capture_s = self._period_s
        self._last_delivery_s = -math.inf
        self._seq = 0
        self.dropped = 0
        self._gain = 1.0
        self._t_gain_s = 0.0
        cam = cfg.camera
        self._k = np.array([[cam.fx_px, 0.0, cam.cx_px], [0.0, cam.fy_px, cam.cy_px], [0.0, 0.0, 1.0]])
        self._renderer: object | None = None
        self._noise: ImageU8 | None = None
        self._r_body_cam = rotation_body_from_camera(cam).tolist()
        self._mount_body = tuple(cam.mount_pos_body_frd_m)
        self._gimbal = cfg.sim.gimbal_mode == "stabilised"
        self._tag_xy = [(tag.x_m, tag.y_m) for tag in cfg.vision.pad_tags]
        self._uniform: list[list[float]] = []
        self._normal: list[list[float]] = []
        self._ik = _BATCH
        self._timing: list[list[float]] = []
        self._it = _BATCH
        if mode == "image":
            from sitl_sim.render import PadRenderer

            self._renderer = PadRenderer(cam, cfg.vision)
            self._noise = self._noise_field()

    def _noise_field(self) -> ImageU8:
        h = self._cfg.camera.height_px + _NOISE_MARGIN_PX
        w = self._cfg.camera.width_px + _NOISE_MARGIN_PX
        std = self._cfg.sim.image_noise_std
        field = 128.0 + std * self._rng.standard_normal((h, w), dtype=np.float32)
        return np.asarray(np.clip(field, 0, 255), dtype=np.uint8)

    def _schedule_next(self, t_s: float) -> None:
        c = self._cfg.sim
        jitter = c.camera_jitter_s * self._timing_draw()[0]
        self.next_capture_s = t_s + max(0.5 * self._period_s, self._period_s + jitter)

    def capture(self, t_s: float, truth: CameraPoseInputs) -> SimFrame | None:
        """The frame captured at ``t_s`` (None: dropped); schedules the next. In pose mode a frame
        without the pad in view has ``pose`` None: a camera delivers frames whether or not a tag is
        in them, and the companion's preflight check reads a camera that delivers none as dead."""
        c = self._cfg.sim
        self._schedule_next(t_s)
        self._seq += 1
        draw = self._timing_draw()
        if 0.5 * (draw[2] + 1.0) < c.camera_drop_prob:
            self.dropped += 1
            return None
        latency = max(0.002, c.camera_latency_s + c.camera_latency_jitter_s * draw[1])
        t_delivery = max(t_s + latency, self._last_delivery_s)
        self._last_delivery_s = t_delivery
        r_cam_pad, t_cam_pad = self._true_pose(truth)
        tilt = self._reported_tilt(truth)
        if self.mode == "pose":
            pose = self._noisy_pose(t_s, r_cam_pad, t_cam_pad)
            return SimFrame(
                seq=self._seq, t_capture_s=t_s, t_delivery_s=t_delivery, pose=pose, camera_tilt_rad=tilt
            )
        job = self._render_job(t_s, np.array(r_cam_pad), np.array(t_cam_pad), truth.uav_body_rate_rad_s)
        return SimFrame(
            seq=self._seq, t_capture_s=t_s, t_delivery_s=t_delivery, render_job=job, camera_tilt_rad=tilt
        )

    def _reported_tilt(self, truth: CameraPoseInputs) -> tuple[float, float] | None:
        """What the gimbal reports with the frame: the platform's tilt plus its measurement error."""
        if not self._gimbal:
            return None
        roll, pitch = self.platform_tilt_rad(truth)
        sd = self._cfg.sim.gimbal_angle_noise_rad
        n = self._gimbal_rng.standard_normal(2)
        return roll + sd * float(n[0]), pitch + sd * float(n[1])

    def _true_pose(self, truth: CameraPoseInputs) -> tuple[list[list[float]], list[float]]:
        """(R_cam_pad, t_cam_pad) as nested lists, the arithmetic of
        :func:`companion.core.vision.geometry.pad_pose_in_camera` in scalar code (it runs 30 times a
        simulated second in campaigns; a test checks both agree)."""
        r_nb = _rzyx(*truth.uav_rpy_rad)
        r_np = _rzyx(*truth.pad_rpy_rad)
        if self._gimbal:
            roll, pitch = self.platform_tilt_rad(truth)
            r_nc = _matmul(_rzyx(roll, pitch, truth.uav_rpy_rad[2]), self._r_body_cam)
        else:
            r_nc = _matmul(r_nb, self._r_body_cam)
        mp = self._mount_body
        p = truth.uav_pos_ned_m
        q = truth.pad_pos_ned_m
        d = [q[i] - p[i] - (r_nb[i][0] * mp[0] + r_nb[i][1] * mp[1] + r_nb[i][2] * mp[2]) for i in range(3)]
        r_cn = [[r_nc[0][i], r_nc[1][i], r_nc[2][i]] for i in range(3)]
        t = [r_cn[i][0] * d[0] + r_cn[i][1] * d[1] + r_cn[i][2] * d[2] for i in range(3)]
        return _matmul(r_cn, r_np), t

    def platform_tilt_rad(self, truth: CameraPoseInputs) -> tuple[float, float]:
        """The gimballed camera platform's true (roll, pitch) in NED: level but for the lag (body rate x
        ``gimbal_tau_s``) and what exceeds the gimbal's travel (``gimbal_range_rad``); the drone's own
        (roll, pitch) for a fixed camera."""
        roll, pitch, _ = truth.uav_rpy_rad
        if not self._gimbal:
            return roll, pitch
        c = self._cfg.sim
        lim, tau = c.gimbal_range_rad, c.gimbal_tau_s
        g_roll = max(-lim, min(lim, -(roll - tau * truth.uav_roll_rate_rad_s)))
        g_pitch = max(-lim, min(lim, -(pitch - tau * truth.uav_pitch_rate_rad_s)))
        return roll + g_roll, pitch + g_pitch

    def pad_centre_in_image(self, truth: CameraPoseInputs) -> tuple[float, float, float]:
        """(u, v, depth) of the true pad centre: pixel coordinates and its depth along the optical axis
        (m; <= 0 behind the camera, where u and v are NaN). Diagnostics: how near the image's edge the
        pad sits."""
        _, t = self._true_pose(truth)
        cam = self._cfg.camera
        if t[2] <= 1e-6:
            return math.nan, math.nan, t[2]
        return cam.fx_px * t[0] / t[2] + cam.cx_px, cam.fy_px * t[1] / t[2] + cam.cy_px, t[2]

    def _visible_tags(self, r: list[list[float]], t: list[float]) -> int:
        cam = self._cfg.camera
        fx, fy, cx, cy, w, h = cam.fx_px, cam.fy_px, cam.cx_px, cam.cy_px, cam.width_px, cam.height_px
        (r00, r01, _), (r10, r11, _), (r20, r21, _) = r
        t0, t1, t2 = t
        n = 0
        for x, y in self._tag_xy:
            pz = r20 * x + r21 * y + t2
            if pz <= 0.05:
                continue
            u = fx * (r00 * x + r01 * y + t0) / pz + cx
            v = fy * (r10 * x + r11 * y + t1) / pz + cy
            if 0.0 <= u < w and 0.0 <= v < h:
                n += 1
        return n

    def _noisy_pose(
        self, t_s: float, r_cam_pad: list[list[float]], t_cam_pad: list[float]
    ) -> PadPoseInCamera | None:
        c = self._cfg.sim
        rng_m = math.sqrt(t_cam_pad[0] ** 2 + t_cam_pad[1] ** 2 + t_cam_pad[2] ** 2)
        if rng_m > c.camera_max_range_m or t_cam_pad[2] <= 0.1:
            return None
        n_tags = self._visible_tags(r_cam_pad, t_cam_pad)
        if n_tags == 0:
            return None
        if self._ik >= _BATCH:
            self._draw_batch()
        u = self._uniform[self._ik]
        g = self._normal[self._ik]
        self._ik += 1
        a = c.pose_noise_rad
        r_noisy = _matmul(r_cam_pad, _rzyx(a * u[0], a * u[1], a * u[2]))
        sd = c.pose_noise_range_frac * rng_m
        t_noisy = (t_cam_pad[0] + sd * g[0], t_cam_pad[1] + sd * g[1], t_cam_pad[2] + sd * g[2])
        return PadPoseInCamera(
            t_s=t_s,
            t_cam_pad_m=t_noisy,
            rvec_cam_pad=rodrigues_from_rotation(r_noisy),
            n_tags=n_tags,
            reproj_err_px=0.3 + 0.1 * (u[3] + 1.0),
        )

    def _timing_draw(self) -> list[float]:
        """Two standard normals and one uniform in [-1, 1) from a pre-drawn batch."""
        if self._it >= _BATCH:
            normals = self._rng.standard_normal((_BATCH, 2))
            uniforms = self._rng.uniform(-1.0, 1.0, (_BATCH, 1))
            self._timing = np.hstack([normals, uniforms]).tolist()
            self._it = 0
        self._it += 1
        return self._timing[self._it - 1]

    def _draw_batch(self) -> None:
        self._uniform = self._rng.uniform(-1.0, 1.0, (_BATCH, 4)).tolist()
        self._normal = self._rng.standard_normal((_BATCH, 3)).tolist()
        self._ik = 0

    def _render_job(
        self,
        t_s: float,
        r_cam_pad: npt.NDArray[np.float64],
        t_cam_pad: npt.NDArray[np.float64],
        body_rate_rad_s: float,
    ) -> RenderJob:
        c = self._cfg.sim
        blur_px = c.image_blur_px_per_rad_s * abs(body_rate_rad_s)
        kernel = min(31, int(blur_px) | 1) if blur_px >= 1.5 else 0
        dt = max(0.0, t_s - self._t_gain_s)
        self._t_gain_s = t_s
        a = math.exp(-dt / _EXPOSURE_TAU_S)
        self._gain = (
            1.0
            + a * (self._gain - 1.0)
            + c.image_exposure_drift * math.sqrt(1 - a * a) * float(self._rng.standard_normal())
        )
        oy, ox = (int(v) for v in self._rng.integers(0, _NOISE_MARGIN_PX, 2))
        return RenderJob(
            r_cam_pad=r_cam_pad,
            t_cam_pad_m=t_cam_pad,
            blur_kernel_px=kernel,
            gain=min(max(self._gain, 0.3), 1.8),
            noise_offset_px=(oy, ox),
        )

    def render(self, job: RenderJob, *, window: tuple[int, int, int, int] | None = None) -> ImageU8:
        """The frame of ``job``: ideal render, motion blur, exposure gain, pixel noise (thread-safe).

        ``window`` (x0, y0, x1, y1): compute only that rectangle; its pixels equal the whole frame's
        to the last bit (the blur reads half its kernel beyond it, so the ideal frame is rendered
        that much wider), and the rest of the frame is a flat grey (:data:`OUTSIDE_WINDOW_LEVEL`).
        """
        from sitl_sim.render import PadRenderer, RenderError

        renderer = self._renderer
        if not isinstance(renderer, PadRenderer) or self._noise is None:
            raise TypeError("render() needs a camera built in image mode")
        k = job.blur_kernel_px
        win = renderer.clip_window(window)
        margin = k // 2 + 1 if k else 0
        ideal_win = (
            None
            if win is None
            else renderer.clip_window((win[0] - margin, win[1] - margin, win[2] + margin, win[3] + margin))
        )
        if ideal_win is None:
            win = None
        try:
            ideal = renderer.render(
                job.r_cam_pad, job.t_cam_pad_m, sea_seed=self._cfg.sim.seed, window=ideal_win
            )
        except RenderError:  # a pose the renderer cannot draw (camera under the pad): a grey frame
            ideal = np.full((self._cfg.camera.height_px, self._cfg.camera.width_px), 90, dtype=np.uint8)
        oy, ox = job.noise_offset_px
        if win is None or ideal_win is None:
            if k:
                ideal = np.asarray(cv2.blur(ideal, (k, k)), dtype=np.uint8)
            h, w = ideal.shape
            noise = self._noise[oy : oy + h, ox : ox + w]
            return np.asarray(cv2.addWeighted(ideal, job.gain, noise, 1.0, -128.0), dtype=np.uint8)
        x0, y0, x1, y1 = win
        gx0, gy0, gx1, gy1 = ideal_win
        part = np.ascontiguousarray(ideal[gy0:gy1, gx0:gx1])
        if k:
            part = np.asarray(cv2.blur(part, (k, k)), dtype=np.uint8)
        part = np.ascontiguousarray(part[y0 - gy0 : y1 - gy0, x0 - gx0 : x1 - gx0])
        noise = np.ascontiguousarray(self._noise[oy + y0 : oy + y1, ox + x0 : ox + x1])
        out = np.full(ideal.shape, OUTSIDE_WINDOW_LEVEL, dtype=np.uint8)
        out[y0:y1, x0:x1] = cv2.addWeighted(part, job.gain, noise, 1.0, -128.0)
        return out
