"""Pure renderer of the downward camera's view of the landing pad (mono8).

:func:`render_pad_image` draws, for a known pad pose in the camera frame, the deck/sea background,
the white pad square and every tag of ``VisionConfig.pad_tags`` in the official 36h11 orientation
(see :mod:`companion.core.vision.tags`). Geometry is exact: each tag is its own small texture
warped by the plane homography ``H = K [r1 r2 t] A`` into the tag's bounding box only, at a texture
resolution matched to its size in the image (bilinear, so edges are anti-aliased, never seamed).
Lens distortion from the config is applied by one ``cv2.remap`` when it is non-zero.

No noise, blur, exposure or timing here: the SITL camera (``sitl_sim/camera.py``) adds those. The
output is a deterministic function of its arguments. :class:`PadRenderer` keeps the textures and
distortion maps for one configuration; reuse it in loops (thread-safe: its caches only ever gain
identical entries).

A ``window`` (a pixel rectangle) renders only what lies in it: inside, the pixels equal the full
frame's to the last bit (the sea is warped at 1/4 resolution over the whole frame as always, and only
the window's part is upsampled, with one low-resolution pixel of margin so the bilinear weights and
neighbours are the full frame's; the pad square is filled on the whole frame; only the tags whose
boxes meet the window are warped, each into its full box with its full-frame homography). Outside the
window the pixels are unspecified. A tracking detector reads only its ROI, so the simulator renders
that (``tests/sitl_sim/test_render.py`` holds windows to the full frame's pixels).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import numpy.typing as npt

from companion.config.sections.camera import CameraConfig
from companion.config.sections.vision import PadTag, VisionConfig
from companion.core.vision.geometry import camera_matrix, distortion_coeffs
from companion.core.vision.tags import official_tag_image

__all__ = ["PadRenderer", "PixelWindow", "RenderError", "render_pad_image"]

FloatArray = npt.NDArray[np.float64]
ImageU8 = npt.NDArray[np.uint8]
PixelWindow = tuple[int, int, int, int]
"""A pixel rectangle (x0, y0, x1, y1) of the frame: columns x0..x1-1, rows y0..y1-1."""

WHITE_LEVEL = 225  # printed white under daylight, leaves headroom for the SITL's exposure model
BLACK_LEVEL = 25
_NEAR_M = 0.02  # points nearer than this in front of the camera are clipped
_SEA_TEXELS = 512
_SEA_EXTENT_M = 24.0  # one sea-texture tile covers this many metres of the deck plane
_SEA_DECIMATION = 4  # the sea is warped at 1/4 resolution and upsampled
_MAX_CELL_PX = 128


class RenderError(ValueError):
    """Bad rendering input: non-finite or malformed pose."""


def _sea_texture(seed: int) -> ImageU8:
    rng = np.random.default_rng(seed)
    coarse = rng.normal(0.0, 1.0, (_SEA_TEXELS // 8, _SEA_TEXELS // 8)).astype(np.float32)
    fine = rng.normal(0.0, 1.0, (_SEA_TEXELS, _SEA_TEXELS)).astype(np.float32)
    up = cv2.resize(coarse, (_SEA_TEXELS, _SEA_TEXELS), interpolation=cv2.INTER_CUBIC)
    smooth = cv2.GaussianBlur(fine, (0, 0), 1.5, borderType=cv2.BORDER_REFLECT)
    tex = 80.0 + 22.0 * up + 10.0 * smooth
    out: ImageU8 = np.clip(tex, 0, 255).astype(np.uint8)
    return out


def _pose_arrays(r_cam_pad: FloatArray, t_cam_pad_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    r = np.asarray(r_cam_pad, dtype=np.float64)
    t = np.asarray(t_cam_pad_m, dtype=np.float64).reshape(-1)
    if r.shape != (3, 3) or t.shape != (3,):
        raise RenderError(f"pose must be R (3, 3) and t (3,), got {r.shape} and {t.shape}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(t))):
        raise RenderError("pose must be finite")
    if abs(np.linalg.det(r) - 1.0) > 1e-6 or not np.allclose(r.T @ r, np.eye(3), atol=1e-6):
        raise RenderError(f"R_cam_pad must be a rotation, det={np.linalg.det(r):.6f}")
    return r, t


def _clip_near(poly_cam: FloatArray) -> FloatArray:
    """Sutherland-Hodgman clip of a convex polygon (n, 3) against z >= _NEAR_M."""
    out: list[FloatArray] = []
    n = len(poly_cam)
    for i in range(n):
        a, b = poly_cam[i], poly_cam[(i + 1) % n]
        a_in, b_in = a[2] >= _NEAR_M, b[2] >= _NEAR_M
        if a_in:
            out.append(a)
        if a_in != b_in:
            s = (_NEAR_M - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


class PadRenderer:
    """Renders the pad for one (camera, vision) configuration; see :func:`render_pad_image`."""

    def __init__(self, cam: CameraConfig, vision: VisionConfig) -> None:
        self.cam = cam
        self.vision = vision
        self._k = camera_matrix(cam)
        self._dist = distortion_coeffs(cam)
        self._tag_tex: dict[tuple[int, int], ImageU8] = {}
        self._sea: dict[int, ImageU8] = {}
        self._maps: tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]] | None = None
        # Every tag's quad with its one-cell quiet zone, (T, 4, 3) in the pad frame: projected for
        # all tags at once per frame (per-tag numpy calls cost more than the tags' warps).
        quads = []
        for tag in vision.pad_tags:
            half_q = 0.5 * tag.size_m * 10.0 / 8.0
            xc, yc = tag.x_m, tag.y_m
            quads.append(
                [
                    [xc + half_q, yc - half_q, 0.0],
                    [xc + half_q, yc + half_q, 0.0],
                    [xc - half_q, yc + half_q, 0.0],
                    [xc - half_q, yc - half_q, 0.0],
                ]
            )
        self._tag_quads = np.array(quads, dtype=np.float64).reshape(-1, 4, 3)

    # -- cached resources ------------------------------------------------------------------
    def _tag_texture(self, tag_id: int, cell_px: int) -> ImageU8:
        key = (tag_id, cell_px)
        tex = self._tag_tex.get(key)
        if tex is None:
            img = official_tag_image(tag_id, cell_px, quiet_cells=1)
            lut = np.where(np.arange(256) < 128, BLACK_LEVEL, WHITE_LEVEL).astype(np.uint8)
            tex = lut[img]
            self._tag_tex[key] = tex
        return tex

    def _sea_tex(self, seed: int) -> ImageU8:
        tex = self._sea.get(seed)
        if tex is None:
            tex = _sea_texture(seed)
            self._sea[seed] = tex
        return tex

    def _distortion_maps(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        if self._maps is None:
            w, h = self.cam.width_px, self.cam.height_px
            u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
            pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
            und = cv2.undistortPoints(pts, self._k, self._dist, P=self._k).reshape(h, w, 2)
            self._maps = (und[..., 0].astype(np.float32), und[..., 1].astype(np.float32))
        return self._maps

    # -- rendering -------------------------------------------------------------------------
    def clip_window(self, window: PixelWindow | None) -> PixelWindow | None:
        """``window`` clipped to the frame; None (the whole frame) when it covers the frame, or when
        lens distortion is on (the remap moves pixels across any window's edge)."""
        if window is None or np.any(self._dist != 0.0):
            return None
        w, h = self.cam.width_px, self.cam.height_px
        x0, y0 = max(0, window[0]), max(0, window[1])
        x1, y1 = min(w, window[2]), min(h, window[3])
        if x0 == 0 and y0 == 0 and x1 == w and y1 == h:
            return None
        return (x0, y0, max(x0, x1), max(y0, y1))

    def render(
        self,
        r_cam_pad: FloatArray,
        t_cam_pad_m: FloatArray,
        *,
        sea_seed: int = 0,
        window: PixelWindow | None = None,
    ) -> ImageU8:
        """The ideal mono8 frame (height_px, width_px) for pad pose X_cam = R X_pad + t; with a
        ``window``, exact inside it and unspecified outside (module docstring)."""
        r, t = _pose_arrays(r_cam_pad, t_cam_pad_m)
        win = self.clip_window(window)
        # plane homography: pad (x, y, 1) -> image pixels
        h_img_pad = self._k @ np.column_stack([r[:, 0], r[:, 1], t])
        img = self._background(h_img_pad, sea_seed, win)
        self._draw_pad_square(img, r, t)
        self._draw_tags(img, r, t, h_img_pad, win)
        if win is None and np.any(self._dist != 0.0):
            mx, my = self._distortion_maps()
            distorted = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            return np.asarray(distorted, dtype=np.uint8)
        return img

    def _background(self, h_img_pad: FloatArray, seed: int, win: PixelWindow | None = None) -> ImageU8:
        w, h = self.cam.width_px, self.cam.height_px
        d = _SEA_DECIMATION
        wd, hd = math.ceil(w / d), math.ceil(h / d)
        c = _SEA_EXTENT_M / _SEA_TEXELS
        a_pad_tex = np.array([[c, 0.0, -0.5 * _SEA_EXTENT_M], [0.0, c, -0.5 * _SEA_EXTENT_M], [0, 0, 1.0]])
        # full-res pixel i -> low-res pixel (i - (d - 1) / 2) / d
        s = np.array(
            [[1.0 / d, 0.0, -(d - 1) / (2.0 * d)], [0.0, 1.0 / d, -(d - 1) / (2.0 * d)], [0, 0, 1.0]]
        )
        hom = s @ h_img_pad @ a_pad_tex
        low = cv2.warpPerspective(
            self._sea_tex(seed), hom, (wd, hd), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP
        )
        if win is None:
            up = cv2.resize(low, (wd * d, hd * d), interpolation=cv2.INTER_LINEAR)
            return np.ascontiguousarray(up[:h, :w])
        # Full-res pixel i reads low-res pixels floor((i + 0.5)/d - 0.5) and the next: the window's
        # low-res block with one pixel of margin, upsampled by the same exact factor d, gives the
        # same weights on the same neighbours (the margin keeps the block's edge clamping outside).
        x0, y0, x1, y1 = win
        img = np.empty((h, w), dtype=np.uint8)
        if x1 <= x0 or y1 <= y0:
            return img
        lx0, ly0 = max(0, x0 // d - 1), max(0, y0 // d - 1)
        lx1, ly1 = min(wd, (x1 - 1) // d + 2), min(hd, (y1 - 1) // d + 2)
        block = np.ascontiguousarray(low[ly0:ly1, lx0:lx1])
        up = cv2.resize(block, ((lx1 - lx0) * d, (ly1 - ly0) * d), interpolation=cv2.INTER_LINEAR)
        img[y0:y1, x0:x1] = up[y0 - d * ly0 : y1 - d * ly0, x0 - d * lx0 : x1 - d * lx0]
        return img

    def _draw_pad_square(self, img: ImageU8, r: FloatArray, t: FloatArray) -> None:
        e = 0.5 * self.vision.pad_size_m
        corners = np.array([[e, -e, 0.0], [e, e, 0.0], [-e, e, 0.0], [-e, -e, 0.0]])
        poly = _clip_near(corners @ r.T + t)
        if len(poly) < 3:
            return
        uv = poly @ self._k.T
        uv = uv[:, :2] / uv[:, 2:3]
        lim = 4.0 * max(self.cam.width_px, self.cam.height_px)
        uv = np.clip(uv, -lim, lim)
        shift = 4
        pts = np.round(uv * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillConvexPoly(img, pts, WHITE_LEVEL, lineType=cv2.LINE_AA, shift=shift)

    def _draw_tags(
        self,
        img: ImageU8,
        r: FloatArray,
        t: FloatArray,
        h_img_pad: FloatArray,
        win: PixelWindow | None = None,
    ) -> None:
        """Warp every tag fully in front of the camera into its bounding box (clipped to the image);
        with a window, only the tags whose box meets it."""
        w, h = self.cam.width_px, self.cam.height_px
        cam_pts = self._tag_quads @ r.T + t  # (T, 4, 3)
        in_front = np.all(cam_pts[:, :, 2] >= _NEAR_M, axis=1)  # else it cannot be fully in view
        uv = cam_pts @ self._k.T
        uv = uv[:, :, :2] / uv[:, :, 2:3]
        lo = np.floor(uv.min(axis=1))  # (T, 2)
        hi = np.ceil(uv.max(axis=1))
        edge_px = np.max(np.linalg.norm(uv - np.roll(uv, 1, axis=1), axis=2), axis=1)  # (T,)
        for i, tag in enumerate(self.vision.pad_tags):
            if not in_front[i]:
                continue
            x0 = max(0, int(lo[i, 0]) - 2)
            y0 = max(0, int(lo[i, 1]) - 2)
            x1 = min(w, int(hi[i, 0]) + 3)
            y1 = min(h, int(hi[i, 1]) + 3)
            if x1 <= x0 or y1 <= y0:
                continue
            if win is not None and (x1 <= win[0] or x0 >= win[2] or y1 <= win[1] or y0 >= win[3]):
                continue
            self._warp_tag(img, tag, float(edge_px[i]), (x0, y0, x1, y1), h_img_pad)

    def _warp_tag(
        self,
        img: ImageU8,
        tag: PadTag,
        edge_px: float,
        box: tuple[int, int, int, int],
        h_img_pad: FloatArray,
    ) -> None:
        """The tag's texture, at a resolution matched to its longest image edge ``edge_px``, warped by
        the plane homography into ``img[y0:y1, x0:x1]`` in place (pixels outside the tag kept)."""
        x0, y0, x1, y1 = box
        half_q = 0.5 * tag.size_m * 10.0 / 8.0  # with the one-cell quiet zone
        xc, yc = tag.x_m, tag.y_m
        cell_px = 1 << max(0, math.ceil(math.log2(max(edge_px / 10.0, 1.0))))
        cell_px = min(cell_px, _MAX_CELL_PX)
        tex = self._tag_texture(tag.tag_id, cell_px)
        n = tex.shape[0]
        c = 2.0 * half_q / n
        # texture pixel (u, v) centre -> pad (x, y): the texture's top row faces pad +x
        a_pad_tex = np.array(
            [[0.0, -c, xc + half_q - 0.5 * c], [c, 0.0, yc - half_q + 0.5 * c], [0.0, 0.0, 1.0]]
        )
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        hom = shift @ h_img_pad @ a_pad_tex
        # The ROI is a strided view of the frame: OpenCV writes into it directly (no copy back).
        cv2.warpPerspective(
            tex,
            hom,
            (x1 - x0, y1 - y0),
            dst=img[y0:y1, x0:x1],
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_TRANSPARENT,
        )


@functools.lru_cache(maxsize=8)
def _renderer(cam: CameraConfig, vision: VisionConfig) -> PadRenderer:
    return PadRenderer(cam, vision)


def render_pad_image(
    cam: CameraConfig,
    vision: VisionConfig,
    r_cam_pad: FloatArray,
    t_cam_pad_m: FloatArray,
    *,
    sea_seed: int = 0,
) -> ImageU8:
    """The ideal mono8 camera frame, shape (cam.height_px, cam.width_px), of the pad at a pose.

    ``r_cam_pad`` (3, 3) and ``t_cam_pad_m`` (3,) give X_cam = R X_pad + t (OpenCV camera frame,
    pad frame of :mod:`companion.core.vision.geometry`; see ``pad_pose_in_camera`` there for the
    pose from world states). ``sea_seed`` picks the background texture. Deterministic; a few ms
    per 2 MP frame. Raises :class:`RenderError` for a malformed or non-finite pose.
    """
    return _renderer(cam, vision).render(r_cam_pad, t_cam_pad_m, sea_seed=sea_seed)
