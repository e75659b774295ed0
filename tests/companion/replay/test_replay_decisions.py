"""`zerotilt replay` re-runs the mission and the controller: on a real app log (the app against the
real-time SITL, one calm-sea landing) the recorded setpoints and transitions come back exactly;
another landing method commands differently on the same inputs; an old log still replays its
estimator and says, naming the topics, why its decisions cannot be."""

from __future__ import annotations

import itertools
import json
import math
import shutil
import statistics
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.cli import main
from companion.core.mission.records import Landed
from companion.core.pipeline import VehicleStatus
from companion.core.records import DeckObservation
from companion.io.flight_log import (
    ControlTick,
    CoreStart,
    FlightLogWriter,
    FrameEvent,
    Identification,
    IdentificationStarted,
    Topic,
    read_flight_log,
)
from companion.replay.decisions import place_ticks
from companion.replay.run import ReplayOptions, replay


def _decisions(summary: dict[str, Any]) -> dict[str, Any]:
    d: dict[str, Any] = summary["decisions"]
    return d


def test_replay_of_a_real_app_log_reproduces_setpoints_and_transitions(
    app_flight: Any, tmp_path: Path
) -> None:
    assert app_flight.report.outcome == "landed", app_flight.report
    s = replay(ReplayOptions(log=app_flight.log, out_dir=tmp_path / "out", plots=False)).summary
    d = _decisions(s)
    assert d["replayed"]
    assert not d["open_loop"]
    assert d["method"] == d["recorded_method"] == "mpc-ne"
    assert d["identification_schedule"] == "recorded"
    assert d["n_ticks_placed_inexactly"] == 0
    assert d["core_code"]["same"]  # recorded and replayed by the same code
    sp = d["setpoints"]
    # ~20 s at 20 Hz, most of them streamed, the J2 descent among them
    assert d["n_ticks"] > 200
    assert sp["n_compared"] == sp["n_recorded"] > 150
    assert sp["n_presence_mismatch"] == 0
    assert sp["max_abs_diff"] <= 1e-9, sp
    assert sp["reproduced"]
    assert d["commands"]["n_mismatch"] == 0
    tr = d["transitions"]
    assert tr["same"], tr["first_difference"]
    assert [t["to"] for t in tr["replayed"]] == [t["to"] for t in tr["recorded"]]
    assert [t["to"] for t in tr["recorded"]][-4:] == ["land", "touchdown", "disarm", "done"]
    rec, rep = d["landing"]["recorded"], d["landing"]["replayed"]
    assert rep["gate_t_s"] == rec["gate_t_s"] == pytest.approx(app_flight.report.land_gate_s, abs=1e-9)
    assert rep["touchdown_t_s"] == rec["touchdown_t_s"] is not None
    assert rep["outcome"] == "landed"
    assert s["recorded_predictions"]["reproduced"]  # and the estimator part, as before


def test_another_landing_method_commands_differently_on_the_same_inputs(
    app_flight: Any, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    assert (
        main(["replay", str(app_flight.log), "--method", "shrinking-horizon", "--out", str(out), "--quiet"])
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    d = _decisions(s)
    assert d["method"] == "shrinking-horizon"
    assert d["recorded_method"] == "mpc-ne"
    assert d["open_loop"]
    assert d["note"].startswith("open loop")
    assert "did not respond" in d["note"]
    sp = d["setpoints"]
    assert not sp["reproduced"]
    assert sp["max_abs_diff"] > 0.05
    # the methods track the pad alike (J1); they part where the landing gate opens
    assert sp["first_difference_t_s"] >= d["landing"]["recorded"]["gate_t_s"] - 1e-9
    assert "decisions.png" in s["plots"]
    assert (out / "decisions.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _strip(src: Path, dst: Path, drop: set[str]) -> None:
    """Copy a log without the records of the ``drop`` topics (a log from before they existed)."""
    log = read_flight_log(src)
    kinds = {Topic.CONTROL_TICK: ControlTick, Topic.FRAME_EVENT: FrameEvent, Topic.CORE_START: CoreStart}
    skip = tuple(kinds[t] for t in drop)
    if log.run_info is None:
        raise AssertionError(f"{src}: no run info")
    with FlightLogWriter(dst, run_info=log.run_info) as w:
        for rec in log.records:
            if not isinstance(rec, skip):
                w.write(rec)


def test_a_log_without_the_tick_topics_replays_its_estimator_and_names_what_is_missing(
    app_flight: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    old = tmp_path / "old-log"
    _strip(app_flight.log, old, {Topic.CONTROL_TICK, Topic.CORE_START})
    out = tmp_path / "out"
    assert main(["replay", str(old), "--out", str(out), "--quiet", "--no-plots"]) == 0
    s = json.loads((out / "summary.json").read_text())
    d = _decisions(s)
    assert not d["replayed"]
    assert d["missing_topics"] == [Topic.CORE_START, Topic.CONTROL_TICK]  # frame events were kept
    assert "old-log" in d["why_not"]
    assert "/zerotilt/control/tick" in d["why_not"]
    assert "cannot be replayed" in capsys.readouterr().err
    assert s["recorded_predictions"]["reproduced"]  # the estimator part still runs
    assert s["mission"]["touchdown_t_s"] is not None  # and the recorded timeline is still drawn from


def test_ticks_run_on_the_snapshot_they_recorded_not_where_they_were_logged() -> None:
    def obs(t: float) -> DeckObservation:
        return DeckObservation(
            t_s=t,
            pos_ned_m=(0.0, 0.0, 0.0),
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=0.0,
            tilt_noise_rad=0.01,
            pos_noise_m=0.01,
        )

    def tick_rec(t: float, counts: tuple[int, int, int, int]) -> ControlTick:
        vehicle = VehicleStatus(
            t_s=t,
            uav=None,
            heartbeat_age_s=0.0,
            telemetry_age_s=math.inf,
            armed=False,
            offboard=False,
            landed=Landed.UNKNOWN,
        )
        return ControlTick(
            vehicle=vehicle,
            n_frames=counts[0],
            n_observations=counts[1],
            n_ident_started=counts[2],
            n_ident_applied=counts[3],
            setpoint=None,
            command=None,
        )

    frame = FrameEvent(t_s=0.9, t_capture_s=0.85, event="arrived")
    early = tick_rec(1.0, (1, 0, 0, 0))  # snapshot after the frame, logged after an observation
    late = tick_rec(1.05, (1, 1, 1, 0))
    lost = tick_rec(1.1, (2, 1, 1, 0))  # a frame it saw is not in the log
    events = [
        frame,
        FrameEvent(t_s=0.95, t_capture_s=0.9, event="no_pad", reason="no tags"),  # not a core event
        obs(0.9),
        early,
        IdentificationStarted(t_s=1.0, method="lsq-kf", n_observations=1),
        late,
        lost,
    ]
    chain, slots, inexact = place_ticks(events)
    assert chain == [frame, events[2], events[4]]
    assert slots == [[], [early], [], [late, lost]]
    assert inexact == 1


def test_another_tuning_from_a_config_file_is_replayed_open_loop(app_flight: Any, tmp_path: Path) -> None:
    from dataclasses import replace as dc_replace

    from companion.config import dump_toml, loads_config

    info = read_flight_log(app_flight.log).run_info
    assert info is not None
    cfg = loads_config(info.config_toml)
    tuned = dc_replace(cfg, control=dc_replace(cfg.control, setpoint_lead_s=0.05))
    path = tmp_path / "tuned.toml"
    path.write_text(dump_toml(tuned), encoding="utf-8")
    s = replay(
        ReplayOptions(log=app_flight.log, out_dir=tmp_path / "out", config_path=path, plots=False)
    ).summary
    d = _decisions(s)
    assert d["config_sections_changed"] == ["control"]
    assert d["open_loop"]
    assert d["identification_schedule"] == "recorded"  # the estimator and its config are the recorded ones
    assert s["recorded_predictions"]["reproduced"]
    sp = d["setpoints"]
    assert sp["max_abs_diff"] > 0.01
    assert not sp["reproduced"]


def test_a_log_cut_short_replays_its_decisions_up_to_the_cut(app_flight: Any, tmp_path: Path) -> None:
    import shutil

    cut = tmp_path / "cut"
    shutil.copytree(app_flight.log, cut)  # the log directory
    (cut / "metadata.yaml").unlink()
    mcap = cut / f"{app_flight.log.name}.mcap"
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    s = replay(ReplayOptions(log=cut, out_dir=tmp_path / "out", plots=False)).summary
    d = _decisions(s)
    assert d["replayed"]
    assert 0 < d["n_ticks"] < 400
    assert d["n_ticks_placed_inexactly"] == 0
    assert d["setpoints"]["reproduced"]
    assert any("cut short" in p for p in s["problems"]), s["problems"]


def test_the_app_logs_every_tick_with_the_snapshot_it_ran_on(app_flight: Any) -> None:
    """What the app writes, independently of replay: one tick record per control tick, in time
    order at the control rate; its counts never run ahead of the core events logged before it; as
    many frame arrivals as the app counted; every begun identification logged before its counts."""
    log = read_flight_log(app_flight.log)
    assert log.problems == ()
    seen = [0, 0, 0, 0]  # frames arrived, observations, identifications begun, applied
    ticks: list[ControlTick] = []
    for rec in log.records:
        if isinstance(rec, ControlTick):
            assert all(c <= s for c, s in zip(rec.counts, seen, strict=True)), (rec.counts, seen)
            ticks.append(rec)
        elif isinstance(rec, FrameEvent):
            seen[0] += rec.event == "arrived"
        elif isinstance(rec, DeckObservation):
            seen[1] += 1
        elif isinstance(rec, IdentificationStarted):
            seen[2] += 1
        elif isinstance(rec, Identification):
            seen[3] += 1
    assert seen[0] == app_flight.report.frames
    assert seen[1] == app_flight.report.observations
    assert seen[2] >= seen[3] >= 1
    t = [tk.t_s for tk in ticks]
    assert t == sorted(t)
    # The median interval: the rate the loop keeps; a tick the scheduler delays on a loaded machine
    # lengthens one interval, not the rate.
    period_s = statistics.median(b - a for a, b in itertools.pairwise(t))
    assert period_s == pytest.approx(0.05, rel=0.1)  # control.rate_hz = 20
    (start,) = log.of_type(CoreStart)
    assert start.method == "mpc-ne"
    assert start.t_s <= t[0]
    assert all(not tk.error for tk in ticks)


@settings(max_examples=80, deadline=None)
@given(data=st.data())
def test_placement_finds_each_ticks_snapshot_however_late_it_was_logged(data: st.DataObject) -> None:
    """Ticks snapshot the core at points p_1 <= p_2 <= ... of the event stream and are logged at
    q_i >= p_i (their executor finished later), in order: placement recovers every p_i exactly."""
    kinds = data.draw(st.lists(st.integers(0, 3), max_size=40))
    n = len(kinds)
    snaps = sorted(data.draw(st.lists(st.integers(0, n), max_size=12)))
    logged: list[int] = []
    for p in snaps:
        logged.append(data.draw(st.integers(max(p, logged[-1] if logged else 0), n)))

    def chain_event(i: int, kind: int) -> Any:
        t = float(i)
        if kind == 0:
            return FrameEvent(t_s=t, t_capture_s=t, event="arrived")
        if kind == 1:
            return DeckObservation(
                t_s=t,
                pos_ned_m=(0.0, 0.0, 0.0),
                roll_rad=0.0,
                pitch_rad=0.0,
                yaw_rad=0.0,
                tilt_noise_rad=0.01,
                pos_noise_m=0.01,
            )
        if kind == 2:
            return IdentificationStarted(t_s=t, method="lsq-kf")
        return Identification(t_s=t, method="lsq-kf", modes=())

    def counts_at(p: int) -> tuple[int, int, int, int]:
        c = [0, 0, 0, 0]
        for k in kinds[:p]:
            c[k] += 1
        return (c[0], c[1], c[2], c[3])

    ticks = [
        ControlTick(
            vehicle=VehicleStatus(
                t_s=float(p),
                uav=None,
                heartbeat_age_s=0.0,
                telemetry_age_s=0.0,
                armed=False,
                offboard=False,
                landed=Landed.UNKNOWN,
            ),
            n_frames=counts_at(p)[0],
            n_observations=counts_at(p)[1],
            n_ident_started=counts_at(p)[2],
            n_ident_applied=counts_at(p)[3],
            setpoint=None,
            command=None,
        )
        for p in snaps
    ]
    events: list[Any] = []
    for i in range(n + 1):
        events += [tk for tk, q in zip(ticks, logged, strict=True) if q == i]
        if i < n:
            events.append(chain_event(i, kinds[i]))
    _, slots, inexact = place_ticks(events)
    assert inexact == 0
    assert [(i, tk.t_s) for i, slot in enumerate(slots) for tk in slot] == [(p, float(p)) for p in snaps]


def test_a_recorded_controller_failure_is_followed_when_replaying_the_recorded_controller(
    app_flight: Any,
) -> None:
    """A tick that raised in flight (here: one made to, in the log) is an input of the recorded
    controller's replay: the mission holds as it would have; another controller runs its own."""
    import dataclasses

    from companion.config import loads_config
    from companion.core.pipeline import make_core
    from companion.replay.decisions import replay_decisions

    log = read_flight_log(app_flight.log)
    assert log.run_info is not None
    cfg = loads_config(log.run_info.config_toml)
    (start,) = log.of_type(CoreStart)
    events = [
        r
        for r in log.records
        if isinstance(r, FrameEvent | DeckObservation | IdentificationStarted | Identification | ControlTick)
    ]
    k = next(
        i for i, r in enumerate(events) if isinstance(r, ControlTick) and r.prediction_source == "estimator"
    )
    tick = events[k]
    assert isinstance(tick, ControlTick)
    events[k] = dataclasses.replace(tick, setpoint=None, command=None, error="RuntimeError: solver exploded")
    setup = make_core(cfg, method=start.method)
    followed = replay_decisions(events, setup, start, schedule="recorded", follow_recorded_failures=True)
    own = replay_decisions(events, setup, start, schedule="recorded", follow_recorded_failures=False)
    failed = [t for t in followed.ticks if t.error]
    assert len(failed) == 1
    assert "recorded; the replayed tick did not raise" in failed[0].error
    hold = [tr for tr in followed.transitions if tr.to_state.value == "hold"]
    assert hold, followed.transitions
    assert "MPC failed" in hold[0].reason
    assert not any(t.error for t in own.ticks)
    assert not any(tr.to_state.value == "hold" for tr in own.transitions)


def test_another_estimator_tuning_identifies_on_its_own_schedule(app_flight: Any, tmp_path: Path) -> None:
    from dataclasses import replace as dc_replace

    from companion.config import dump_toml, loads_config

    info = read_flight_log(app_flight.log).run_info
    assert info is not None
    cfg = loads_config(info.config_toml)
    tuned = dc_replace(cfg, waves=dc_replace(cfg.waves, fft_interval_s=2.5))
    path = tmp_path / "waves.toml"
    path.write_text(dump_toml(tuned), encoding="utf-8")
    opts = ReplayOptions(log=app_flight.log, out_dir=tmp_path / "out", config_path=path, plots=False)
    s = replay(opts).summary
    d = _decisions(s)
    assert d["config_sections_changed"] == ["waves"]
    assert d["identification_schedule"] == "at-tick"
    assert s["schedule"] == "synchronous"
    assert d["open_loop"]
    # identifying every 2.5 s instead of 5 s: more identifications over the same flight
    recorded = sum(isinstance(r, Identification) for r in read_flight_log(app_flight.log).records)
    assert d["n_identifications"] > recorded


def test_report_and_replay_give_the_same_touchdown_on_the_same_log(app_flight: Any, tmp_path: Path) -> None:
    """One definition (companion.core.touchdown): the landing report of `zerotilt sim` and replay of
    its log agree, from the simulator's truth kept beside the log; without it replay says it used
    the estimator's view instead."""
    from companion.launch.simulate import merge_report

    report = merge_report(app_flight.truth, app_flight.report.to_json(), wall_s=0.0)
    assert report.tilt_deg is not None
    assert report.gate_to_touchdown_s is not None
    m = replay(ReplayOptions(log=app_flight.log, out_dir=tmp_path / "a", plots=False)).summary["mission"]
    assert m["touchdown_source"] == report.touchdown_source == "simulator truth"
    assert abs(m["tilt_at_touchdown_deg"] - report.tilt_deg) < 0.1
    assert abs(m["gate_to_touchdown_s"] - report.gate_to_touchdown_s) < 0.1

    bare = tmp_path / "bare"
    shutil.copytree(app_flight.log, bare)
    (bare / "sim_truth.json").unlink()
    m = replay(ReplayOptions(log=bare, out_dir=tmp_path / "b", plots=False)).summary["mission"]
    assert m["touchdown_source"].startswith("estimator")
    contact_s = (
        app_flight.report.land_gate_s + report.gate_to_touchdown_s
    )  # the truth, on the companion clock
    assert contact_s <= m["touchdown_t_s"] < contact_s + 3.0  # the autopilot reports contact after it happens
