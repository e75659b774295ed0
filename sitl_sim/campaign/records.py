"""One line of ``results.jsonl``: a landing's key, its outcome and its touchdown figures.

The record is built from the episode's ``LandingResult`` attributes (not from its JSON), so the
campaign's file format does not change when the episode's record grows. A landing whose worker raised
is recorded with ``outcome == "error"`` and the exception's text; its figures are None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from sitl_sim.campaign.errors import GridError, ResultsFileError
from sitl_sim.campaign.grid import LandingKey

__all__ = [
    "ERROR",
    "LANDING_OUTCOMES",
    "ON_PAD_OUTCOMES",
    "LandingRecord",
    "LandingResultLike",
]

LANDING_OUTCOMES: tuple[str, ...] = ("landed", "tipped", "slid", "bounced", "missed", "timeout", "aborted")
# touched the pad and stayed; "bounced" touched it and flew on (sitl_sim.contact.landing_outcome)
ON_PAD_OUTCOMES: frozenset[str] = frozenset({"landed", "tipped", "slid"})
ERROR = "error"  # the worker raised; not an outcome of the episode


class LandingResultLike(Protocol):
    """The attributes of ``sitl_sim.episode.LandingResult`` the campaign reads."""

    @property
    def outcome(self) -> str: ...
    @property
    def tilt_deg(self) -> float | None: ...
    @property
    def rel_vz_m_s(self) -> float | None: ...
    @property
    def offset_m(self) -> float | None: ...
    @property
    def gate_to_touchdown_s(self) -> float | None: ...
    @property
    def aborts(self) -> int: ...
    @property
    def wave_offs(self) -> int: ...
    @property
    def sim_time_s(self) -> float: ...
    @property
    def wall_time_s(self) -> float: ...
    @property
    def mpc_p99_ms(self) -> float | None: ...
    @property
    def detail(self) -> str: ...


def _finite_or_none(name: str, value: object) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number or None, got {value!r}")
    return float(value)


def _finite(name: str, value: object) -> float:
    number = _finite_or_none(name, value)
    if number is None:
        raise ValueError(f"{name} must be a finite number, got None")
    return number


@dataclass(frozen=True, kw_only=True)
class LandingRecord:
    """A finished landing (or a worker error) as stored in ``results.jsonl``.

    ``workers`` is the number of landings the pool ran at once when this one ran. ``run`` names the
    campaign invocation that flew it (its start, UTC) and ``run_wall_s`` is the wall time from that
    run's start until this record reached the parent: the summary's throughput is landings finished
    over the runs' wall time from these (records written before they existed have None).
    """

    key: LandingKey
    outcome: str
    tilt_deg: float | None
    rel_vz_m_s: float | None
    offset_m: float | None
    gate_to_touchdown_s: float | None
    aborts: int
    sim_time_s: float
    wall_time_s: float
    workers: int
    mpc_p99_ms: float | None = None
    detail: str = ""
    error: str | None = None
    run: str | None = None
    run_wall_s: float | None = None
    wave_offs: int = 0

    def __post_init__(self) -> None:
        if self.outcome not in (*LANDING_OUTCOMES, ERROR):
            raise ValueError(f"unknown outcome {self.outcome!r}; expected one of {LANDING_OUTCOMES}")
        if (self.outcome == ERROR) != (self.error is not None):
            raise ValueError(f"outcome {self.outcome!r} with error {self.error!r}: an error needs both")
        for name in ("tilt_deg", "rel_vz_m_s", "offset_m", "gate_to_touchdown_s", "mpc_p99_ms", "run_wall_s"):
            _finite_or_none(name, getattr(self, name))
        _finite("sim_time_s", self.sim_time_s)
        _finite("wall_time_s", self.wall_time_s)
        for name in ("aborts", "wave_offs"):
            count = getattr(self, name)
            if isinstance(count, bool) or not isinstance(count, int) or count < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {count!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {self.workers!r}")

    @property
    def is_error(self) -> bool:
        return self.outcome == ERROR

    @property
    def on_pad(self) -> bool:
        """The drone touched down on the pad (landed, tipped or slid, not missed or given up)."""
        return self.outcome in ON_PAD_OUTCOMES

    @classmethod
    def from_result(cls, key: LandingKey, result: LandingResultLike, *, workers: int) -> LandingRecord:
        """The record of an episode's result; raises ValueError if the result holds NaN or junk."""
        return cls(
            key=key,
            outcome=result.outcome,
            tilt_deg=_finite_or_none("tilt_deg", result.tilt_deg),
            rel_vz_m_s=_finite_or_none("rel_vz_m_s", result.rel_vz_m_s),
            offset_m=_finite_or_none("offset_m", result.offset_m),
            gate_to_touchdown_s=_finite_or_none("gate_to_touchdown_s", result.gate_to_touchdown_s),
            aborts=result.aborts,
            wave_offs=result.wave_offs,
            sim_time_s=_finite("sim_time_s", result.sim_time_s),
            wall_time_s=_finite("wall_time_s", result.wall_time_s),
            workers=workers,
            mpc_p99_ms=_finite_or_none("mpc_p99_ms", result.mpc_p99_ms),
            detail=str(result.detail),
        )

    @classmethod
    def from_error(cls, key: LandingKey, message: str, *, wall_time_s: float, workers: int) -> LandingRecord:
        return cls(
            key=key,
            outcome=ERROR,
            tilt_deg=None,
            rel_vz_m_s=None,
            offset_m=None,
            gate_to_touchdown_s=None,
            aborts=0,
            sim_time_s=0.0,
            wall_time_s=wall_time_s,
            workers=workers,
            error=message,
        )

    def to_json(self) -> dict[str, object]:
        return {
            "spec": self.key.to_json(),
            "outcome": self.outcome,
            "tilt_deg": self.tilt_deg,
            "rel_vz_m_s": self.rel_vz_m_s,
            "offset_m": self.offset_m,
            "gate_to_touchdown_s": self.gate_to_touchdown_s,
            "aborts": self.aborts,
            "wave_offs": self.wave_offs,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "workers": self.workers,
            "mpc_p99_ms": self.mpc_p99_ms,
            "detail": self.detail,
            "error": self.error,
            "run": self.run,
            "run_wall_s": self.run_wall_s,
        }

    @classmethod
    def from_json(cls, d: object) -> LandingRecord:
        """Inverse of :meth:`to_json`; raises :class:`ResultsFileError` for a malformed line."""
        if not isinstance(d, dict):
            raise ResultsFileError(f"a result must be a JSON object, got {d!r}")
        try:
            spec = d["spec"]
            if not isinstance(spec, dict):
                raise ResultsFileError(f"'spec' must be an object, got {spec!r}")
            error, detail, run = d.get("error"), d.get("detail", ""), d.get("run")
            return cls(
                key=LandingKey.from_json(spec),
                outcome=d["outcome"],
                tilt_deg=d["tilt_deg"],
                rel_vz_m_s=d["rel_vz_m_s"],
                offset_m=d["offset_m"],
                gate_to_touchdown_s=d["gate_to_touchdown_s"],
                aborts=d["aborts"],
                wave_offs=d.get("wave_offs", 0),
                sim_time_s=d["sim_time_s"],
                wall_time_s=d["wall_time_s"],
                workers=d["workers"],
                mpc_p99_ms=d.get("mpc_p99_ms"),
                detail=detail if isinstance(detail, str) else "",
                error=error if isinstance(error, str) else None,
                run=run if isinstance(run, str) else None,
                run_wall_s=d.get("run_wall_s"),
            )
        except KeyError as err:
            raise ResultsFileError(f"result lacks field {err.args[0]!r}: {d!r}") from err
        except (ValueError, GridError) as err:
            raise ResultsFileError(f"bad result {d!r}: {err}") from err
