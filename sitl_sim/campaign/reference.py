"""Bit-exact behaviour reference: a fixed small set of lockstep landings and a digest of each.

Each case flies :func:`sitl_sim.episode.run_landing` with the schema's default config and records its
outcome, the touchdown figures and the tick count, plus a SHA-256 over every control tick's set point
and telemetry sample (the IEEE-754 bits of each float, in order). Two runs of the same code give the
same record; a change anywhere in the core, the estimator, the controller or the simulator that moves
any set point by one ulp changes the digest. ``tests/sitl_sim/test_reference_landings.py`` compares
the cases to the stored file; a deliberate behaviour change regenerates it with::

    python -m sitl_sim.campaign.reference --write

The cases mix full landings and landings cut at a simulated-time limit (a cut landing ends as
``timeout`` and still digests every tick flown), so the set stays a few seconds of CPU.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.config.loader import load_config
from companion.core.pipeline import TickOutput
from companion.core.records import UavState, VelocitySetpoint
from sitl_sim.episode import LandingSpec, run_landing
from sitl_sim.lockstep import LockstepSim

__all__ = [
    "CASES",
    "REFERENCE_PATH",
    "REGENERATE_COMMAND",
    "ReferenceCase",
    "compare",
    "fly_case",
    "fly_cases",
    "main",
]

REFERENCE_PATH = Path(__file__).resolve().parents[2] / "tests/sitl_sim/data/reference_landings.json"
REGENERATE_COMMAND = "python -m sitl_sim.campaign.reference --write"
_NONE = struct.pack("<Q", 0x7FF8_DEAD_BEEF_0000)  # a NaN payload no finite field can produce


@dataclass(frozen=True, kw_only=True)
class ReferenceCase:
    """One landing of the reference: its spec and the simulated-time limit it is cut at."""

    spec: LandingSpec
    max_sim_s: float

    @property
    def name(self) -> str:
        s = self.spec
        return f"{s.fidelity}/{s.method}/{s.scenario}/wind{s.wind_m_s:g}/seed{s.seed}/{self.max_sim_s:g}s"


def _case(fidelity: str, method: str, seed: int, max_sim_s: float, scenario: str = "harsh") -> ReferenceCase:
    spec = LandingSpec(scenario=scenario, wind_m_s=7.0, method=method, fidelity=fidelity, seed=seed)
    return ReferenceCase(spec=spec, max_sim_s=max_sim_s)


CASES: tuple[ReferenceCase, ...] = (
    _case("numeric", "mpc-ne", 1, 240.0),  # full landing, ~10 s simulated
    _case("numeric", "mpc-ne", 0, 240.0, scenario="paper-gazebo"),
    _case("numeric", "standard", 0, 10.0),  # cut 5 s into its descent
    _case("numeric", "shrinking-horizon", 3, 8.0),
    _case("numeric", "oracle", 4, 6.0),
    _case("fast", "mpc-ne", 1, 240.0),  # full landing through fusion and the deck estimator
    _case("fast", "standard", 5, 20.0),  # aligning and gathering, two identifications
)


def _floats(values: Sequence[float | None]) -> bytes:
    return b"".join(_NONE if v is None else struct.pack("<d", v) for v in values)


def _tick_bytes(t_s: float, sp: VelocitySetpoint | None, uav: UavState) -> bytes:
    head = _floats([t_s])
    if sp is None:
        setpoint = _NONE
    else:
        setpoint = _floats([sp.t_s, *sp.vel_ned_m_s, sp.yaw_rate_rad_s, 1.0 if sp.hold else 0.0])
    state = _floats(
        [
            uav.t_s,
            *uav.pos_ned_m,
            *uav.vel_ned_m_s,
            uav.roll_rad,
            uav.pitch_rad,
            uav.yaw_rad,
            uav.yaw_rate_rad_s,
            *uav.acc_ned_m_s2,
        ]
    )
    return head + setpoint + state


def _hex(v: float | None) -> str | None:
    return None if v is None else float(v).hex()


def fly_case(case: ReferenceCase) -> dict[str, Any]:
    """Fly one case; its record: outcome, figures as exact hex floats, tick counts and the digest."""
    digest = hashlib.sha256()
    ticks = [0, 0]  # control ticks, ticks with a set point

    def trace(sim: LockstepSim, out: TickOutput, uav: UavState) -> None:
        ticks[0] += 1
        ticks[1] += out.setpoint is not None
        digest.update(_tick_bytes(sim.t_s, out.setpoint, uav))

    result = run_landing(case.spec, load_config(None), max_sim_s=case.max_sim_s, probe=trace)
    return {
        "case": case.name,
        "outcome": result.outcome,
        "tilt_deg": _hex(result.tilt_deg),
        "rel_vz_m_s": _hex(result.rel_vz_m_s),
        "offset_m": _hex(result.offset_m),
        "gate_to_touchdown_s": _hex(result.gate_to_touchdown_s),
        "aborts": result.aborts,
        "wave_offs": result.wave_offs,
        "sim_time_s": _hex(result.sim_time_s),
        "ticks": ticks[0],
        "setpoints": ticks[1],
        "digest": digest.hexdigest(),
    }


def fly_cases(cases: Sequence[ReferenceCase] = CASES) -> list[dict[str, Any]]:
    return [fly_case(c) for c in cases]


def _readable(record: dict[str, Any]) -> str:
    parts = [record["outcome"]]
    for key in ("tilt_deg", "rel_vz_m_s", "gate_to_touchdown_s", "sim_time_s"):
        v = record.get(key)
        if isinstance(v, str):
            parts.append(f"{key}={float.fromhex(v):.6g}")
    parts.append(f"ticks={record.get('ticks')}")
    return " ".join(parts)


def compare(expected: Sequence[dict[str, Any]], actual: Sequence[dict[str, Any]]) -> list[str]:
    """Differences between two reference lists, one line per differing case (empty = identical)."""
    problems: list[str] = []
    want = {r["case"]: r for r in expected}
    got = {r["case"]: r for r in actual}
    for name in sorted(set(want) | set(got)):
        if name not in want or name not in got:
            problems.append(f"{name}: {'not in the reference' if name not in want else 'not flown'}")
            continue
        fields = sorted(k for k in set(want[name]) | set(got[name]) if want[name].get(k) != got[name].get(k))
        if fields:
            problems.append(
                f"{name}: {', '.join(fields)} differ; reference {_readable(want[name])}; "
                f"now {_readable(got[name])}"
            )
    return problems


def load_reference(path: Path = REFERENCE_PATH) -> list[dict[str, Any]]:
    doc = json.loads(path.read_text(encoding="utf-8"))
    records: list[dict[str, Any]] = doc["landings"]
    return records


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sitl_sim.campaign.reference",
        description="Fly the reference landings; compare them to the stored reference, or --write it.",
    )
    parser.add_argument("--write", action="store_true", help="overwrite the stored reference")
    parser.add_argument("--path", type=Path, default=REFERENCE_PATH, help="reference file")
    args = parser.parse_args(argv)
    records = fly_cases()
    if args.write:
        doc = {
            "about": "Bit-exact lockstep landing reference; regenerate with: " + REGENERATE_COMMAND,
            "landings": records,
        }
        args.path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        lines = [f"{r['case']}: {_readable(r)}" for r in records] + [f"wrote {args.path}"]
        sys.stdout.write("\n".join(lines) + "\n")
        return 0
    problems = compare(load_reference(args.path), records)
    verdict = "identical to the reference" if not problems else f"{len(problems)} case(s) differ"
    sys.stdout.write("\n".join([*problems, verdict]) + "\n")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
