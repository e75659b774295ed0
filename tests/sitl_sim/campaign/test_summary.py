import json
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LANDING_OUTCOMES, LandingRecord
from sitl_sim.campaign.runner import write_outputs
from sitl_sim.campaign.summary import render_markdown, summarize


def _rec(
    seed: int,
    *,
    method: str = "mpc-ne",
    fidelity: str = "render",
    outcome: str = "landed",
    tilt: float | None = None,
    vz: float | None = None,
    gate: float | None = None,
    aborts: int = 0,
    wave_offs: int = 0,
    wall_s: float = 1.0,
    workers: int = 1,
) -> LandingRecord:
    return LandingRecord(
        key=LandingKey(scenario="harsh", wind_m_s=7.0, method=method, fidelity=fidelity, seed=seed),
        outcome=outcome,
        tilt_deg=tilt,
        rel_vz_m_s=vz,
        offset_m=None,
        gate_to_touchdown_s=gate,
        aborts=aborts,
        wave_offs=wave_offs,
        sim_time_s=10.0,
        wall_time_s=wall_s,
        workers=workers,
    )


def _hand_cell() -> list[LandingRecord]:
    return [
        _rec(0, tilt=2.0, vz=-0.1, gate=10.0),
        _rec(1, tilt=7.0, vz=0.2, gate=20.0, aborts=1),
        _rec(2, tilt=12.0, vz=0.3, gate=30.0, wave_offs=4),
        _rec(3, tilt=18.0, vz=0.4, gate=40.0),
        _rec(4, outcome="tipped", tilt=25.0, vz=0.5, gate=60.0, aborts=2),
        _rec(5, outcome="missed", tilt=3.0, vz=0.1, gate=15.0),  # off the pad: a failure, not a 3° landing
        _rec(6, outcome="timeout"),
        LandingRecord.from_error(_rec(7).key, "RuntimeError: boom", wall_time_s=0.1, workers=1),
    ]


def test_cell_statistics_by_hand() -> None:
    (cell,) = summarize(_hand_cell())["cells"]  # type: ignore[misc]
    assert cell["n"] == 7
    assert cell["errors"] == 1
    assert cell["within_deg"] == {"5": 1 / 7, "10": 2 / 7, "15": 3 / 7, "20": 4 / 7}
    assert cell["median_tilt_deg"] == 12.0  # of 2, 7, 12, 18, 25 (pad touchdowns)
    assert cell["failures"] == 2  # 25° and the miss
    assert cell["unsafe"] == 1  # the tipped touchdown: the miss is off the pad, not an unsafe touchdown
    assert cell["p95_rel_vz_m_s"] == pytest.approx(0.4 + 0.8 * (0.5 - 0.4))  # |vz| of pad touchdowns
    assert cell["gate_to_touchdown_s"] == {"median": 30.0, "p90": pytest.approx(40.0 + 0.6 * 20.0)}
    assert cell["touched_down_within_s"] == {"30": 3 / 7, "50": 4 / 7}
    assert cell["aborts_per_landing"] == pytest.approx(3 / 7)  # wave-offs are not aborts
    assert cell["wave_offs_per_landing"] == pytest.approx(4 / 7)
    assert cell["outcomes"]["timeout"] == 1


def test_throughput_divides_wall_time_by_the_workers_sharing_the_machine() -> None:
    records = [_rec(i, tilt=1.0, wall_s=4.0, workers=2, fidelity="fast") for i in range(6)]
    assert summarize(records)["landings_per_minute"] == {"fast": pytest.approx(30.0)}


def test_markdown_puts_the_papers_figures_beside_ours() -> None:
    md = render_markdown(summarize(_hand_cell()))
    row = next(line for line in md.splitlines() if line.startswith("| within 15° |"))
    assert row == "| within 15° | 43 % [16-75] | 72 % |"  # 3 of 7, its 95 % Wilson interval
    assert "| failures | 2 (29 % [8-64]) | 3 (of an unstated N) |" in md
    assert "| unsafe touchdowns (tipped, slid or bounced) | 1 (14 % [3-51]) |  |" in md


def test_a_tipped_touchdown_below_the_paper_limit_is_unsafe_not_a_failure() -> None:
    records = [
        _rec(0, outcome="tipped", tilt=18.5, vz=0.3),
        _rec(1, outcome="slid", tilt=4.0),
        _rec(2, tilt=3.0),
    ]
    (cell,) = summarize(records)["cells"]  # type: ignore[misc]
    assert cell["failures"] == 0
    assert cell["unsafe"] == 2
    assert cell["unsafe_share"] == pytest.approx(2 / 3)
    overview = next(
        line for line in render_markdown(summarize(records)).splitlines() if line.startswith("| harsh")
    )
    assert "| 0 | 2 | 0 |" in overview  # failures, unsafe, no touchdown
    bounced = [_rec(0, outcome="bounced", tilt=2.0, vz=0.4, gate=5.0), _rec(1, tilt=3.0, vz=0.3, gate=6.0)]
    (cell,) = summarize(bounced)["cells"]  # type: ignore[misc]
    assert (cell["unsafe"], cell["failures"]) == (1, 0)
    assert cell["within_deg"]["5"] == pytest.approx(0.5)  # type: ignore[index]  # it never landed
    assert cell["p95_rel_vz_m_s"] == pytest.approx(0.3)
    numeric = render_markdown(summarize([_rec(1, method="shrinking-horizon", fidelity="numeric", tilt=4.0)]))
    assert "| within 10° | 100 % [21-100] | ≈71 % |" in numeric  # 1 of 1 says little


def _by_hand_from_jsonl(path: Path) -> dict[tuple[str, str], dict[str, object]]:
    """An independent reading of results.jsonl: plain dicts, no campaign code."""
    latest: dict[str, dict[str, object]] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        row = json.loads(line)
        latest[json.dumps(row["spec"], sort_keys=True)] = row
    cells: dict[tuple[str, str], list[dict[str, object]]] = {}
    for row in latest.values():
        spec = row["spec"]
        cells.setdefault((spec["method"], spec["fidelity"]), []).append(row)  # type: ignore[index]
    out = {}
    for cell, rows in cells.items():
        flown = [r for r in rows if r["outcome"] != "error"]
        pad_tilts = sorted(r["tilt_deg"] for r in flown if r["outcome"] in ("landed", "tipped", "slid"))
        out[cell] = {
            "n": len(flown),
            "within_10": sum(t <= 10 for t in pad_tilts) / len(flown),
            "failures": sum(
                r["outcome"] == "missed" or (r["outcome"] != "missed" and (r["tilt_deg"] or 0) > 20)
                for r in flown
            ),
            "max_tilt": pad_tilts[-1],
        }
    return out


def test_summary_json_is_recomputed_from_results_jsonl(tmp_path: Path) -> None:
    records = [
        *_hand_cell(),
        *(_rec(i, method="standard", tilt=float(4 * i), gate=5.0 * i, vz=0.1) for i in range(9)),
    ]
    (tmp_path / "results.jsonl").write_text(
        "".join(json.dumps(r.to_json()) + "\n" for r in records), encoding="utf-8"
    )
    write_outputs(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    expected = _by_hand_from_jsonl(tmp_path / "results.jsonl")
    assert {(c["method"], c["fidelity"]) for c in summary["cells"]} == set(expected)
    for cell in summary["cells"]:
        want = expected[(cell["method"], cell["fidelity"])]
        assert cell["n"] == want["n"]
        assert cell["within_deg"]["10"] == pytest.approx(want["within_10"])
        assert cell["failures"] == want["failures"]
    assert (tmp_path / "summary.md").read_text(encoding="utf-8").startswith("# Campaign summary")
    for png in ("tilt_hist.png", "time_to_land.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@given(
    st.lists(
        st.tuples(st.sampled_from(LANDING_OUTCOMES), st.floats(0.0, 90.0) | st.none()),
        min_size=1,
        max_size=30,
    )
)
def test_shares_are_probabilities_that_grow_with_the_tilt_bound(rows: list[tuple[str, float | None]]) -> None:
    records = [_rec(i, outcome=o, tilt=t) for i, (o, t) in enumerate(rows)]
    (cell,) = summarize(records)["cells"]  # type: ignore[misc]
    shares = [cell["within_deg"][x] for x in ("5", "10", "15", "20")]
    assert all(0.0 <= s <= 1.0 for s in shares)
    assert shares == sorted(shares)
    assert shares[-1] + cell["failure_share"] <= 1.0 + 1e-12


def test_throughput_of_timed_runs_is_landings_over_the_runs_wall_time() -> None:
    def timed(seed: int, fidelity: str, wall_s: float, run_wall_s: float, run: str) -> LandingRecord:
        return replace(
            _rec(seed, tilt=1.0, wall_s=wall_s, workers=2, fidelity=fidelity), run=run, run_wall_s=run_wall_s
        )

    # Run A: 4 fast landings of 1 s worker time each, the last in after 3 s (start-up, an idle
    # worker at the end): 80/min, not the 120/min that wall_time / workers would claim.
    run_a = [timed(i, "fast", 1.0, 1.0 + 0.5 * i + (i == 3) * 0.5, "A") for i in range(4)]
    assert summarize(run_a)["landings_per_minute"] == {"fast": pytest.approx(80.0)}
    # Run B (a resume) mixes fidelities: its 10 s go 2:8 by worker time; an error spends time too.
    run_b = [
        timed(10, "fast", 2.0, 4.0, "B"),
        timed(11, "render", 6.0, 9.0, "B"),
        replace(
            LandingRecord.from_error(_rec(12).key, "Boom: x", wall_time_s=2.0, workers=2),
            run="B",
            run_wall_s=10.0,
        ),
    ]
    rates = summarize(run_a + run_b)["landings_per_minute"]
    assert rates == {"fast": pytest.approx(60.0 * 5 / (3.0 + 2.0)), "render": pytest.approx(60.0 * 1 / 8.0)}


def test_every_share_carries_its_wilson_interval() -> None:
    (cell,) = summarize(_hand_cell())["cells"]  # type: ignore[misc]
    low, high = cell["within_deg_ci"]["15"]
    assert low == pytest.approx(0.158, abs=1e-3)  # 3 of 7, score interval by hand
    assert high == pytest.approx(0.750, abs=1e-3)
    assert set(cell["touched_down_within_s_ci"]) == set(cell["touched_down_within_s"])
    assert cell["failure_share_ci"][0] < 2 / 7 < cell["failure_share_ci"][1]


def test_paired_comparison_counts_discordant_seeds_and_its_exact_p() -> None:
    # mpc-ne within 10 deg on seeds 0..7; standard only on seed 0; seed 9 flown by mpc-ne alone
    ne = [_rec(s, fidelity="fast", tilt=3.0) for s in range(8)] + [_rec(9, fidelity="fast", tilt=3.0)]
    std = [_rec(0, method="standard", fidelity="fast", tilt=4.0)]
    std += [_rec(s, method="standard", fidelity="fast", outcome="tipped", tilt=30.0) for s in range(1, 8)]
    paired = summarize(ne + std)["paired"]
    row = next(p for p in paired if p["criterion"] == "within 10°")  # type: ignore[union-attr]
    assert (row["a"], row["b"], row["pairs"]) == ("mpc-ne", "standard", 8)
    assert (row["both"], row["a_only"], row["b_only"], row["neither"]) == (1, 7, 0, 0)
    assert row["p_value"] == pytest.approx(2 * 0.5**7)  # two-sided exact McNemar, 7 discordant pairs
    md = render_markdown(summarize(ne + std))
    assert "| harsh | 7 m/s | fast | mpc-ne | standard | within 10° | 8 | 1 | 7 | 0 | 0 | 0.016 |" in md
