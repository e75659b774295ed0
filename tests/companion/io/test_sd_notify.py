"""systemd notify protocol and the shipped unit file."""

from __future__ import annotations

import configparser
import socket
from pathlib import Path

from companion.io.sd_notify import SdNotifier

UNIT = Path(__file__).resolve().parents[3] / "configs" / "zerotilt.service"


def test_ready_watchdog_and_status_reach_the_notify_socket(tmp_path: Path) -> None:
    path = tmp_path / "notify"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as server:
        server.bind(str(path))
        n = SdNotifier({"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "5000000"})
        assert n.enabled
        assert n.watchdog_period_s == 2.5
        n.ready("link up")
        n.watchdog()
        n.stopping()
        got = [server.recv(1024).decode() for _ in range(3)]
    assert got == ["READY=1\nSTATUS=link up", "WATCHDOG=1", "STOPPING=1"]


def test_without_systemd_every_call_is_a_no_op() -> None:
    n = SdNotifier({})
    assert not n.enabled
    assert n.watchdog_period_s is None
    n.ready()  # no socket, no error


def test_a_dead_notify_socket_does_not_raise(tmp_path: Path) -> None:
    SdNotifier({"NOTIFY_SOCKET": str(tmp_path / "nobody")}).ready()


def test_unit_is_notify_with_watchdog_restart_and_a_dedicated_user() -> None:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.optionxform = str  # type: ignore[assignment,method-assign]
    unit.read_string(UNIT.read_text())
    service = unit["Service"]
    assert service["Type"] == "notify"
    assert service["Restart"] == "always"  # also after a clean exit (a lost link ends the app)
    assert unit["Unit"]["StartLimitIntervalSec"] == "0"  # never left stopped by the rate limit
    assert "BindsTo" not in unit["Unit"]  # a USB glitch must not stop it for good
    assert "ttyACM0" not in UNIT.read_text()  # the link is named by /dev/serial/by-id in the config
    assert int(service["WatchdogSec"]) > 0
    assert service["User"] == "zerotilt"
    assert "dialout" in service["SupplementaryGroups"]
    assert " run --config " in service["ExecStart"]
    assert unit["Install"]["WantedBy"] == "multi-user.target"
