"""The campaign folder's files: ``results.jsonl`` (one landing a line, appended as landings finish)
and ``campaign.json`` (the configuration's fingerprint, so a resume cannot mix configurations).

``results.jsonl`` is append-only. A campaign killed mid-write leaves at most one torn last line (no
newline): readers skip it and the next writer cuts it off before appending, so that landing is simply
run again. A line is superseded by a later line with the same key (a retried error).
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import IO

from companion import __version__
from companion.config.loader import config_to_mapping
from companion.config.model import Config
from sitl_sim.campaign.errors import ResultsFileError
from sitl_sim.campaign.grid import LandingKey
from sitl_sim.campaign.records import LandingRecord

__all__ = [
    "MANIFEST_NAME",
    "RESULTS_NAME",
    "ResultsWriter",
    "check_manifest",
    "config_fingerprint",
    "last_command",
    "latest_by_key",
    "note_run",
    "read_manifest",
    "read_results",
]

RESULTS_NAME = "results.jsonl"
MANIFEST_NAME = "campaign.json"

_log = logging.getLogger(__name__)


def read_results(path: Path) -> list[LandingRecord]:
    """Every complete line of ``path`` in file order (empty if the file does not exist).

    Raises :class:`ResultsFileError` naming the line for a corrupt complete line; a torn last line
    (no final newline) is skipped with a warning.
    """
    if not path.exists():
        return []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ResultsFileError(f"cannot read {path}: {err}") from err
    lines = text.split("\n")
    torn = lines.pop()  # "" when the file ends with a newline
    if torn:
        _log.warning("skipping torn last line", extra={"path": str(path), "chars": len(torn)})
    records: list[LandingRecord] = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            records.append(LandingRecord.from_json(json.loads(line)))
        except (json.JSONDecodeError, ResultsFileError) as err:
            raise ResultsFileError(f"{path}:{number}: {err}") from err
    return records


def latest_by_key(records: Iterable[LandingRecord]) -> dict[LandingKey, LandingRecord]:
    """The last record of each landing (a retried landing supersedes its earlier error)."""
    return {record.key: record for record in records}


class ResultsWriter:
    """Appends records to ``results.jsonl``, one flushed line per landing."""

    def __init__(self, path: Path) -> None:
        self._path = path
        self._file: IO[str] | None = None

    def __enter__(self) -> ResultsWriter:
        try:
            self._path.parent.mkdir(parents=True, exist_ok=True)
            self._cut_torn_tail()
            self._file = self._path.open("a", encoding="utf-8")
        except OSError as err:
            raise ResultsFileError(f"cannot open {self._path} for appending: {err}") from err
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _cut_torn_tail(self) -> None:
        if not self._path.exists():
            return
        with self._path.open("rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                keep = data.rfind(b"\n") + 1
                _log.warning("cutting torn last line", extra={"path": str(self._path), "at": keep})
                f.truncate(keep)

    def append(self, record: LandingRecord) -> None:
        if self._file is None:
            raise ResultsFileError(f"{self._path} is not open; use ResultsWriter as a context manager")
        line = json.dumps(record.to_json(), allow_nan=False, separators=(",", ":"))
        try:
            self._file.write(line + "\n")
            self._file.flush()
        except OSError as err:
            raise ResultsFileError(f"cannot append to {self._path}: {err}") from err


def config_fingerprint(cfg: Config) -> str:
    """SHA-256 of the configuration's canonical JSON: equal configs, equal fingerprints."""
    canonical = json.dumps(config_to_mapping(cfg), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def check_manifest(out_dir: Path, cfg: Config) -> None:
    """Write ``campaign.json`` for a new folder; refuse to resume a folder made with another config."""
    path = out_dir / MANIFEST_NAME
    fingerprint = config_fingerprint(cfg)
    if path.exists():
        found = read_manifest(out_dir).get("config_sha256")
        if found != fingerprint:
            raise ResultsFileError(
                f"{out_dir} holds landings flown with another configuration (config_sha256 {found!r}, "
                f"this run {fingerprint!r}); use a new --out folder or the same --config"
            )
        return
    manifest = {
        "config_sha256": fingerprint,
        "zerotilt_version": __version__,
        "config": config_to_mapping(cfg),
    }
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n", encoding="utf-8")
    except OSError as err:
        raise ResultsFileError(f"cannot write {path}: {err}") from err


def read_manifest(out_dir: Path) -> dict[str, object]:
    """``campaign.json`` of ``out_dir`` as a mapping; :class:`ResultsFileError` if unreadable."""
    path = out_dir / MANIFEST_NAME
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ResultsFileError(f"cannot read {path}: {err}") from err
    if not isinstance(manifest, dict):
        raise ResultsFileError(f"{path} is not a JSON object")
    return manifest


def note_run(out_dir: Path, *, command: str | None, backend: str, started_utc: str, to_fly: int) -> None:
    """Append this invocation to ``campaign.json``'s ``runs`` (after :func:`check_manifest`)."""
    manifest = read_manifest(out_dir)
    runs = manifest.get("runs")
    runs = runs if isinstance(runs, list) else []
    runs.append({"command": command, "backend": backend, "started_utc": started_utc, "to_fly": to_fly})
    manifest["runs"] = runs
    path = out_dir / MANIFEST_NAME
    try:
        path.write_text(json.dumps(manifest, indent=2, sort_keys=True, default=str) + "\n", encoding="utf-8")
    except OSError as err:
        raise ResultsFileError(f"cannot write {path}: {err}") from err


def last_command(out_dir: Path) -> str | None:
    """The command line of the latest run noted in ``campaign.json`` (None if none was)."""
    if not (out_dir / MANIFEST_NAME).exists():
        return None
    runs = read_manifest(out_dir).get("runs")
    commands = [r.get("command") for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []
    named = [c for c in commands if isinstance(c, str)]
    return named[-1] if named else None
