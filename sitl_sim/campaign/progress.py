"""The progress line: landings done of total, rate, and an ETA from this run's own pace."""

from __future__ import annotations

from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress", "format_progress"]

_BAR_WIDTH = 24


def _clock_text(seconds: float) -> str:
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours:d}:{minutes:02d}:{secs:02d}"


def format_progress(
    *, done: int, total: int, skipped: int, errors: int, elapsed_s: float, workers: int | None = None
) -> str:
    """``[#####.....] 37/400 (+12 resumed)  9.3/min  ETA 0:39:02  4 workers  1 error``.

    ``done`` counts landings finished in this run; ``skipped`` the ones resumed from results.jsonl
    (they are part of ``total`` but not of the rate). The ETA is unknown ("--:--:--") until one
    landing has finished. ``workers``: how many landings the backend runs at once now (on a cluster
    it falls when a worker is lost and rises when one joins); left out when None.
    """
    finished = skipped + done
    fraction = finished / total if total else 1.0
    filled = round(_BAR_WIDTH * fraction)
    bar = "#" * filled + "." * (_BAR_WIDTH - filled)
    parts = [f"[{bar}] {finished}/{total}"]
    if skipped:
        parts[0] += f" (+{skipped} resumed)" if not done else f" ({skipped} resumed)"
    if done and elapsed_s > 0:
        per_min = 60.0 * done / elapsed_s
        eta_s = (total - finished) * elapsed_s / done
        parts += [f"{per_min:.1f}/min", f"ETA {_clock_text(eta_s)}"]
    else:
        parts += ["-/min", "ETA --:--:--"]
    if workers is not None:
        parts.append(f"{workers} worker{'s' if workers != 1 else ''}")
    if errors:
        parts.append(f"{errors} error{'s' if errors != 1 else ''}")
    return "  ".join(parts)


class Progress:
    """Writes :func:`format_progress` to ``stream``: rewritten in place on a terminal, otherwise a
    line every ``total / 20`` landings or when a landing ends ``quiet_s`` after the last line (logs
    stay short, slow campaigns still show their pace)."""

    def __init__(
        self,
        *,
        total: int,
        skipped: int,
        stream: TextIO,
        clock: Callable[[], float],
        interactive: bool,
        quiet_s: float = 60.0,
        workers: Callable[[], int] | None = None,
    ) -> None:
        self._total = total
        self._skipped = skipped
        self._stream = stream
        self._clock = clock
        self._interactive = interactive
        self._t0_s = clock()
        self._done = 0
        self._errors = 0
        self._every = max(1, (total - skipped) // 20)
        self._quiet_s = quiet_s
        self._last_write_s = self._t0_s
        self._workers = workers

    def update(self, *, error: bool) -> None:
        self._done += 1
        self._errors += int(error)
        last = self._skipped + self._done >= self._total
        quiet = self._clock() - self._last_write_s >= self._quiet_s
        if self._interactive or last or quiet or self._done % self._every == 0:
            self._write()

    def start(self) -> None:
        self._write()

    def _write(self) -> None:
        self._last_write_s = self._clock()
        text = format_progress(
            done=self._done,
            total=self._total,
            skipped=self._skipped,
            errors=self._errors,
            elapsed_s=self._clock() - self._t0_s,
            workers=None if self._workers is None else self._workers(),
        )
        end = "" if self._interactive else "\n"
        prefix = "\r\x1b[K" if self._interactive else ""
        self._stream.write(prefix + text + end)
        self._stream.flush()

    def finish(self) -> None:
        if self._interactive:
            self._stream.write("\n")
            self._stream.flush()
