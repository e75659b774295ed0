"""Calibration round trip: synthetic views of a ChArUco board (or chessboard) through a known lens
give back that lens's intrinsics, and the YAML written reads back into the config."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import main
from companion.core.vision.camera_model import DistortionModel, Intrinsics, project_px, undistort_px
from companion.io.calibration import read_camera_info, write_camera_info
from companion.kit.calibrate import BoardKind, BoardSpec, board_image, calibrate, detect_board
from companion.kit.errors import CalibrationFailedError

W, H = 800, 600
K = np.array([[700.0, 0.0, 410.0], [0.0, 705.0, 295.0], [0.0, 0.0, 1.0]])
LENSES = {
    DistortionModel.PLUMB_BOB: np.array([-0.2, 0.05, 0.0, 0.0, 0.0]),
    DistortionModel.EQUIDISTANT: np.array([0.05, -0.01, 0.0, 0.0]),
}
PX_PER_SQUARE = 60


def _rot(rx: float, ry: float, rz: float) -> np.ndarray:
    r, _ = cv2.Rodrigues(np.array([rx, ry, rz]))
    return np.asarray(r)


def _chessboard_image(board: BoardSpec) -> np.ndarray:
    cells = (np.add.outer(np.arange(board.squares_y), np.arange(board.squares_x)) % 2) * 255
    return np.kron(cells, np.ones((PX_PER_SQUARE, PX_PER_SQUARE))).astype(np.uint8)


def _view(board: BoardSpec, intr: Intrinsics, r: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The board image seen through ``intr`` with the board at X_cam = r X_board + t."""
    art = board_image(board, PX_PER_SQUARE) if board.kind is BoardKind.CHARUCO else _chessboard_image(board)
    art = np.pad(art, PX_PER_SQUARE // 2, constant_values=255)  # white margin, as printed
    m_per_px = board.square_m / PX_PER_SQUARE
    off = PX_PER_SQUARE // 2
    s = np.array([[m_per_px, 0.0, -off * m_per_px], [0.0, m_per_px, -off * m_per_px], [0.0, 0.0, 1.0]])
    hom = K @ np.column_stack([r[:, 0], r[:, 1], t]) @ s
    pinhole = cv2.warpPerspective(art, hom, (W, H), flags=cv2.INTER_LINEAR, borderValue=90)
    grid = np.stack(np.meshgrid(np.arange(W), np.arange(H)), axis=-1).reshape(-1, 2).astype(np.float64)
    src = undistort_px(intr, grid).reshape(H, W, 2).astype(np.float32)
    return np.asarray(cv2.remap(pinhole, src[..., 0], src[..., 1], cv2.INTER_LINEAR, borderValue=90))


def _views(board: BoardSpec, intr: Intrinsics) -> list[np.ndarray]:
    """14 views with the whole board (and its white margin) in the image, as an operator takes them."""
    rng = np.random.default_rng(7)
    out: list[np.ndarray] = []
    width, height = board.squares_x * board.square_m, board.squares_y * board.square_m
    m = board.square_m / 2
    outline = np.array(
        [[-m, -m, 0.0], [width + m, -m, 0.0], [width + m, height + m, 0.0], [-m, height + m, 0.0]]
    )
    while len(out) < 14:
        r = _rot(rng.uniform(-0.45, 0.45), rng.uniform(-0.45, 0.45), rng.uniform(-0.3, 0.3))
        z = rng.uniform(0.32, 0.5)
        centre = np.array([rng.uniform(-0.12, 0.12) * z / 0.4, rng.uniform(-0.08, 0.08) * z / 0.4, z])
        t = centre - r @ np.array([width / 2, height / 2, 0.0])
        uv = project_px(intr, outline, cv2.Rodrigues(r)[0], t)
        if uv.min() > 5 and np.all(uv.max(axis=0) < (W - 5, H - 5)):
            out.append(_view(board, intr, r, t))
    return out


@pytest.mark.parametrize(
    ("kind", "model"),
    [
        (BoardKind.CHARUCO, DistortionModel.PLUMB_BOB),
        (BoardKind.CHARUCO, DistortionModel.EQUIDISTANT),
        (BoardKind.CHESSBOARD, DistortionModel.PLUMB_BOB),
    ],
)
def test_synthetic_views_give_back_the_lens(kind: BoardKind, model: DistortionModel, tmp_path: Path) -> None:
    board = BoardSpec(kind=kind)
    truth = Intrinsics(width_px=W, height_px=H, k=K, dist=LENSES[model], model=model)
    views = [v for v in (detect_board(img, board) for img in _views(board, truth)) if v is not None]
    assert len(views) >= 10
    result = calibrate(views, W, H, model)
    got = result.intrinsics
    assert result.rms_px < 0.2, f"reprojection RMS {result.rms_px:.3f} px"
    np.testing.assert_allclose(np.diag(got.k)[:2], np.diag(K)[:2], rtol=0.003)
    np.testing.assert_allclose(got.k[:2, 2], K[:2, 2], atol=1.5)
    # the lens itself: how far it moves each corner the views saw from where a pinhole of the same
    # K would put it (the calibration is only claimed where the board was)
    seen = np.concatenate([v.img_px for v in views])
    moved_true = seen - undistort_px(truth, seen)
    moved_got = seen - undistort_px(got, seen)
    assert np.abs(moved_true).max() > 10.0  # a lens worth calibrating
    err_px = float(np.abs(moved_got - moved_true).max())
    assert err_px < 0.5, f"lens displacement {err_px:.2f} px from the true lens's"
    path = tmp_path / "cam.yaml"
    write_camera_info(path, got)
    back = read_camera_info(path)
    assert back.model is model
    np.testing.assert_allclose(back.k, got.k, rtol=1e-9)


def test_too_few_views_is_a_clear_error() -> None:
    with pytest.raises(CalibrationFailedError, match="at least 4"):
        calibrate([], W, H)


def test_a_blank_image_has_no_board() -> None:
    assert detect_board(np.full((H, W), 128, np.uint8), BoardSpec()) is None
    assert detect_board(np.full((H, W), 128, np.uint8), BoardSpec(kind=BoardKind.CHESSBOARD)) is None


@pytest.mark.parametrize(
    "kwargs", [{"squares_x": 2}, {"square_m": 0.0}, {"square_m": math.nan}, {"marker_m": 0.05}]
)
def test_impossible_boards_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(CalibrationFailedError):
        BoardSpec(**kwargs)  # type: ignore[arg-type]


def test_cli_calibrates_a_folder_of_images_into_a_camera_info(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    board = BoardSpec()
    truth = Intrinsics(width_px=W, height_px=H, k=K, dist=LENSES[DistortionModel.PLUMB_BOB])
    shots = tmp_path / "shots"
    shots.mkdir()
    for i, img in enumerate(_views(board, truth)):
        cv2.imwrite(str(shots / f"{i:02d}.png"), img)
    out = tmp_path / "down.yaml"
    argv = ["camera", "calibrate", "--url", f"file:{shots}", "--out", str(out), "--square-mm", "40"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "from 14 views" in text
    assert "RMS reprojection error 0.0" in text
    got = read_camera_info(out)
    np.testing.assert_allclose(got.k[0, 0], K[0, 0], rtol=0.003)
    # a folder without the board is refused, naming the problem
    empty = tmp_path / "empty"
    empty.mkdir()
    cv2.imwrite(str(empty / "a.png"), np.full((H, W), 128, np.uint8))
    assert main(["camera", "calibrate", "--url", f"file:{empty}", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "0 usable board views" in capsys.readouterr().err
