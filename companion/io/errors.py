"""Errors of the MAVLink link, its transports and the setpoint stream.

``LinkError`` is the base. Low-level causes (``OSError``, ``termios.error``) are chained with
``raise ... from``; messages carry the offending value.
"""

from __future__ import annotations

__all__ = [
    "CommandError",
    "CommandRejectedError",
    "CommandTimeoutError",
    "LinkClosedError",
    "LinkError",
    "LinkUrlError",
    "SigningKeyError",
    "TransportError",
]


class LinkError(Exception):
    """Base of every MAVLink-link error."""


class LinkUrlError(LinkError):
    """A link URL that is not ``udpin:HOST:PORT``, ``udpout:HOST:PORT`` or ``serial:DEVICE:BAUD``."""


class SigningKeyError(LinkError):
    """A signing secret that is not 64 hex digits."""


class TransportError(LinkError):
    """The operating system refused to open, configure, read or write the transport."""


class LinkClosedError(LinkError):
    """The link was used after it was closed, or before it was started."""


class CommandError(LinkError):
    """A COMMAND_LONG did not succeed. ``command`` is the MAV_CMD id; ``result`` the MAV_RESULT or None."""

    def __init__(self, message: str, *, command: int, result: int | None) -> None:
        super().__init__(message)
        self.command = command
        self.result = result


class CommandTimeoutError(CommandError):
    """No final COMMAND_ACK arrived within the timeout and the retries."""


class CommandRejectedError(CommandError):
    """The autopilot answered with a MAV_RESULT other than ACCEPTED."""
