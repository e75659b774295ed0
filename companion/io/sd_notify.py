"""systemd's notify protocol (``Type=notify``): READY=1, WATCHDOG=1, STATUS=..., STOPPING=1.

A datagram to the AF_UNIX socket named by ``$NOTIFY_SOCKET`` (a leading ``@`` is the abstract
namespace). Without the variable (not under systemd) every call is a no-op. The watchdog period
is half of ``$WATCHDOG_USEC``, as sd_watchdog_enabled(3) advises.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Mapping

__all__ = ["SdNotifier"]

_log = logging.getLogger(__name__)


class SdNotifier:
    """Sends notify messages; errors are logged once and never raised (a monitor must not crash us)."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        path = env.get("NOTIFY_SOCKET", "")
        self._address = ("\0" + path[1:]) if path.startswith("@") else path
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        watchdog_for_us = not pid or pid == str(os.getpid())
        self.watchdog_period_s: float | None = (
            int(usec) / 2e6 if usec.isdigit() and int(usec) > 0 and watchdog_for_us else None
        )
        self._warned = False

    @property
    def enabled(self) -> bool:
        return bool(self._address)

    def notify(self, *lines: str) -> None:
        if not self._address:
            return
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
                sock.sendto("\n".join(lines).encode(), self._address)
        except OSError as err:
            if not self._warned:
                _log.warning("sd_notify failed", extra={"socket": self._address, "error": str(err)})
                self._warned = True

    def ready(self, status: str = "") -> None:
        self.notify("READY=1", *((f"STATUS={status}",) if status else ()))

    def watchdog(self) -> None:
        self.notify("WATCHDOG=1")

    def status(self, text: str) -> None:
        self.notify(f"STATUS={text}")

    def stopping(self) -> None:
        self.notify("STOPPING=1")
