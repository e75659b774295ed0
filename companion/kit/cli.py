"""`zerotilt pad` and `zerotilt camera check|calibrate`: the operator's field tools."""

from __future__ import annotations

import argparse
import sys

from companion.config.errors import ConfigError
from companion.config.loader import load_config
from companion.kit.errors import KitError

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
