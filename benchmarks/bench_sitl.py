"""`zerotilt bench sitl`: lockstep real-time factor per camera mode, and real-time telemetry rates.

Lockstep: the same scripted flight (hover 3 m over the moving pad, tracking it with 20 Hz velocity set
points from the truth, reading the camera output every set point) with the camera off (the baseline),
in pose-noise mode and with the rendered 2 MP camera at 30 Hz. Real-time: the SITL in wall-clock time
sending to a UDP receiver in the same process; each stream's received rate against its configured rate.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import socket
import time
from pathlib import Path
from typing import Any

from companion.config.loader import config_from_mapping, config_to_mapping
from companion.config.model import Config

__all__ = ["register"]

TARGET_POSE_RTF = 200.0
TARGET_IMAGE_RTF = 2.0
TARGET_RATE_ERR = 0.05


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser("sitl", help="SITL speed (lockstep) and telemetry-rate accuracy (real time)")
    p.add_argument("--json", help="write the figures to this JSON file")
    p.add_argument("--sim-s", type=float, default=120.0, help="simulated seconds per lockstep run (off/pose)")
    p.add_argument("--image-sim-s", type=float, default=10.0, help="simulated seconds of the rendered run")
    p.add_argument("--realtime-s", type=float, default=10.0, help="wall seconds of the real-time run")
    p.add_argument("--scenario", default="paper-gazebo")
    p.set_defaults(func=_run)


def _cfg(**sim: Any) -> Config:
    data = config_to_mapping(Config())
    data["sim"].update(sim)
    return config_from_mapping(data)


def lockstep_rtf(cfg: Config, camera_mode: str, sim_s: float) -> dict[str, float]:
    """Wall time of ``sim_s`` simulated seconds of the scripted flight; returns rtf and frame counts."""
    from companion.core.records import VelocitySetpoint
    from sitl_sim.autopilot import Px4Mode
    from sitl_sim.lockstep import LockstepSim

    sim = LockstepSim(cfg, camera_mode=camera_mode)
    sim.arm()
    sim.takeoff(alt_m=3.0)
    sim.run_for(4.0)  # climb (not timed)
    sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(0.0, 0.0, 0.0), yaw_rate_rad_s=0.0))
    sim.set_mode(Px4Mode.OFFBOARD)
    sim.camera_output()  # frames of the climb are not counted
    frames = 0
    t_end = sim.t_s + sim_s
    t0 = time.perf_counter()
    c0 = time.process_time()
    while sim.t_s < t_end - 1e-9:
        s = sim.uav_state()
        pad = sim.truth().pad
        vn = 0.8 * (pad.pos_ned_m[0] - s.pos_ned_m[0]) + pad.vel_ned_m_s[0]
        ve = 0.8 * (pad.pos_ned_m[1] - s.pos_ned_m[1]) + pad.vel_ned_m_s[1]
        vd = 0.8 * (pad.pos_ned_m[2] - 3.0 - s.pos_ned_m[2])
        sim.offer_setpoint(VelocitySetpoint(t_s=sim.t_s, vel_ned_m_s=(vn, ve, vd), yaw_rate_rad_s=0.0))
        sim.step(0.05)
        frames += len(sim.camera_output())
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {
        "sim_s": sim_s,
        "wall_s": wall,
        "cpu_s": cpu,
        "rtf": sim_s / cpu,
        "rtf_wall": sim_s / wall,
        "frames": frames,
        "frame_hz": frames / sim_s,
    }


async def _realtime_rates(cfg_base: Config, wall_s: float) -> dict[str, dict[str, float]]:
    from pymavlink.dialects.v20 import common as mavlink2

    from sitl_sim.mavlink_link import STREAM_MESSAGES
    from sitl_sim.realtime import RealtimeSitl

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = int(probe.getsockname()[1])
    data = config_to_mapping(cfg_base)
    data["sim"].update({"mavlink_bind_port": 0, "mavlink_remote_port": port, "frame_port": 0})
    cfg = config_from_mapping(data)
    stamps: dict[str, list[float]] = {}
    window = {"on": False}
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True

    class Rx(asyncio.DatagramProtocol):
        def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
            if not window["on"]:
                return
            now = loop.time()
            for msg in parser.parse_buffer(data) or []:
                stamps.setdefault(msg.get_type(), []).append(now)

    loop = asyncio.get_running_loop()
    rx_transport, _ = await loop.create_datagram_endpoint(Rx, local_addr=("127.0.0.1", port))
    stop = asyncio.Event()
    try:
        async with RealtimeSitl(cfg) as sitl:
            task = asyncio.create_task(sitl.run(stop))
            sink = None
            if sitl.world.camera is not None:  # a frame client, so the camera works as for a companion
                reader, writer = await asyncio.open_connection(*sitl.frame_address)
                sink = asyncio.create_task(_drain(reader))
            await asyncio.sleep(1.0)  # warm-up
            window["on"] = True
            t0 = loop.time()
            await asyncio.sleep(wall_s)
            window["on"] = False
            elapsed = loop.time() - t0
            stop.set()
            await task
            late = sitl.counters.late_steps
            frames_sent = sitl.counters.frames_sent
            if sink is not None:
                writer.close()
                sink.cancel()
    finally:
        rx_transport.close()
    out: dict[str, dict[str, float]] = {}
    for name, attr in STREAM_MESSAGES.values():
        rate = float(getattr(cfg.sim, attr))
        ts = stamps.get(name, [])
        # (n - 1) intervals over first-to-last arrival: no window-phase quantisation for slow streams
        got = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 2 and ts[-1] > ts[0] else 0.0
        out[name] = {
            "configured_hz": rate,
            "measured_hz": got,
            "error": (got - rate) / rate if rate else 0.0,
            "received": float(len(ts)),
        }
    out["_run"] = {"wall_s": elapsed, "late_steps": float(late), "frames_sent": float(frames_sent)}
    return out


async def _drain(reader: asyncio.StreamReader) -> None:
    while await reader.read(1 << 20):
        pass


def _run(args: argparse.Namespace) -> int:
    base = _cfg(scenario=args.scenario, wind_mean_m_s=7.0)
    results: dict[str, Any] = {"load_avg_1m": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    results["lockstep_off"] = lockstep_rtf(base, "off", args.sim_s)
    results["lockstep_pose"] = lockstep_rtf(base, "pose", args.sim_s)
    try:
        results["lockstep_image"] = lockstep_rtf(base, "image", args.image_sim_s)
    except ImportError as err:
        results["lockstep_image"] = {"error": str(err)}
    hover = {"start_alt_m": 3.0, "boat_pos_ned_m": [0.0, 0.0, 0.0]}  # over the pad: the camera sees it
    results["realtime"] = asyncio.run(_realtime_rates(_cfg(scenario=args.scenario, **hover), args.realtime_s))
    try:  # the same with the 2 MP renderer in the loop (hovering over the pad, so tags are drawn)
        image_cfg = _cfg(
            scenario=args.scenario, camera_mode="image", start_alt_m=3.0, boat_pos_ned_m=[0.0, 0.0, 0.0]
        )
        results["realtime_image"] = asyncio.run(_realtime_rates(image_cfg, args.realtime_s))
    except ImportError as err:
        results["realtime_image"] = {"error": str(err)}

    off, pose, img = results["lockstep_off"], results["lockstep_pose"], results["lockstep_image"]
    cam = base.camera
    print(
        f"zerotilt bench sitl  (load avg {results['load_avg_1m']:.2f} on {results['cpu_count']} cores; "
        "timings are noisy on a shared machine)"
    )
    print()
    print("RTF = simulated s / CPU s of this process (one core); wall-clock RTF beside it")
    print(
        f"{'lockstep run':<34}{'sim s':>7}{'CPU s':>8}{'RTF':>8}{'wall RTF':>10}{'frames/s':>10}"
        f"{'target':>9}  ok"
    )
    rows = [("camera off (baseline)", off, None), ("pose-noise camera", pose, TARGET_POSE_RTF)]
    if "rtf" in img:
        rows.append((f"rendered {cam.width_px}x{cam.height_px} camera", img, TARGET_IMAGE_RTF))
    for name, r, target in rows:
        ok = "" if target is None else ("yes" if r["rtf"] >= target else "NO")
        tgt = "" if target is None else f">={target:g}x"
        print(
            f"{name:<34}{r['sim_s']:>7.0f}{r['cpu_s']:>8.2f}{r['rtf']:>7.1f}x{r['rtf_wall']:>9.1f}x"
            f"{r['frame_hz']:>10.1f}{tgt:>9}  {ok}"
        )
    if "rtf" in pose:
        print(f"{'pose-camera RTF / baseline RTF':<34}{'':>15}{pose['rtf'] / off['rtf']:>7.2f}x")
    print()
    worst = 0.0
    for key, title in (("realtime", "pose-noise camera"), ("realtime_image", "rendered 2 MP camera")):
        rt = results[key]
        if "_run" not in rt:
            print(f"real time, {title}: not run ({rt.get('error')})")
            continue
        print(f"real time, {title}:")
        print(f"{'  stream':<22}{'configured Hz':>14}{'measured Hz':>13}{'error':>9}{'target':>9}  ok")
        for name, r in rt.items():
            if name.startswith("_"):
                continue
            worst = max(worst, abs(r["error"]))
            ok = "yes" if abs(r["error"]) <= TARGET_RATE_ERR else "NO"
            print(
                f"  {name:<20}{r['configured_hz']:>14.1f}{r['measured_hz']:>13.2f}"
                f"{r['error'] * 100:>8.1f}%{'5%':>9}  {ok}"
            )
        print(
            f"  (over {rt['_run']['wall_s']:.1f} s wall; {rt['_run']['frames_sent']:.0f} frames sent; "
            f"{rt['_run']['late_steps']:.0f} physics steps ran late and caught up)"
        )
    results["worst_rate_error"] = worst
    results["targets"] = {
        "pose_rtf_ok": pose["rtf"] >= TARGET_POSE_RTF,
        "image_rtf_ok": bool(img.get("rtf", 0.0) >= TARGET_IMAGE_RTF),
        "rates_ok": worst <= TARGET_RATE_ERR,
    }
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=float))
    return 0 if all(results["targets"].values()) and not math.isnan(worst) else 1
