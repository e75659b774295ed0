"""Building flight-log records from the core's own outputs (so the app logs them in one line)."""

from __future__ import annotations

import math

from companion.core.waves import IdentifiedModes
from companion.io.flight_log.records import Identification, ModeEstimate

__all__ = ["identification_record"]

_AXIS_NAMES = ("roll", "pitch", "heave")


def identification_record(
    t_s: float, modes: IdentifiedModes, *, t_started_s: float, n_observations: int | None
) -> Identification:
    """The :class:`Identification` record of ``modes`` applied at ``t_s`` (begun at ``t_started_s``,
    applied to a state with ``n_observations`` accepted observations). ``accuracy`` is the
    identification's FFT accuracy in Hz (0 when not finite)."""
    listed = tuple(
        ModeEstimate(axis=name, frequency_hz=float(f), amplitude=float(a), phase_rad=float(p))
        for name, ax in zip(_AXIS_NAMES, modes.axes, strict=True)
        for f, a, p in zip(ax.freq_hz, ax.amplitude, ax.phase_rad, strict=True)
    )
    acc = float(modes.fft_accuracy_hz)
    return Identification(
        t_s=t_s,
        method=modes.method,
        modes=listed,
        accuracy=acc if math.isfinite(acc) else 0.0,
        t_started_s=t_started_s,
        n_observations=n_observations,
    )
