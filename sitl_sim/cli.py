"""`zerotilt sitl`: the real-time SITL alone, until SIGINT/SIGTERM."""

from __future__ import annotations

import argparse
import asyncio
import signal

from companion.config.errors import ConfigError
from companion.config.loader import config_from_mapping, config_to_mapping, load_config
from companion.config.model import Config
from companion.io.errors import SigningKeyError
from companion.io.mavlink import read_key_file

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "sitl",
        help="run the PX4-like SITL in real time (MAVLink over UDP, camera frames over TCP)",
        description="Starts the simulated autopilot, drone, boat and camera in wall-clock time and "
        "runs until SIGINT/SIGTERM. Any MAVLink client can fly it.",
    )
    p.add_argument("--config", help="TOML config (default: schema defaults)")
    p.add_argument(
        "--scenario",
        help="deck-motion scenario (calm, paper-gazebo, harsh, irregular, rough, swell, trace:FILE)",
    )
    p.add_argument("--wind", type=float, help="mean wind speed, m/s")
    p.add_argument("--seed", type=int, help="seed of every random process")
    p.add_argument("--camera", choices=("pose", "image", "off"), help="camera mode")
    p.add_argument("--bind-port", type=int, help="UDP port the autopilot listens on (default 14580)")
    p.add_argument(
        "--remote", help="HOST:PORT the autopilot sends to until it hears a peer (default 127.0.0.1:14540)"
    )
    p.add_argument("--frame-port", type=int, help="TCP port of the frame socket (default 5601)")
    p.add_argument(
        "--gcs-port", type=int, help="UDP port of the ground-station instance (default 18570, 0 = any free)"
    )
    p.add_argument("--no-gcs", action="store_true", help="serve no ground-station instance")
    p.add_argument("--signing-key-file", help="sign with this key file (PX4's SD-card layout)")
    p.add_argument("--start-alt", type=float, help="start hovering at this height (0 = landed at home)")
    p.add_argument("--duration", type=float, help="stop after this many seconds (default: until a signal)")
    p.set_defaults(func=_run)


def sitl_config(args: argparse.Namespace) -> Config:
    """The config file with the command line's overrides, validated by the one loader."""
    cfg = load_config(args.config) if args.config else Config()
    data = config_to_mapping(cfg)
    sim = data["sim"]
    overrides = {
        "scenario": args.scenario,
        "wind_mean_m_s": args.wind,
        "seed": args.seed,
        "camera_mode": args.camera,
        "mavlink_bind_port": args.bind_port,
        "frame_port": args.frame_port,
        "start_alt_m": args.start_alt,
        "mavlink_gcs_bind_port": args.gcs_port,
        "mavlink_gcs_enabled": False if args.no_gcs else None,
    }
    sim.update({k: v for k, v in overrides.items() if v is not None})
    if args.signing_key_file:
        sim["mavlink_signing_key_hex"] = read_key_file(args.signing_key_file).secret.hex()
    if args.remote:
        host, _, port = args.remote.rpartition(":")
        sim["mavlink_remote_host"] = host or "127.0.0.1"
        sim["mavlink_remote_port"] = int(port)
    return config_from_mapping(data, source="zerotilt sitl")


def _run(args: argparse.Namespace) -> int:
    try:
        cfg = sitl_config(args)
    except (ConfigError, SigningKeyError, ValueError) as err:
        print(f"zerotilt sitl: {err}")
        return 2
    return asyncio.run(_serve(cfg, args.duration))


async def _serve(cfg: Config, duration_s: float | None) -> int:
    from sitl_sim.realtime import RealtimeSitl

    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    if duration_s is not None:
        loop.call_later(duration_s, stop.set)
    async with RealtimeSitl(cfg) as sitl:
        for instance, label in ((sitl.onboard, "MAVLink"), (sitl.gcs, "MAVLink ground station")):
            if instance is None:
                continue
            (host, port), (rhost, rport) = instance.address, instance.remote
            print(f"{label}: udp {host}:{port} (announcing to {rhost}:{rport}; locks to the first HEARTBEAT)")
        if sitl.world.camera is not None:
            fh, fp = sitl.frame_address
            print(f"frames: tcp {fh}:{fp} ({sitl.world.camera.mode} mode)")
        print(
            f"scenario {cfg.sim.scenario}, wind {cfg.sim.wind_mean_m_s:.1f} m/s, seed {cfg.sim.seed}",
            flush=True,
        )
        await sitl.run(stop)
        c = sitl.link.counters
        strays = sum(i.transport.stats.strays for i in sitl.instances)
        print(
            f"stopped at t={sitl.world.t_s:.1f} s: rx {c.rx_messages} msgs ({c.rx_bad_packets} bad, "
            f"{c.rx_bad_signature} bad signature, {strays} stray datagrams), "
            f"tx {c.tx_messages} msgs, {sitl.counters.frames_sent} frames"
        )
    return 0
