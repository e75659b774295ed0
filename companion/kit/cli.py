"""`zerotilt pad` and `zerotilt camera check|calibrate`: the operator's field tools."""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from companion.config.errors import ConfigError
from companion.config.loader import load_config
from companion.config.model import Config
from companion.kit.errors import KitError

if TYPE_CHECKING:
    from companion.kit.calibrate import BoardSpec, BoardView

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the `pad` and `camera` commands."""
    pad = subparsers.add_parser(
        "pad",
        help="draw the configured landing pad at true scale (PDF, PNG or SVG) to print",
        description="Draws [vision] pad_tags on a vision.pad_size_m square at true scale, with crop "
        "marks, ids, sizes, the bow (+x) mark and a 100 mm scale bar. Print at 100 %%.",
    )
    pad.add_argument("--config", help="TOML config whose [vision] pad is drawn (default: the schema's)")
    pad.add_argument("--out", default="pad.pdf", help="output file, .pdf, .png or .svg (default pad.pdf)")
    pad.add_argument("--dpi", type=float, default=150.0, help="PNG resolution (lowered for huge sheets)")
    pad.add_argument("--margin-mm", type=float, default=30.0, help="white margin around the pad, mm")
    pad.set_defaults(func=_pad)

    camera = subparsers.add_parser("camera", help="check or calibrate the downward camera")
    sub = camera.add_subparsers(dest="camera_command", required=True)
    check = sub.add_parser(
        "check",
        help="frame rate, pad detection rate, pad pose and latency of a camera, live",
        description="Runs the flight's vision step (the config's camera model and pad) on a camera and "
        "prints once a second: frames and fps, detection rate and rejection reasons, capture->detection "
        "latency (device cameras; delivery->detection for files and sockets), pad range and angle.",
    )
    check.add_argument("--config", help="TOML config (camera model, pad, camera.latency_s)")
    check.add_argument(
        "--url", help="camera: device:/dev/video0, device:0, file:VIDEO_OR_DIR (default [link] frame_url)"
    )
    check.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    check.add_argument("--frames", type=int, default=None, help="stop after this many processed frames")
    check.set_defaults(func=_camera_check)

    calib = sub.add_parser(
        "calibrate",
        help="calibrate from a ChArUco board or chessboard; writes the ROS camera_info YAML",
        description="Collects board views from a camera (device:...) or every image of a folder or video "
        "(file:...), solves the intrinsics and writes a ROS camera_info YAML for camera.camera_info_yaml.",
    )
    calib.add_argument("--url", required=True, help="device:/dev/video0, device:0 or file:DIR_OR_VIDEO")
    calib.add_argument("--out", default="camera_info.yaml", help="camera_info YAML to write")
    calib.add_argument("--model", choices=("plumb_bob", "equidistant"), default="plumb_bob")
    calib.add_argument("--fit-k3", action="store_true", help="plumb_bob: also fit k3 (wide lenses)")
    calib.add_argument("--views", type=int, default=25, help="views to collect from a device")
    calib.add_argument("--duration", type=float, default=300.0, help="give up on a device after this many s")
    _board_arguments(calib)
    calib.set_defaults(func=_camera_calibrate)

    board = sub.add_parser("board", help="draw the ChArUco calibration board at true scale (PDF)")
    board.add_argument("--out", default="charuco.pdf", help="output file, .pdf, .png or .svg")
    _board_arguments(board)
    board.set_defaults(func=_camera_board)


def _board_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--board", choices=("charuco", "chessboard"), default="charuco")
    parser.add_argument("--squares", default="7x5", help="squares across x down (default 7x5)")
    parser.add_argument("--square-mm", type=float, default=40.0, help="edge of one square as printed, mm")
    parser.add_argument("--marker-mm", type=float, default=30.0, help="ChArUco marker edge as printed, mm")


def _board_spec(args: argparse.Namespace) -> BoardSpec:
    from companion.kit.calibrate import BoardKind, BoardSpec

    x, sep, y = str(args.squares).partition("x")
    if not (sep and x.isdigit() and y.isdigit()):
        raise KitError(f"--squares {args.squares!r} must be COLUMNSxROWS, e.g. 7x5")
    return BoardSpec(
        kind=BoardKind(args.board),
        squares_x=int(x),
        squares_y=int(y),
        square_m=args.square_mm / 1000.0,
        marker_m=args.marker_mm / 1000.0,
    )


def _open_camera(url: str, cfg: Config) -> tuple[Any, bool]:
    """The camera source ``url`` names and whether it is live (a device): (source, live)."""
    from companion.io.camera import DeviceCameraSource, FileCameraSource

    scheme, _, rest = url.partition(":")
    if scheme == "device" and rest:
        device: int | str = int(rest) if rest.isdigit() else rest
        source = DeviceCameraSource(
            device,
            clock=time.monotonic,
            width_px=cfg.camera.width_px,
            height_px=cfg.camera.height_px,
            latency_s=cfg.camera.latency_s,
        )
        return source, True
    if scheme == "file" and rest:
        return FileCameraSource(rest, rate_hz=cfg.vision.frame_rate_hz, t0_s=time.monotonic()), False
    raise KitError(f"camera url {url!r}: use device:/dev/videoN, device:N or file:PATH")


def _camera_check(args: argparse.Namespace) -> int:
    from companion.config.checks import config_problems
    from companion.core.vision.pipeline import make_context
    from companion.io.calibration import camera_model_from_config
    from companion.io.camera import CameraError
    from companion.kit.camera_check import format_summary, run_check

    try:
        cfg = load_config(args.config)
        problems = [p for p in config_problems(cfg) if "camera." in str(p) or "vision." in str(p)]
        if problems:
            raise problems[0]
        ctx = make_context(cfg.camera, cfg.vision, camera_model_from_config(cfg.camera))
        source, live = _open_camera(args.url or cfg.link.frame_url, cfg)
    except (ConfigError, KitError, CameraError) as err:
        print(f"zerotilt camera check: {err}", file=sys.stderr)
        return 2
    summary = asyncio.run(
        run_check(
            aiter(source),
            ctx,
            clock=time.monotonic,
            capture_latency=live,
            every_frame=not live,
            max_frames=args.frames,
            duration_s=args.duration,
            report=lambda s: print(format_summary(s), flush=True),
        )
    )
    print(format_summary(summary))
    if summary.stopped:
        print(f"camera: {summary.stopped}")
    if summary.frames_delivered == 0:
        return 1
    return 0


def _camera_calibrate(args: argparse.Namespace) -> int:
    from companion.core.vision.camera_model import DistortionModel
    from companion.io.calibration import write_camera_info
    from companion.io.camera import CameraError
    from companion.kit.calibrate import calibrate

    try:
        board = _board_spec(args)
        source, live = _open_camera(args.url, Config())
        views, size = asyncio.run(_collect_views(source, board, live, args.views, args.duration))
        if size is None:
            raise KitError(f"{args.url}: no frames")
        result = calibrate(views, size[0], size[1], DistortionModel(args.model), fit_k3=args.fit_k3)
        write_camera_info(args.out, result.intrinsics)
    except (KitError, CameraError) as err:
        print(f"zerotilt camera calibrate: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"zerotilt camera calibrate: cannot write {args.out}: {err.strerror or err}", file=sys.stderr)
        return 1
    k, d = result.intrinsics.k, result.intrinsics.dist
    print(
        f"{args.out}: {result.intrinsics.model.value} {size[0]}x{size[1]} from {result.n_views} views, "
        f"{result.n_corners} corners, RMS reprojection error {result.rms_px:.3f} px"
    )
    print(
        f"  fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f} px; "
        f"distortion {d.round(5).tolist()}"
    )
    print(f'  use it: [camera] camera_info_yaml = "{Path(args.out).resolve()}"')
    return 0


async def _collect_views(
    source: Any, board: BoardSpec, live: bool, want: int, duration_s: float
) -> tuple[list[BoardView], tuple[int, int] | None]:
    """Board views from ``source``: every view of a recording, or from a live camera up to ``want``
    views that differ (the board moved by a tenth of the image, or changed size by a fifth)."""
    from companion.io.camera import CameraStoppedError
    from companion.kit.calibrate import detect_board

    views: list[BoardView] = []
    size: tuple[int, int] | None = None
    t_end = time.monotonic() + duration_s
    try:
        async for frame in source:
            size = (frame.image.shape[1], frame.image.shape[0])
            view = await asyncio.to_thread(detect_board, frame.image, board)
            if view is None or (live and not _new_view(view, views, size)):
                continue
            views.append(view)
            if live:
                print(f"view {len(views)}/{want}: {len(view.obj_m)} corners", flush=True)
                if len(views) >= want or time.monotonic() > t_end:
                    break
    except CameraStoppedError:
        if live:
            raise
    return views, size


def _new_view(view: BoardView, views: list[BoardView], size: tuple[int, int]) -> bool:
    import numpy as np

    diag = float(np.hypot(*size))
    centre = view.img_px.mean(axis=0)
    spread = float(view.img_px.std())
    for v in views:
        moved = float(np.linalg.norm(v.img_px.mean(axis=0) - centre)) / diag
        grown = abs(float(v.img_px.std()) - spread) / max(spread, 1e-9)
        if moved < 0.1 and grown < 0.2:
            return False
    return True


def _camera_board(args: argparse.Namespace) -> int:
    from companion.kit.calibrate import board_image
    from companion.kit.pad import write_image_sheet

    try:
        board = _board_spec(args)
        w_mm, h_mm = board.squares_x * board.square_m * 1000.0, board.squares_y * board.square_m * 1000.0
        caption = (
            f"zerotilt ChArUco board {board.squares_x}x{board.squares_y}, squares "
            f"{board.square_m * 1000:.1f} mm, markers {board.marker_m * 1000:.1f} mm (DICT_5X5_100); "
            "print at 100 %, glue flat, check the 100 mm bar"
        )
        write_image_sheet(board_image(board), w_mm, h_mm, caption, args.out)
    except KitError as err:
        print(f"zerotilt camera board: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"zerotilt camera board: cannot write {args.out}: {err.strerror or err}", file=sys.stderr)
        return 1
    print(
        f"{args.out}: {w_mm:.1f} x {h_mm:.1f} mm board; calibrate with the same "
        "--squares, --square-mm and --marker-mm"
    )
    return 0


def _pad(args: argparse.Namespace) -> int:
    from companion.kit.pad import pad_sheet, write_pad

    try:
        cfg = load_config(args.config)
        sheet = pad_sheet(cfg.vision, margin_mm=args.margin_mm)
        dpi = write_pad(sheet, args.out, dpi=args.dpi)
    except (ConfigError, KitError) as err:
        print(f"zerotilt pad: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        print(f"zerotilt pad: cannot write {args.out}: {err.strerror or err}", file=sys.stderr)
        return 1
    res = f" at {dpi:.0f} dpi" if args.out.lower().endswith(".png") else ""
    print(
        f"{args.out}: {sheet.page_w_mm:.1f} x {sheet.page_h_mm:.1f} mm sheet{res}, pad "
        f"{sheet.pad_mm:.1f} mm, {len(sheet.tags)} {sheet.family} tags; print at 100 % and check the "
        "100 mm bar"
    )
    for t in sheet.tags:
        print(
            f"  id {t.tag_id:3d}: {t.size_mm:7.1f} mm at x {t.x_m * 1000:+7.1f} mm, y {t.y_m * 1000:+7.1f} mm"
        )
    return 0
