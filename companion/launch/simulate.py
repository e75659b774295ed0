"""`zerotilt sim`: the SITL and the companion as two processes over real MAVLink 2 on loopback.

The parent picks three free loopback ports, writes one config per process and starts

- the SITL child (``python -m companion.launch.simulate sitl-child``): :class:`sitl_sim.realtime.RealtimeSitl`
  in wall-clock time; on SIGTERM it writes the ground truth (touchdowns) as JSON and exits;
- the companion child (``zerotilt run --config ... --report-json ...``): exactly what flies on the
  vehicle, ending a few seconds after its mission reaches a terminal state.

When the companion exits (or the time limit passes) the parent stops the SITL and merges both into
the landing report: outcome, deck tilt at touchdown, relative vertical speed, lateral offset, landing
gate to touchdown, attempts/aborts, setpoint-stream interval p50/p99/max, MPC time p50/p99, the log.

The drone starts hovering (HOLD) near the pad at about hover height, offset by a seeded 0.5-1.5 m,
so a run exercises search, alignment, gathering and the landing.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import logging
import math
import os
import signal
import socket
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from companion.config.loader import dump_toml, load_config
from companion.config.model import Config
from companion.core.touchdown import Touchdown, TouchdownSource
from companion.launch.exit_status import sim_status

__all__ = [
    "LandingReport",
    "SimOptions",
    "format_report",
    "keep_truth_with_log",
    "merge_report",
    "run_sim",
    "sim_configs",
    "sitl_truth",
]

_log = logging.getLogger(__name__)
_SITL_STOP_TIMEOUT_S = 10.0


@dataclass(frozen=True, kw_only=True)
class SimOptions:
    scenario: str | None = None
    wind_m_s: float | None = None
    seed: int | None = None
    method: str | None = None
    camera: str | None = None  # pose | image
    max_time_s: float = 170.0
    linger_s: float = 2.0
    stall_in_land_s: float = 0.0  # fault injection: SIGSTOP the companion this long on entering LAND
    signing: bool = False  # MAVLink 2 signing both ways (see sim_signing_key)


@dataclass(frozen=True, kw_only=True)
class LandingReport:
    """The ``zerotilt sim`` report; :meth:`to_json` is the ``--json`` document."""

    outcome: str
    tilt_deg: float | None
    rel_vz_m_s: float | None
    offset_m: float | None
    gate_to_touchdown_s: float | None
    attempts: int
    aborts: int
    setpoint_interval_ms: dict[str, float]
    mpc_ms: dict[str, float | None]
    log: str | None
    mpc_cpu_ms: dict[str, float | None] = dataclasses.field(default_factory=dict)
    touchdown_source: str | None = None
    """Where the touchdown figures come from (:class:`~companion.core.touchdown.TouchdownSource`)."""
    mission_state: str
    wall_time_s: float
    detail: str
    faults: str = ""
    wave_offs: int = 0
    exit_status: int = 0  # see companion.launch.exit_status

    @property
    def safe(self) -> bool:
        return self.outcome == "landed"

    def to_json(self) -> dict[str, Any]:
        return {
            "outcome": self.outcome,
            "tilt_deg": self.tilt_deg,
            "rel_vz_m_s": self.rel_vz_m_s,
            "offset_m": self.offset_m,
            "gate_to_touchdown_s": self.gate_to_touchdown_s,
            "touchdown_source": self.touchdown_source,
            "attempts": self.attempts,
            "aborts": self.aborts,
            "wave_offs": self.wave_offs,
            "setpoint_interval_ms": self.setpoint_interval_ms,
            "mpc_ms": self.mpc_ms,
            "mpc_cpu_ms": self.mpc_cpu_ms,
            "log": self.log,
            "mission_state": self.mission_state,
            "wall_time_s": self.wall_time_s,
            "detail": self.detail,
            "faults": self.faults,
            "exit_status": self.exit_status,
        }


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def sim_signing_key(cfg: Config, opts: SimOptions) -> str:
    """The hex key both processes sign with, or "" for none: the [link] key (hex or key file) when
    one is configured, else the [sim] one, else with ``opts.signing`` a fresh random key."""
    from companion.io.mavlink import load_signing_key

    link_key = load_signing_key(key_hex=cfg.link.signing_key_hex, key_file=cfg.link.signing_key_file)
    if link_key is not None:
        return link_key.secret.hex()
    if cfg.sim.mavlink_signing_key_hex:
        return cfg.sim.mavlink_signing_key_hex
    return os.urandom(32).hex() if opts.signing else ""


def sim_configs(cfg: Config, opts: SimOptions) -> tuple[Config, Config]:
    """(SITL config, companion config) for one run on fresh loopback ports."""
    ap_port, companion_port, frame_port = _free_udp_port(), _free_udp_port(), _free_tcp_port()
    key_hex = sim_signing_key(cfg, opts)
    sim = cfg.sim
    seed = sim.seed if opts.seed is None else opts.seed
    rng = np.random.default_rng([seed, 0x515])
    bearing = float(rng.uniform(0.0, 2.0 * math.pi))
    dist_m = float(rng.uniform(0.5, 1.5))
    boat = sim.boat_pos_ned_m
    sim = dataclasses.replace(
        sim,
        scenario=sim.scenario if opts.scenario is None else opts.scenario,
        wind_mean_m_s=sim.wind_mean_m_s if opts.wind_m_s is None else opts.wind_m_s,
        seed=seed,
        camera_mode=sim.camera_mode if opts.camera is None else opts.camera,
        boat_pos_ned_m=(dist_m * math.cos(bearing), dist_m * math.sin(bearing), boat[2]),
        start_alt_m=cfg.mission.hover_height_m - boat[2],
        mavlink_bind_host="127.0.0.1",
        mavlink_bind_port=ap_port,
        mavlink_remote_host="127.0.0.1",
        mavlink_remote_port=companion_port,
        mavlink_lock_remote=True,  # both ends know each other: neither can be taken by a stray
        frame_host="127.0.0.1",
        frame_port=frame_port,
        mavlink_signing_key_hex=key_hex,
    )
    link = dataclasses.replace(
        cfg.link,
        url=f"udpin:127.0.0.1:{companion_port}",
        udp_peer=f"127.0.0.1:{ap_port}",
        frame_url=f"tcp:127.0.0.1:{frame_port}",
    )
    if key_hex and not cfg.link.signing_key_file:
        link = dataclasses.replace(link, signing_key_hex=key_hex)
    mission = dataclasses.replace(cfg.mission, auto_engage=True)  # the simulation engages by itself
    both = dataclasses.replace(cfg, sim=sim, link=link, mission=mission)
    return both, both


def _truth_of(path: Path) -> dict[str, Any]:
    try:
        doc: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        return {"error": f"no SITL truth at {path}: {err}", "touchdowns": []}
    return doc


def _report_of(path: Path) -> dict[str, Any] | None:
    try:
        doc: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc


def merge_report(
    truth: dict[str, Any], app: dict[str, Any] | None, wall_s: float, *, t_start_s: float | None = None
) -> LandingReport:
    """The landing report from the SITL's truth and the companion's own report. ``t_start_s``: the
    run's start on the companion clock (its log's run information), so the touchdown is told in
    seconds since the run's start, the time base of replay and the log viewers."""
    touches = truth.get("touchdowns", [])
    report = _merge(touches, truth, app or {}, wall_s, t_start_s)
    return dataclasses.replace(report, exit_status=int(sim_status(report.outcome, app)))


def _merge(
    touches: list[Any], truth: dict[str, Any], app: dict[str, Any], wall_s: float, t_start_s: float | None
) -> LandingReport:
    mission_state = str(app.get("mission_state", "unknown"))
    attempts = int(app.get("attempts", 0))
    aborts = int(app.get("aborts", 0))
    wave_offs = int(app.get("wave_offs", 0))
    interval = app.get("setpoint_interval_ms", {"p50": 0.0, "p99": 0.0, "max": 0.0})
    mpc = app.get("mpc_ms", {"p50": None, "p99": None})
    common: dict[str, Any] = {
        "attempts": attempts,
        "aborts": aborts,
        "wave_offs": wave_offs,
        "setpoint_interval_ms": interval,
        "mpc_ms": mpc,
        "mpc_cpu_ms": app.get("mpc_cpu_ms", {}),
        "log": app.get("log"),
        "mission_state": mission_state,
        "wall_time_s": wall_s,
    }
    if not touches:
        outcome = "aborted" if mission_state in ("aborted", "failsafe", "relinquished") else "timeout"
        if not app:
            outcome = "error"
        detail = truth.get("error") or app.get("error") or f"no touchdown; mission ended in {mission_state}"
        return LandingReport(
            outcome=outcome, tilt_deg=None, rel_vz_m_s=None, offset_m=None, gate_to_touchdown_s=None,
            detail=str(detail), **common,
        )  # fmt: skip
    from sitl_sim.contact import landing_outcome  # the simulator's classification (sim runs only)

    td = touches[0]
    # a truth written without "attached" (older SITL children) is read as resting where it touched
    outcome = landing_outcome(str(td["surface"]), str(td["outcome"]), truth.get("attached", td["surface"]))
    gate = app.get("land_gate_boot_s")
    touch = Touchdown(
        t_s=float(td["t_s"]),
        deck_tilt_rad=float(td["deck_tilt_rad"]),
        source=TouchdownSource.SIMULATOR,
        gate_t_s=None if gate is None else float(gate),
    )
    when = _when(touch.t_s, app, t_start_s)
    return LandingReport(
        outcome=outcome,
        tilt_deg=touch.tilt_deg,
        rel_vz_m_s=float(td["rel_normal_speed_m_s"]),
        offset_m=float(td["lateral_offset_m"]),
        gate_to_touchdown_s=touch.gate_to_touchdown_s,
        touchdown_source=touch.source.value,
        detail=f"touched {td['surface']} {when}; mission ended in {mission_state}",
        **common,
    )


def format_report(r: LandingReport) -> str:
    """The human-readable landing report."""

    def num(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    iv, mpc, cpu = r.setpoint_interval_ms, r.mpc_ms, r.mpc_cpu_ms
    unsafe = "" if r.safe else " (NOT a safe landing)"
    lines = [
        f"outcome                {r.outcome}{unsafe}, exit status {r.exit_status}",
        f"deck tilt at touchdown {num(r.tilt_deg, '.2f')} deg"
        + (f"  ({r.touchdown_source})" if r.touchdown_source else ""),
        f"relative vz            {num(r.rel_vz_m_s, '.2f')} m/s",
        f"lateral offset         {num(r.offset_m, '.2f')} m",
        f"gate to touchdown      {num(r.gate_to_touchdown_s, '.1f')} s",
        f"attempts / aborts      {r.attempts} / {r.aborts}",
        f"descent wave-offs      {r.wave_offs}",
        f"setpoint interval      p50 {iv['p50']:.1f}  p99 {iv['p99']:.1f}  max {iv['max']:.1f} ms",
        (
            f"MPC time               p50 {num(mpc.get('p50'), '.1f')}  p99 {num(mpc.get('p99'), '.1f')} ms"
            f"  (CPU p50 {num(cpu.get('p50'), '.1f')}  p99 {num(cpu.get('p99'), '.1f')} ms)"
        ),
        f"mission                {r.mission_state} ({r.detail})",
        f"wall time              {r.wall_time_s:.1f} s",
        *([f"faults injected        {r.faults}"] if r.faults else []),
        f"log                    {r.log or '-'}",
    ]
    return "\n".join(lines)


async def _wait_process(proc: asyncio.subprocess.Process, timeout_s: float) -> int | None:
    try:
        async with asyncio.timeout(timeout_s):
            return await proc.wait()
    except TimeoutError:
        return None


async def _stop_process(proc: asyncio.subprocess.Process, name: str) -> None:
    if proc.returncode is not None:
        return
    proc.send_signal(signal.SIGTERM)
    if await _wait_process(proc, _SITL_STOP_TIMEOUT_S) is None:
        _log.error("child did not stop on SIGTERM; killing it", extra={"child": name, "pid": proc.pid})
        proc.kill()
        await proc.wait()


async def run_sim(cfg: Config, opts: SimOptions, *, workdir: Path | None = None) -> LandingReport:
    """Fly one landing with the SITL and the companion as two processes; the merged report."""
    sitl_cfg, companion_cfg = sim_configs(cfg, opts)
    with tempfile.TemporaryDirectory(prefix="zerotilt-sim-") as tmp_name:
        tmp = workdir or Path(tmp_name)
        tmp.mkdir(parents=True, exist_ok=True)
        sitl_toml, companion_toml = tmp / "sitl.toml", tmp / "companion.toml"
        sitl_toml.write_text(dump_toml(sitl_cfg))
        companion_toml.write_text(dump_toml(companion_cfg))
        truth_json, app_json = tmp / "truth.json", tmp / "companion.json"
        t0 = time.monotonic()
        sitl = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "companion.launch.simulate", "sitl-child",
            "--config", str(sitl_toml), "--truth-json", str(truth_json),
        )  # fmt: skip
        run_args = [
            "--config", str(companion_toml), "--report-json", str(app_json),
            "--exit-on-terminal", str(opts.linger_s), "--max-time", str(opts.max_time_s),
        ]  # fmt: skip
        if opts.method is not None:
            run_args += ["--method", opts.method]
        stall = opts.stall_in_land_s > 0.0
        level = "INFO" if stall else "WARNING"  # INFO: the transitions the stall waits for
        companion = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "companion.cli", "--log-level", level, "run", *run_args,
            stderr=asyncio.subprocess.PIPE if stall else None,
        )  # fmt: skip
        stall_task = asyncio.create_task(_stall_in_land(companion, opts.stall_in_land_s)) if stall else None
        try:
            code = await _wait_process(companion, opts.max_time_s + 20.0)
            if code is None:
                _log.error("companion did not finish in time; stopping it")
                await _stop_process(companion, "companion")
        finally:
            await _stop_process(companion, "companion")
            await _stop_process(sitl, "sitl")
        faults = ""
        if stall_task is not None:
            faults = await stall_task
        wall_s = time.monotonic() - t0
        truth, app = _truth_of(truth_json), _report_of(app_json)
        keep_truth_with_log(truth, app)
        report = merge_report(truth, app, wall_s, t_start_s=_run_start_s(app))
        return dataclasses.replace(report, faults=faults)


async def _stall_in_land(proc: asyncio.subprocess.Process, stall_s: float) -> str:
    """Fault injection: read the companion's log (stderr, passing on warnings and errors); on its
    first entry into LAND stop the whole process (SIGSTOP) for ``stall_s`` of wall time, then let it
    go on (SIGCONT). What was done, for the report."""
    done = "no stall: the companion never entered LAND"
    stream = proc.stderr
    if stream is None:
        return done
    while line_bytes := await stream.readline():
        line = line_bytes.decode("utf-8", "replace")
        if " WARNING " in line or " ERROR " in line or " CRITICAL " in line:
            sys.stderr.write(line)
        if done.startswith("no stall") and "mission transition" in line and "to=land" in line:
            proc.send_signal(signal.SIGSTOP)
            t0 = time.monotonic()
            await asyncio.sleep(stall_s)
            proc.send_signal(signal.SIGCONT)
            done = f"companion stopped (SIGSTOP) {time.monotonic() - t0:.3f} s on entering LAND"
    return done


def _run_start_s(app: dict[str, Any] | None) -> float | None:
    """The run's start on the companion clock, from its log (None without a log)."""
    from companion.io.flight_log import read_run_info

    log = (app or {}).get("log")
    info = read_run_info(log) if log else None
    return None if info is None else info.t_start_s


def _when(t_boot_s: float, app: dict[str, Any], t_start_s: float | None) -> str:
    """A SITL time told as seconds since the run's start when the clocks can be tied, else as is."""
    offset = _boot_offset_s(app)
    if offset is None or t_start_s is None:
        return f"at t={t_boot_s:.1f} s (autopilot boot time)"
    return f"{t_boot_s + offset - t_start_s:.1f} s after the run's start"


def _boot_offset_s(app: dict[str, Any]) -> float | None:
    """``t_companion - t_boot`` as the companion's report used it (from its landing gate's two times)."""
    gate, gate_boot = app.get("land_gate_s"), app.get("land_gate_boot_s")
    return None if gate is None or gate_boot is None else float(gate) - float(gate_boot)


def keep_truth_with_log(truth: dict[str, Any], app: dict[str, Any] | None) -> None:
    """The SITL's touchdowns into the companion's log directory, for replay (one touchdown)."""
    log = (app or {}).get("log")
    if not log or not Path(log).is_dir():
        return
    from companion.io.flight_log.sim_truth import write_sim_truth

    try:
        write_sim_truth(Path(log), truth.get("touchdowns", []), _boot_offset_s(app or {}))
    except OSError as err:
        _log.warning("could not keep the simulator truth with the log", extra={"log": log, "error": str(err)})


# -- the SITL child -------------------------------------------------------------------------------
async def _sitl_child(cfg: Config) -> dict[str, Any]:
    from sitl_sim.realtime import RealtimeSitl

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    async with RealtimeSitl(cfg) as sitl:
        await sitl.run(stop)
        return sitl_truth(sitl.world)


def sitl_truth(world: Any) -> dict[str, Any]:
    """The SITL world's truth as the SITL child writes it (``--truth-json``): time, touchdowns and the
    surface the drone rests on at the end (None: airborne)."""
    return {
        "t_s": world.t_s,
        "attached": None if world.attached is None else world.attached.value,
        "touchdowns": [
            {
                "t_s": td.t_s,
                "surface": td.surface.value,
                "outcome": td.outcome.value,
                "deck_tilt_rad": td.deck_tilt_rad,
                "rel_normal_speed_m_s": td.rel_normal_speed_m_s,
                "lateral_offset_m": td.lateral_offset_m,
            }
            for td in world.touchdowns
        ],
    }


def _child_main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m companion.launch.simulate")
    sub = parser.add_subparsers(dest="what", required=True)
    child = sub.add_parser("sitl-child")
    child.add_argument("--config", required=True)
    child.add_argument("--truth-json", required=True)
    args = parser.parse_args(argv)
    from companion.io.log_setup import configure_logging

    configure_logging("WARNING")
    doc = asyncio.run(_sitl_child(load_config(args.config)))
    Path(args.truth_json).write_text(json.dumps(doc))
    return 0


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
