"""The simulator's truth about a landing, kept beside the flight log it belongs to.

``zerotilt sim`` flies the SITL and the companion as two processes: the SITL knows when and how the
gear touched (its contact model), the companion's log does not. ``sim_truth.json`` in the log
directory carries the SITL's touchdowns (times in the autopilot's boot time) and the companion's
estimate of ``t_companion - t_boot`` (``boot_offset_s``), so replay reports the same touchdown as
the landing report (:mod:`companion.core.touchdown`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.core.touchdown import Touchdown, TouchdownSource

__all__ = ["SIM_TRUTH_FILE", "read_sim_touchdown", "write_sim_truth"]

SIM_TRUTH_FILE = "sim_truth.json"


def write_sim_truth(log_dir: Path, touchdowns: Sequence[dict[str, Any]], boot_offset_s: float | None) -> Path:
    """Write ``sim_truth.json`` into ``log_dir`` (the SITL's touchdown dicts as its truth JSON has them)."""
    path = Path(log_dir) / SIM_TRUTH_FILE
    doc = {"touchdowns": list(touchdowns), "boot_offset_s": boot_offset_s}
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def read_sim_touchdown(log: Path, gate_t_s: float | None) -> tuple[Touchdown | None, str | None]:
    """The first simulated touchdown on the companion clock, from ``sim_truth.json`` beside the log
    (a log directory or its ``.mcap``), with ``gate_t_s`` as its landing gate. (None, None) when
    there is no such file; (None, why) when it cannot be used."""
    log_dir = log if log.is_dir() else log.parent
    path = log_dir / SIM_TRUTH_FILE
    if not path.is_file():
        return None, None
    try:
        doc = json.loads(path.read_text())
        offset = doc.get("boot_offset_s")
        touches = doc["touchdowns"]
        if not touches:
            return None, f"{path}: the simulator saw no touchdown"
        if offset is None or not math.isfinite(float(offset)):
            return None, f"{path}: no boot clock offset: simulator times cannot be placed on the log's clock"
        td = touches[0]
        t_s, tilt = float(td["t_s"]) + float(offset), float(td["deck_tilt_rad"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
        return None, f"{path}: unreadable simulator truth: {err}"
    if not (math.isfinite(t_s) and math.isfinite(tilt)):
        return None, f"{path}: simulator touchdown not finite"
    return Touchdown(t_s=t_s, deck_tilt_rad=tilt, source=TouchdownSource.SIMULATOR, gate_t_s=gate_t_s), None
