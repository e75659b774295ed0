"""The landing pad as a printable sheet at true scale: the ``[vision]`` tag layout, crop marks,
ids, sizes and the pad's orientation.

Page coordinates are millimetres from the sheet's bottom-left corner. The pad is seen from above
with its +x (bow) up the page and +y (starboard) to the right, as the pad frame of
:class:`~companion.config.sections.vision.PadTag` is seen looking down on the deck. Each tag is
drawn in the official 36h11 orientation (:func:`~companion.core.vision.tags.official_tag_image`,
top edge towards +x), as the SITL renders it and the pose code expects.

A tag is one 8 x 8-cell image placed with its exact extent in millimetres and no interpolation,
so a PDF holds each black square at the configured size (a PDF unit is 1/72 in) and printers draw
sharp cell edges at any size. :func:`pad_sheet` is the geometry (pure); :func:`write_pad` draws it
with matplotlib and writes the file.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from companion.config.sections.vision import PadTag, VisionConfig
from companion.core.vision.errors import LayoutError
from companion.core.vision.pose import layout_from_config
from companion.core.vision.tags import official_tag_image
from companion.kit.errors import PadLayoutError

__all__ = ["MM_PER_INCH", "PadSheet", "PrintedTag", "pad_sheet", "write_image_sheet", "write_pad"]

MM_PER_INCH = 25.4
_PDF_MAX_PAGE_MM = 200.0 * MM_PER_INCH  # a PDF page edge may not exceed 200 in (PDF 1.x, Acrobat)
_MAX_RASTER_PX = 12000  # longest edge of a PNG: larger sheets get a lower dpi
_QUIET_CELLS = 1  # white cells each tag needs around its black square
_CROP_GAP_MM = 3.0
_CROP_LEN_MM = 10.0
_LABEL_MIN_TAG_MM = 90.0  # tags this size and larger get their id and size printed beside them
_BOW_MARK_MM = 20.0


@dataclass(frozen=True, kw_only=True)
class PrintedTag:
    """One tag on the sheet: its black square's left/bottom edge and size (mm), and its 8 x 8 cells
    (0 black, 255 white; row 0 is the tag's top edge, towards pad +x)."""

    tag_id: int
    size_mm: float
    left_mm: float
    bottom_mm: float
    x_m: float
    y_m: float
    cells: npt.NDArray[np.uint8]
    label_mm: float  # letter height of the "id N · S mm" label under the tag; 0 when none fits


@dataclass(frozen=True, kw_only=True)
class PadSheet:
    """The whole sheet: page size, where the pad's square lies on it, its tags and annotations."""

    family: str
    page_w_mm: float
    page_h_mm: float
    pad_left_mm: float
    pad_bottom_mm: float
    pad_mm: float
    tags: tuple[PrintedTag, ...]
    bow_mark: tuple[float, float] | None  # tip of the orientation triangle inside the pad, or None
    font_mm: float  # height of the sheet's letters

    @property
    def pad_centre_mm(self) -> tuple[float, float]:
        return (self.pad_left_mm + 0.5 * self.pad_mm, self.pad_bottom_mm + 0.5 * self.pad_mm)


def _outer_extent_m(vision: VisionConfig) -> float:
    """The largest |x| reached by any tag with its quiet zone (m)."""
    return max(abs(t.x_m) + 0.5 * t.size_m * (8 + 2 * _QUIET_CELLS) / 8 for t in vision.pad_tags)


def _bow_mark(vision: VisionConfig, pad_mm: float, centre: tuple[float, float]) -> tuple[float, float] | None:
    """Tip of a triangle pointing to +x on the pad's centre line near its +x edge, when no tag
    (with its quiet zone) is in the way; None otherwise."""
    half_m = 0.5 * pad_mm / 1000.0
    tip_x_m = half_m - 0.01
    base_x_m = tip_x_m - _BOW_MARK_MM / 1000.0
    half_w_m = 0.5 * _BOW_MARK_MM / 1000.0
    for t in vision.pad_tags:
        h = 0.5 * t.size_m * (8 + 2 * _QUIET_CELLS) / 8
        if t.x_m + h > base_x_m and t.x_m - h < tip_x_m and abs(t.y_m) - h < half_w_m:
            return None
    return (centre[0], centre[1] + tip_x_m * 1000.0)


def pad_sheet(vision: VisionConfig, *, margin_mm: float = 30.0) -> PadSheet:
    """The sheet for ``vision.pad_tags`` on a ``vision.pad_size_m`` square pad.

    ``margin_mm`` of white around the pad holds the crop marks; below it a strip holds the sizes
    and the scale check, in letters that grow with the pad (3 mm, or 1/300 of the pad). Raises
    :class:`PadLayoutError` for overlapping tags, tags (with their quiet zone) beyond the pad, or a
    sheet larger than a PDF page may be."""
    if not vision.pad_tags:
        raise PadLayoutError("vision.pad_tags is empty: nothing to print")
    try:
        layout_from_config(vision)
    except LayoutError as err:
        raise PadLayoutError(f"vision.{err}") from err
    if not (math.isfinite(margin_mm) and margin_mm >= 2 * _CROP_GAP_MM + _CROP_LEN_MM):
        raise PadLayoutError(f"margin must be at least {2 * _CROP_GAP_MM + _CROP_LEN_MM} mm, got {margin_mm}")
    pad_mm = vision.pad_size_m * 1000.0
    font_mm = max(3.0, pad_mm / 300.0)
    text_mm = 9.0 * font_mm + 20.0
    for t in vision.pad_tags:
        h = 0.5 * t.size_m * (8 + 2 * _QUIET_CELLS) / 8
        if max(abs(t.x_m), abs(t.y_m)) + h > 0.5 * vision.pad_size_m + 1e-9:
            raise PadLayoutError(
                f"vision.pad_tags: tag {t.tag_id} with its quiet zone reaches beyond the "
                f"{pad_mm:.0f} mm pad (vision.pad_size_m)"
            )
    page_w = pad_mm + 2 * margin_mm
    page_h = pad_mm + 2 * margin_mm + text_mm
    if max(page_w, page_h) > _PDF_MAX_PAGE_MM:
        raise PadLayoutError(
            f"a {page_w:.0f} x {page_h:.0f} mm sheet is larger than a PDF page may be "
            f"({_PDF_MAX_PAGE_MM:.0f} mm): vision.pad_size_m = {vision.pad_size_m} is too large to print"
        )
    left, bottom = margin_mm, margin_mm + text_mm
    cx, cy = left + 0.5 * pad_mm, bottom + 0.5 * pad_mm
    tags = []
    for t in vision.pad_tags:
        s = t.size_m * 1000.0
        tags.append(
            PrintedTag(
                tag_id=t.tag_id,
                size_mm=s,
                left_mm=cx + t.y_m * 1000.0 - 0.5 * s,
                bottom_mm=cy + t.x_m * 1000.0 - 0.5 * s,
                x_m=t.x_m,
                y_m=t.y_m,
                cells=official_tag_image(t.tag_id, 1, quiet_cells=0),
                label_mm=_label_size(t, vision),
            )
        )
    return PadSheet(
        family=vision.tag_family,
        page_w_mm=page_w,
        page_h_mm=page_h,
        pad_left_mm=left,
        pad_bottom_mm=bottom,
        pad_mm=pad_mm,
        tags=tuple(tags),
        bow_mark=_bow_mark(vision, pad_mm, (cx, cy)),
        font_mm=font_mm,
    )


def _label_text(tag_id: int, size_mm: float) -> str:
    return f"id {tag_id} · {size_mm:.1f} mm"


def _label_size(tag: PadTag, vision: VisionConfig) -> float:
    """Letter height (mm) of the label under ``tag`` that stays out of every tag's quiet zone and
    on the pad: 6 % of the tag, halved until it fits, none under 2 mm."""
    if tag.size_m * 1000.0 < _LABEL_MIN_TAG_MM:
        return 0.0
    text = _label_text(tag.tag_id, tag.size_m * 1000.0)
    half_pad = 0.5 * vision.pad_size_m
    font_m = 0.06 * tag.size_m
    while font_m >= 0.002:
        top = tag.x_m - 0.5 * tag.size_m * (8 + 2 * _QUIET_CELLS) / 8 - 0.002
        box = (
            top - 1.3 * font_m,
            top,
            tag.y_m - 0.33 * font_m * len(text),
            tag.y_m + 0.33 * font_m * len(text),
        )
        clear = box[0] > -half_pad and abs(box[2]) < half_pad and abs(box[3]) < half_pad
        for other in vision.pad_tags:
            h = 0.5 * other.size_m * (8 + 2 * _QUIET_CELLS) / 8
            if (
                box[0] < other.x_m + h
                and box[1] > other.x_m - h
                and box[2] < other.y_m + h
                and box[3] > other.y_m - h
            ):
                clear = False
        if clear:
            return font_m * 1000.0
        font_m *= 0.5
    return 0.0


def _pt(mm: float) -> float:
    """Millimetres in typographic points (font sizes, line widths)."""
    return mm / MM_PER_INCH * 72.0


def _crop_marks(sheet: PadSheet) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    x0, y0, e = sheet.pad_left_mm, sheet.pad_bottom_mm, sheet.pad_mm
    g, n = _CROP_GAP_MM, _CROP_GAP_MM + _CROP_LEN_MM
    lines = []
    for cx, sx in ((x0, -1.0), (x0 + e, 1.0)):
        for cy, sy in ((y0, -1.0), (y0 + e, 1.0)):
            lines.append(((cx + sx * g, cx + sx * n), (cy, cy)))  # along the horizontal edge
            lines.append(((cx, cx), (cy + sy * g, cy + sy * n)))  # along the vertical edge
    return lines


def _summary(sheet: PadSheet) -> str:
    parts = [
        f"id {t.tag_id}: {t.size_mm:.1f} mm at x {t.x_m * 1000:+.0f}, y {t.y_m * 1000:+.0f}"
        for t in sheet.tags
    ]
    return "; ".join(parts)


def write_pad(sheet: PadSheet, path: str | Path, *, dpi: float = 150.0) -> float:
    """Draw ``sheet`` into ``path`` (format from the suffix: .pdf, .svg or .png); returns the dpi
    of a PNG (lowered so its longest edge stays within 12000 px), 72 for vector formats."""
    from matplotlib.patches import Polygon, Rectangle

    out = Path(path)
    fmt = _sheet_format(out)
    fig, ax = _page(sheet.page_w_mm, sheet.page_h_mm)
    x0, y0, e = sheet.pad_left_mm, sheet.pad_bottom_mm, sheet.pad_mm
    ax.add_patch(Rectangle((x0, y0), e, e, fill=False, edgecolor="0.85", linewidth=_pt(0.1)))
    for xs, ys in _crop_marks(sheet):
        ax.plot(xs, ys, color="black", linewidth=_pt(0.2), solid_capstyle="butt")
    for t in sheet.tags:
        ax.imshow(
            t.cells,
            cmap="gray",
            vmin=0,
            vmax=255,
            interpolation="none",
            origin="upper",
            extent=(t.left_mm, t.left_mm + t.size_mm, t.bottom_mm, t.bottom_mm + t.size_mm),
            aspect="auto",
        )
        if t.label_mm > 0.0:
            ax.text(
                t.left_mm + 0.5 * t.size_mm,
                t.bottom_mm - 0.125 * t.size_mm - 2.0,
                _label_text(t.tag_id, t.size_mm),
                ha="center",
                va="top",
                fontsize=_pt(t.label_mm),
                color="0.6",
            )
    cx, cy = sheet.pad_centre_mm
    if sheet.bow_mark is not None:
        tx, ty = sheet.bow_mark
        h = _BOW_MARK_MM
        ax.add_patch(Polygon([(tx, ty), (tx - 0.4 * h, ty - h), (tx + 0.4 * h, ty - h)], color="0.5", lw=0))
    top = y0 + e + 0.5 * (sheet.page_h_mm - y0 - e)
    f = sheet.font_mm
    ax.text(cx, top, "▲ BOW (pad +x)", ha="center", va="center", fontsize=_pt(1.4 * f))
    ax.text(
        x0 + e + 0.5 * x0,
        cy,
        "STARBOARD (pad +y) ▶",
        ha="center",
        va="center",
        rotation=-90,
        fontsize=_pt(1.4 * f),
    )
    title = (
        f"zerotilt landing pad · {sheet.family} · pad {e:.1f} x {e:.1f} mm · print at 100 % (actual size, "
        "no fit to page) and cut at the crop marks"
    )
    chars = max(20, int(e / (0.6 * f)))
    lines = [*textwrap.wrap(title, width=chars), *textwrap.wrap(_summary(sheet), width=chars)]
    ax.text(x0, y0 - 6.0, "\n".join(lines), ha="left", va="top", fontsize=_pt(f), linespacing=1.3)
    _scale_bar(ax, x0, 10.0, f)
    return _save(fig, out, fmt, dpi)


def _scale_bar(ax: Any, x0_mm: float, y_mm: float, font_mm: float) -> None:
    """A 100 mm bar with end ticks and its caption, from (x0_mm, y_mm) to the right."""
    ax.plot((x0_mm, x0_mm + 100.0), (y_mm, y_mm), color="black", linewidth=_pt(0.5), solid_capstyle="butt")
    for x in (x0_mm, x0_mm + 100.0):
        ax.plot((x, x), (y_mm - 2.0, y_mm + 2.0), color="black", linewidth=_pt(0.3))
    ax.text(
        x0_mm + 104.0, y_mm, "100 mm: measure to check the print scale", va="center", fontsize=_pt(font_mm)
    )


def _sheet_format(path: Path) -> str:
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("pdf", "png", "svg"):
        raise PadLayoutError(
            f"{path}: sheets are written as .pdf, .png or .svg, not {path.suffix or 'no suffix'!r}"
        )
    return fmt


def _page(w_mm: float, h_mm: float) -> tuple[Any, Any]:
    """A figure of exactly ``w_mm`` x ``h_mm`` whose one axes is in millimetres from bottom-left."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_mm / MM_PER_INCH, h_mm / MM_PER_INCH), dpi=72.0)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0.0, w_mm)
    ax.set_ylim(0.0, h_mm)
    ax.set_axis_off()
    return fig, ax


def _save(fig: Any, out: Path, fmt: str, dpi: float) -> float:
    w_in, h_in = fig.get_size_inches()
    if fmt == "png":
        dpi = min(dpi, _MAX_RASTER_PX / max(w_in, h_in))
    fig.savefig(out, format=fmt, dpi=dpi if fmt == "png" else 72.0, facecolor="white")
    return float(dpi) if fmt == "png" else 72.0


def write_image_sheet(
    image: npt.NDArray[np.uint8],
    w_mm: float,
    h_mm: float,
    caption: str,
    path: str | Path,
    *,
    dpi: float = 300.0,
) -> float:
    """``image`` printed exactly ``w_mm`` x ``h_mm`` (a calibration board), with a 20 mm margin,
    ``caption`` and the 100 mm scale bar below; returns the dpi as :func:`write_pad` does."""
    out = Path(path)
    fmt = _sheet_format(out)
    margin, text = 20.0, 25.0
    fig, ax = _page(w_mm + 2 * margin, h_mm + 2 * margin + text)
    bottom = margin + text
    ax.imshow(
        image,
        cmap="gray",
        vmin=0,
        vmax=255,
        interpolation="none",
        origin="upper",
        extent=(margin, margin + w_mm, bottom, bottom + h_mm),
        aspect="auto",
    )
    chars = max(30, int((w_mm + margin) / 1.8))
    ax.text(margin, bottom - 4.0, "\n".join(textwrap.wrap(caption, chars)), va="top", fontsize=_pt(3.0))
    _scale_bar(ax, margin, 8.0, 3.0)
    return _save(fig, out, fmt, dpi)
