"""`zerotilt sitl` as a process: prints its endpoints, answers a raw MAVLink peer, stops on SIGTERM."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time

import pytest
from pymavlink.dialects.v20 import common as m


@pytest.mark.timeout(60)
def test_sitl_process_answers_the_peer_whose_heartbeat_it_hears_and_stops_on_sigterm() -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "companion.cli",
            "sitl",
            "--bind-port",
            "0",
            "--frame-port",
            "0",
            "--gcs-port",
            "0",  # 18570 may be taken by another SITL on this machine
            "--seed",
            "4",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        match = re.match(r"MAVLink: udp ([\d.]+):(\d+)", line)
        assert match, f"unexpected first line {line!r}"
        endpoint = (match.group(1), int(match.group(2)))
        assert proc.stdout.readline().startswith("MAVLink ground station: udp 127.0.0.1:")
        assert proc.stdout.readline().startswith("frames: tcp 127.0.0.1:")
        peer = m.MAVLink(None, srcSystem=1, srcComponent=191)
        parser = m.MAVLink(None)
        hello = peer.heartbeat_encode(m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, 4)
        cmd = peer.command_long_encode(1, 1, m.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
        seen: set[str] = set()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(0.5)
            deadline = time.monotonic() + 20.0
            while not {"COMMAND_ACK", "AUTOPILOT_VERSION", "ATTITUDE"} <= seen:
                if time.monotonic() > deadline:
                    raise AssertionError(f"only {sorted(seen)} from the SITL process within 20 s")
                # the HEARTBEAT locks the endpoint to this socket; the command is then answered
                sock.sendto(bytes(hello.pack(peer)) + bytes(cmd.pack(peer)), endpoint)
                try:
                    data, _ = sock.recvfrom(65535)
                except TimeoutError:
                    continue
                seen.update(x.get_type() for x in parser.parse_buffer(data) or [])
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=15)
        assert proc.returncode == 0, out
        assert "stopped at t=" in out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
