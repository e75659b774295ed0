"""The simulator's truth kept beside a log: written by `zerotilt sim`, read by replay."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.core.touchdown import TouchdownSource
from companion.io.flight_log.sim_truth import SIM_TRUTH_FILE, read_sim_touchdown, write_sim_truth

TD = {"t_s": 40.0, "surface": "pad", "outcome": "landed", "deck_tilt_rad": 0.05}


def test_the_touchdown_comes_back_on_the_companion_clock(tmp_path: Path) -> None:
    write_sim_truth(tmp_path, [TD, {**TD, "t_s": 41.0}], boot_offset_s=1000.5)
    td, why = read_sim_touchdown(tmp_path / "run.mcap", gate_t_s=1036.5)  # the .mcap or its directory
    assert why is None
    assert td is not None
    assert td.t_s == 1040.5
    assert td.deck_tilt_rad == 0.05
    assert td.source is TouchdownSource.SIMULATOR
    assert td.gate_to_touchdown_s == pytest.approx(4.0)


def test_no_file_is_no_truth_and_no_problem(tmp_path: Path) -> None:
    assert read_sim_touchdown(tmp_path, None) == (None, None)


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ("{", "unreadable"),
        ('{"touchdowns": [], "boot_offset_s": 1.0}', "no touchdown"),
        (
            '{"touchdowns": [{"t_s": 1.0, "deck_tilt_rad": 0.1}], "boot_offset_s": null}',
            "no boot clock offset",
        ),
        ('{"touchdowns": [{"t_s": "x", "deck_tilt_rad": 0.1}], "boot_offset_s": 1.0}', "unreadable"),
        ('{"touchdowns": [{"t_s": 1.0, "deck_tilt_rad": NaN}], "boot_offset_s": 1.0}', "not finite"),
        ("[1, 2]", "unreadable"),
    ],
)
def test_a_bad_truth_file_is_a_reason_never_an_exception(tmp_path: Path, text: str, why: str) -> None:
    (tmp_path / SIM_TRUTH_FILE).write_text(text)
    td, reason = read_sim_touchdown(tmp_path, None)
    assert td is None
    assert reason is not None
    assert why in reason
