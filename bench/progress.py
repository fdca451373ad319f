"""Feedback on long loops: a tqdm bar on a terminal, periodic one-line progress in a log.

Under nohup, Slurm or CI stderr is not a terminal, and a bar would either be hidden or fill
the log with carriage returns. There a loop instead writes one line every
``LOG_INTERVAL_S`` seconds ("synthetic-v2 shapes: 120/400 (30 %), 41 s, about 95 s left") and
a closing line when it took that long at all; short loops stay silent. ``SCHELLING_PROGRESS``
overrides the choice: ``0`` silences both, ``1`` forces the bar, ``log`` forces the lines;
``SCHELLING_PROGRESS_INTERVAL`` sets the seconds between lines.
"""
from __future__ import annotations

import os
import sys
import time

from tqdm.auto import tqdm

LOG_INTERVAL_S = 30.0  # [suite choice] often enough to see a run is alive, rare enough to read


class LogProgress:
    """An iterable that passes items through and writes a progress line to `stream` at most every
    `interval` seconds, plus a closing line when the loop lasted at least one interval."""

    def __init__(self, iterable, *, desc: str, total: int | None, interval: float = LOG_INTERVAL_S,
                 stream=None, clock=time.monotonic) -> None:
        self.iterable, self.desc, self.interval, self.clock = iterable, desc or "working", interval, clock
        self.stream = stream
        if total is None:
            try:
                total = len(iterable)
            except TypeError:
                total = None
        self.total = total
        self._start = self._last = None
        self._done = 0

    def __len__(self) -> int:
        return len(self.iterable)

    @property
    def n(self) -> int:
        return self._done

    def _line(self, done: int, elapsed: float, final: bool) -> str:
        if final:
            return f"{self.desc}: done, {done} in {elapsed:.0f} s"
        if self.total:
            eta = f", about {elapsed / done * (self.total - done):.0f} s left" if done else ""
            return f"{self.desc}: {done}/{self.total} ({100 * done / self.total:.0f} %), {elapsed:.0f} s{eta}"
        return f"{self.desc}: {done} done, {elapsed:.0f} s"

    def _write(self, text: str) -> None:
        stream = self.stream or sys.stderr
        print(text, file=stream, flush=True)

    def update(self, n: int = 1) -> None:
        """Count `n` more items done (for loops that drive the progress by hand, as tqdm's update)."""
        now = self.clock()
        if self._start is None:
            self._start = self._last = now
        self._done += n
        if now - self._last >= self.interval:
            self._write(self._line(self._done, now - self._start, final=False))
            self._last = now

    def close(self) -> None:
        """Write the closing line when the loop lasted at least one interval."""
        elapsed = self.clock() - self._start if self._start is not None else 0.0
        if elapsed >= self.interval:
            self._write(self._line(self._done, elapsed, final=True))
        self._start = None

    def __iter__(self):
        self._start = self._last = self.clock()
        for item in self.iterable:
            yield item
            self.update(1)
        self.close()


def progress(iterable, *, desc: str = "", total: int | None = None, **kwargs):
    """Wrap an iterable in progress feedback on stderr (module docstring for the rules)."""
    mode = os.environ.get("SCHELLING_PROGRESS")
    if mode == "0":
        return tqdm(iterable, desc=desc, total=total, disable=True, **kwargs)
    if mode == "log" or (mode != "1" and not sys.stderr.isatty()):
        interval = float(os.environ.get("SCHELLING_PROGRESS_INTERVAL", LOG_INTERVAL_S))
        return LogProgress(iterable, desc=desc, total=total, interval=interval)
    return tqdm(iterable, desc=desc, total=total, leave=False, dynamic_ncols=True, **kwargs)
