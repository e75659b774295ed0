"""Merge campaign folders flown as shards (on several hosts, or in several sessions) into one.

Every folder must hold landings of the same configuration (``campaign.json``'s ``config_sha256``) and
the same zerotilt version: a landing is a pure function of its key, the config and the code, so only
then are the shards one sample. The merged ``results.jsonl`` keeps each landing once: the latest
record of each key per folder, and between folders the one that is not a worker error. Two folders
that both flew a landing must agree on it to the last bit (outcome and every figure, wall time
aside); if they do not, the shards were made by different code and the merge is refused. The merged
folder's ``campaign.json`` notes the sources; its summary and plots are recomputed from the merged
records.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from sitl_sim.campaign.errors import ResultsFileError
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LandingRecord
from sitl_sim.campaign.results import (
    MANIFEST_NAME,
    RESULTS_NAME,
    ResultsWriter,
    latest_by_key,
    read_manifest,
    read_results,
)

__all__ = ["merge_campaigns"]

_MACHINE_FIELDS = ("wall_time_s", "workers", "mpc_p99_ms", "run", "run_wall_s")


def _flight(record: LandingRecord) -> dict[str, object]:
    """What a landing's record says about the flight itself (not about the machine that flew it)."""
    doc = record.to_json()
    for name in _MACHINE_FIELDS:
        doc.pop(name, None)
    return doc


def _pick(key: LandingKey, a: LandingRecord, b: LandingRecord, where: tuple[Path, Path]) -> LandingRecord:
    if a.is_error:
        return b
    if b.is_error:
        return a
    if _flight(a) != _flight(b):
        raise ResultsFileError(
            f"{where[0]} and {where[1]} disagree on landing {key.to_json()}: "
            f"{a.outcome} tilt {a.tilt_deg!r} against {b.outcome} tilt {b.tilt_deg!r} "
            "(flown by different code or config?); not merged"
        )
    return a


def _runs(manifest: dict[str, object]) -> list[dict[str, object]]:
    runs = manifest.get("runs")
    return [r for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []


def _check_manifests(sources: Sequence[Path]) -> list[dict[str, object]]:
    """Each source's ``campaign.json``, once all agree on the config and the version."""
    manifests = []
    for src in sources:
        if not (src / MANIFEST_NAME).exists():
            raise ResultsFileError(f"{src} is not a campaign folder (no {MANIFEST_NAME})")
        manifests.append(read_manifest(src))
    first = manifests[0]
    for src, manifest in zip(sources[1:], manifests[1:], strict=True):
        for field in ("config_sha256", "zerotilt_version"):
            if manifest.get(field) != first.get(field):
                raise ResultsFileError(
                    f"{src} was flown with {field} {manifest.get(field)!r}, {sources[0]} with "
                    f"{first.get(field)!r}: shards of one campaign need the same config and version"
                )
    return manifests


def merge_campaigns(sources: Sequence[Path], out_dir: Path) -> int:
    """Merge ``sources`` into the new folder ``out_dir``; returns the number of landings in it.

    Raises :class:`ResultsFileError` for fewer than two sources, a missing or unreadable folder, a
    configuration or version mismatch, disagreeing shards, or an ``out_dir`` that already holds
    results.
    """
    if len(sources) < 2:
        raise ResultsFileError(f"--merge needs at least two campaign folders, got {len(sources)}")
    if (out_dir / RESULTS_NAME).exists() or (out_dir / MANIFEST_NAME).exists():
        raise ResultsFileError(f"{out_dir} already holds a campaign; merge into a new folder")
    manifests = _check_manifests(sources)
    first = manifests[0]
    merged: dict[LandingKey, LandingRecord] = {}
    origin: dict[LandingKey, Path] = {}
    for src in sources:
        for key, record in latest_by_key(read_results(src / RESULTS_NAME)).items():
            if key in merged:
                merged[key] = _pick(key, merged[key], record, (origin[key], src))
            else:
                merged[key], origin[key] = record, src
    manifest = {
        "config_sha256": first.get("config_sha256"),
        "zerotilt_version": first.get("zerotilt_version"),
        "config": first.get("config"),
        "merged_from": [str(s) for s in sources],
        "runs": [run for m in manifests for run in _runs(m)],
    }
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / MANIFEST_NAME).write_text(
            json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n", encoding="utf-8"
        )
    except OSError as err:
        raise ResultsFileError(f"cannot write {out_dir / MANIFEST_NAME}: {err}") from err
    with ResultsWriter(out_dir / RESULTS_NAME) as writer:
        for key in sorted(merged):
            writer.append(merged[key])
    return len(merged)
