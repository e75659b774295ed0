"""Building flight-log records from the core's own outputs (so the app logs them in one line)."""

from __future__ import annotations

import math

from companion.core.waves import IdentifiedModes, WaveHealth
from companion.io.flight_log.records import HealthReport, Identification, ModeEstimate

__all__ = ["identification_record", "wave_health_record"]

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


def wave_health_record(h: WaveHealth) -> HealthReport:
    """The estimator's health as a ``/diagnostics`` entry named ``waves``: ok when confident, warn
    when ready but not confident, stale when its last observation is stale, error when not ready."""
    if h.confident:
        level = "ok"
    elif not h.ready:
        level = "error"
    elif "stale" in h.reason:
        level = "stale"
    else:
        level = "warn"

    def fmt(x: float) -> str:
        return f"{x:.5g}" if math.isfinite(x) else "inf"

    values = (
        ("method", h.method),
        ("skill_0p5_rad", fmt(h.skill_0p5_rad)),
        ("skill_1p0_rad", fmt(h.skill_1p0_rad)),
        ("fft_accuracy_hz", fmt(h.fft_accuracy_hz)),
        ("n_modes", ",".join(str(n) for n in h.n_modes)),
        ("last_obs_age_s", fmt(h.last_obs_age_s)),
        ("n_observations", str(h.n_observations)),
        ("n_identifications", str(h.n_identifications)),
        ("rejected", str(h.rejected.total)),
    )
    return HealthReport(t_s=h.t_s, name="waves", level=level, message=h.reason, values=values)
