"""A recorded flight for the replay tests: the app's estimator loop, logged the way the app logs it.

Observations arrive at a jittered ~30 Hz (seeded) from a two-mode deck; every 50 ms a controller
tick asks for a prediction and, when due, begins an identification whose result is applied three
observations later (as if it ran in an executor thread).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion import __version__
from companion.config import Config, dump_toml
from companion.config.sections.flight_log import FlightLogConfig
from companion.core.records import DeckObservation, DeckPrediction, UavState
from companion.core.waves import IdentifiedModes, make_estimator
from companion.io.flight_log import (
    FlightLogger,
    IdentificationStarted,
    MissionTransition,
    PredictionRecord,
    RunInfo,
    identification_record,
)

DURATION_S = 30.0
TICK_S = 0.05
APPLY_DELAY_OBS = 3


@dataclass(frozen=True)
class RecordedFlight:
    path: Path
    cfg: Config
    predictions: tuple[tuple[float, DeckPrediction], ...]
    n_observations: int


def deck_truth(t_s: float) -> tuple[float, float, float]:
    roll = 0.18 * math.sin(2 * math.pi * 0.1 * t_s + 0.3) + 0.06 * math.sin(2 * math.pi * 0.23 * t_s)
    pitch = 0.12 * math.sin(2 * math.pi * 0.15 * t_s + 1.0)
    heave = 0.4 * math.sin(2 * math.pi * 0.12 * t_s)
    return roll, pitch, heave


def fly(path: Path, cfg: Config, *, keyed: bool = True, duration_s: float = DURATION_S) -> RecordedFlight:
    """Fly the estimator loop and log it. ``keyed``: the app's real pattern - the controller tick
    predicts from a snapshot in an executor and its record is logged one observation later, with
    the snapshot's counts; otherwise every record is logged at once, in call order, without counts.
    """
    rng = np.random.default_rng(7)
    est = make_estimator(cfg.waves)
    state = est.init()
    logger = FlightLogger(
        path,
        run_info=RunInfo(software_version=__version__, config_toml=dump_toml(cfg), command="test"),
        cfg=FlightLogConfig(),
    )
    made: list[tuple[float, DeckPrediction]] = []
    pending: list[tuple[int, float, IdentifiedModes]] = []
    late: list[PredictionRecord] = []
    t, next_tick, n_obs = 0.0, 0.0, 0
    logger.log(MissionTransition(t_s=0.0, from_state="preflight", to_state="gather", reason="pad seen"))
    while t < duration_s:
        t += 1.0 / 30.0 + float(rng.uniform(-0.004, 0.004))
        roll, pitch, heave = deck_truth(t)
        obs = DeckObservation(
            t_s=t,
            pos_ned_m=(0.0, 0.0, -heave),
            roll_rad=roll + float(rng.uniform(-0.02, 0.02)),
            pitch_rad=pitch + float(rng.uniform(-0.02, 0.02)),
            yaw_rad=0.0,
            tilt_noise_rad=0.012,
            pos_noise_m=0.02,
        )
        state = est.observe(state, obs)
        logger.log(obs)
        n_obs += 1
        for rec in late:  # the executor's tick finished after this observation
            logger.log(rec)
        late.clear()
        logger.log(
            UavState(
                t_s=t,
                pos_ned_m=(0.0, 0.0, -3.0 + t / 20.0),
                vel_ned_m_s=(0.0, 0.0, 0.05),
                roll_rad=0.0,
                pitch_rad=0.0,
                yaw_rad=0.0,
            )
        )
        for item in [p for p in pending if p[0] <= n_obs]:
            pending.remove(item)
            _, t_started, modes = item
            n_before = state.n_obs
            state = est.apply_identification(state, modes)
            logger.log(
                identification_record(
                    t, modes, t_started_s=t_started, n_observations=n_before if keyed else None
                )
            )
        if t >= next_tick:
            next_tick += TICK_S
            snapshot = state
            pred = est.predict(snapshot, t, 0.01, 101)
            if isinstance(pred, DeckPrediction):
                made.append((t, pred))
                if keyed:
                    late.append(
                        PredictionRecord(
                            t_s=t,
                            method=est.method,
                            prediction=pred,
                            n_observations=snapshot.n_obs,
                            n_identifications=snapshot.n_ident,
                        )
                    )
                else:
                    logger.log(PredictionRecord(t_s=t, method=est.method, prediction=pred))
            if not pending and est.identify_due(state, t):
                n_start = state.n_obs
                state, window = est.begin_identification(state, t)
                logger.log(
                    IdentificationStarted(t_s=t, method=est.method, n_observations=n_start if keyed else None)
                )
                pending.append((n_obs + APPLY_DELAY_OBS, t, est.identify(window)))
    for rec in late:
        logger.log(rec)
    logger.log(MissionTransition(t_s=22.0, from_state="gather", to_state="land", reason="confident"))
    logger.log(MissionTransition(t_s=27.0, from_state="land", to_state="touchdown", reason="landed state"))
    stats = logger.close()
    if stats.dropped_queue_full or stats.failed:
        raise RuntimeError(f"test flight log lost records: {stats}")
    return RecordedFlight(path=path, cfg=cfg, predictions=tuple(made), n_observations=n_obs)


@pytest.fixture(scope="session")
def recorded_flight(tmp_path_factory: pytest.TempPathFactory) -> RecordedFlight:
    cfg = Config()
    cfg = replace(cfg, waves=replace(cfg.waves, window_s=30.0))
    return fly(tmp_path_factory.mktemp("flight") / "sim-log", cfg)


@pytest.fixture
def fly_flight() -> Callable[..., RecordedFlight]:
    """:func:`fly`, for tests that record their own flight."""
    return fly


@dataclass(frozen=True)
class AppFlight:
    """A real short run of the app against the real-time SITL (calm sea, 1 m/s wind), logged."""

    log: Path
    report: Any
    truth: dict[str, Any]


async def _fly_app(log_dir: Path, max_wall_s: float) -> AppFlight:
    import asyncio

    from companion.app import CompanionApp
    from companion.launch.simulate import SimOptions, keep_truth_with_log, sim_configs, sitl_truth
    from sitl_sim.realtime import RealtimeSitl

    cfg, _ = sim_configs(Config(), SimOptions(scenario="calm", wind_m_s=1.0, seed=3, camera="pose"))
    cfg = replace(cfg, logs=replace(cfg.logs, enabled=True, directory=str(log_dir)))
    sitl = RealtimeSitl(cfg)
    await sitl.start()
    sitl_stop = asyncio.Event()
    sitl_task = asyncio.create_task(sitl.run(sitl_stop))
    app = CompanionApp(cfg, exit_on_terminal_s=0.3, command="sim")
    stop = asyncio.Event()
    try:
        async with asyncio.timeout(max_wall_s + 15.0):
            task = asyncio.create_task(app.run(stop))
            done, _ = await asyncio.wait({task}, timeout=max_wall_s)
            if not done:
                stop.set()  # not landed in time: the log so far is still a real flight
            report = await task
    finally:
        sitl_stop.set()
        await sitl_task
        await sitl.close()
    if report.log is None:
        raise RuntimeError(f"the app wrote no flight log: {report}")
    truth = sitl_truth(sitl.world)
    keep_truth_with_log(truth, report.to_json())  # as `zerotilt sim` does
    return AppFlight(log=Path(report.log), report=report, truth=truth)


@pytest.fixture(scope="session")
def app_flight(tmp_path_factory: pytest.TempPathFactory) -> AppFlight:
    """One landing flown by the real app (a ~20 s real-time run), shared by the replay tests."""
    import asyncio

    return asyncio.run(_fly_app(tmp_path_factory.mktemp("app-flight"), max_wall_s=40.0))
