"""`zerotilt pad`: the printed tags measure the configured sizes, sit where the config puts them,
in the orientation the pose code expects, and a detector finds every one."""

from __future__ import annotations

import re
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import main
from companion.config.sections.vision import PadTag, VisionConfig
from companion.core.vision.detect import TagDetector
from companion.kit.errors import PadLayoutError
from companion.kit.pad import MM_PER_INCH, pad_sheet, write_pad

PT_MM = MM_PER_INCH / 72.0
SMALL = VisionConfig(
    pad_size_m=0.5,
    pad_tags=(
        PadTag(tag_id=0, size_m=0.12, x_m=0.15, y_m=0.0),
        PadTag(tag_id=1, size_m=0.12, x_m=0.0, y_m=0.15),
        PadTag(tag_id=7, size_m=0.06, x_m=-0.1, y_m=-0.1),
    ),
)


def _placements_mm(pdf: bytes) -> tuple[tuple[float, float], list[tuple[float, float, float, float]]]:
    """(page width, height) and every image's (left, bottom, width, height), all in mm."""
    box = re.search(rb"/MediaBox \[ 0 0 ([\d.]+) ([\d.]+) \]", pdf)
    assert box is not None
    page = (float(box.group(1)) * PT_MM, float(box.group(2)) * PT_MM)
    images = []
    for raw in re.findall(rb"stream\r?\n(.*?)\r?\nendstream", pdf, re.S):
        try:
            text = zlib.decompress(raw).decode("latin-1")
        except zlib.error:
            continue
        # matplotlib places an image by a translation, then a scale that flips it upright
        number = r"(-?[\d.]+)"
        pattern = rf"1 0 0 1 {number} {number} cm\s+{number} 0 0\s+{number} 0 {number} cm\s*/I\d+ Do"
        for x, y, w, h_flip, h in re.findall(pattern, text):
            assert float(h_flip) == -float(h)
            images.append((float(x) * PT_MM, float(y) * PT_MM, float(w) * PT_MM, float(h) * PT_MM))
    return page, images


def test_pdf_tags_measure_the_configured_size_to_a_tenth_of_a_millimetre(tmp_path: Path) -> None:
    vision = VisionConfig()  # the shipped 16-tag pad, 2 m
    sheet = pad_sheet(vision)
    path = tmp_path / "pad.pdf"
    write_pad(sheet, path)
    page, images = _placements_mm(path.read_bytes())
    assert page == pytest.approx((sheet.page_w_mm, sheet.page_h_mm), abs=0.01)
    assert len(images) == len(vision.pad_tags)
    cx, cy = sheet.pad_centre_mm
    worst = 0.0
    for tag in vision.pad_tags:
        # the tag whose centre is at its configured place on the page: +x up, +y right
        want = (cx + tag.y_m * 1000.0, cy + tag.x_m * 1000.0)
        (x, y, w, h) = min(
            images, key=lambda im: abs(im[0] + im[2] / 2 - want[0]) + abs(im[1] + im[3] / 2 - want[1])
        )
        assert (x + w / 2, y + h / 2) == pytest.approx(want, abs=0.1)
        worst = max(worst, abs(w - tag.size_m * 1000.0), abs(h - tag.size_m * 1000.0))
    assert worst < 0.1, f"largest tag size error {worst:.4f} mm"


def test_png_is_detected_at_true_scale_in_the_official_orientation(tmp_path: Path) -> None:
    path = tmp_path / "pad.png"
    dpi = write_pad(pad_sheet(SMALL), path, dpi=200.0)
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    dets = {d.tag_id: d.corners_px for d in TagDetector().detect(image)}
    assert sorted(dets) == [0, 1, 7]
    for tag in SMALL.pad_tags:
        corners = dets[tag.tag_id]  # official TL, TR, BR, BL in image pixels
        edges_mm = np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1) / dpi * MM_PER_INCH
        np.testing.assert_allclose(edges_mm, tag.size_m * 1000.0, atol=0.3)
        tl, tr, _br, bl = corners
        assert tr[0] > tl[0] + 10  # the tag's top edge runs left to right on the page ...
        assert bl[1] > tl[1] + 10  # ... and is its upper edge: the tag's top faces pad +x, page up
    # tag 1 (pad +y) is right of tag 0 (pad +x), which is above it
    assert dets[1][:, 0].mean() > dets[0][:, 0].mean()
    assert dets[0][:, 1].mean() < dets[1][:, 1].mean()


@pytest.mark.parametrize(
    ("vision", "why"),
    [
        (VisionConfig(pad_size_m=0.5), "reaches beyond the 500 mm pad"),
        (VisionConfig(pad_tags=()), "empty"),
        (
            VisionConfig(pad_tags=(PadTag(tag_id=1), PadTag(tag_id=2, x_m=0.1))),
            "overlaps the quiet zone",
        ),
    ],
)
def test_unprintable_layouts_are_refused(vision: VisionConfig, why: str) -> None:
    with pytest.raises(PadLayoutError, match=why):
        pad_sheet(vision)


def test_cli_writes_the_pad_and_refuses_a_bad_suffix(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "small.toml"
    cfg.write_text("[vision]\npad_size_m = 0.5\n[[vision.pad_tags]]\ntag_id = 3\nsize_m = 0.2\n")
    out = tmp_path / "pad.svg"
    assert main(["pad", "--config", str(cfg), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    assert "id   3:   200.0 mm" in capsys.readouterr().out
    assert main(["pad", "--config", str(cfg), "--out", str(tmp_path / "pad.txt")]) == 2
    assert "sheets are written as .pdf, .png or .svg" in capsys.readouterr().err


def test_calibration_board_is_printed_at_its_size(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "board.pdf"
    argv = [
        "camera",
        "board",
        "--out",
        str(out),
        "--squares",
        "6x4",
        "--square-mm",
        "35",
        "--marker-mm",
        "25",
    ]
    assert main(argv) == 0
    assert "210.0 x 140.0 mm board" in capsys.readouterr().out
    _page, images = _placements_mm(out.read_bytes())
    ((_x, _y, w, h),) = images
    assert (w, h) == pytest.approx((210.0, 140.0), abs=0.1)
    assert main(["camera", "board", "--out", str(out), "--squares", "6by4"]) == 2
