"""Progress of long loops: a tqdm bar on a terminal, ETA lines in the stage's log.

A stage's long work (training steps, Monte Carlo samples, closed-loop steps, baseline
updates) runs inside :class:`Progress`. It shows a tqdm bar on stderr when stderr is a
terminal (Snakemake run from a shell), and writes a line to the ``pinnpce`` logger
(level INFO: the stage's ``--log`` file under ``results/logs/``) every ``log_fraction``
of the total or every ``log_seconds`` seconds, whichever comes first::

    train burgers: 1200/3000 step (40 %), 61.2 s elapsed, ETA 91.8 s, loss=3.1e-03

The ETA is the elapsed time times (total − done)/done: the mean rate so far, the
estimate tqdm itself shows. :meth:`Progress.close` logs one closing line with the count
done, the wall time and the rate. The stage's own one-line summary (its headline
metrics and times) is written by ``pinnpce.cli`` after the stage returns.

This module imports nothing of the package (a leaf, like ``io``).
"""

from __future__ import annotations

import logging
import sys
import time
from types import TracebackType
from typing import Any

__all__ = ["Progress", "format_seconds"]

LOGGER = logging.getLogger("pinnpce")


def format_seconds(seconds: float) -> str:
    """``12.3 s``, ``4 min 05 s`` or ``1 h 02 min``: a duration for a log line."""
    if seconds != seconds or seconds < 0:  # NaN or negative: unknown
        return "?"
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes} min {secs:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class Progress:
    """Count the work done in a loop of ``total`` units; bar on a terminal, ETA in the log.

    Args:
        total: units of work expected (> 0); ``update`` may pass it (the count is kept).
        desc: what runs, e.g. ``"train burgers"``; starts every log line.
        unit: the unit counted (``"step"``, ``"sample"``, ``"update"``).
        initial: units already done (a resumed run), not counted in the rate.
        terminal: show the tqdm bar; ``None``: when stderr is a terminal.
        log_fraction: log every this fraction of ``total`` (0 < f <= 1).
        log_seconds: and at least every this many seconds.
        quiet_seconds: no intermediate line before this much wall time has passed (a loop
            that ends sooner logs only its closing line).
        logger: where the lines go (default: the ``pinnpce`` logger).
        clock: the time source (``time.perf_counter``; a test passes its own).
    """

    def __init__(self, total: int, desc: str, unit: str = "it", *, initial: int = 0,
                 terminal: bool | None = None, log_fraction: float = 0.1,
                 log_seconds: float = 60.0, quiet_seconds: float = 0.0,
                 logger: logging.Logger | None = None, clock: Any = time.perf_counter) -> None:
        if int(total) != total or total < 1:
            raise ValueError(f"total must be a positive integer, got {total!r}")
        if not 0 < log_fraction <= 1:
            raise ValueError(f"log_fraction must be in (0, 1], got {log_fraction!r}")
        if not log_seconds > 0:
            raise ValueError(f"log_seconds must be > 0, got {log_seconds!r}")
        self.total, self.desc, self.unit = int(total), desc, unit
        self.initial = self.done = int(initial)
        self._logger = logger or LOGGER
        self._clock = clock
        self._started = self._last_log_time = clock()
        self._every = max(1, int(round(log_fraction * self.total)))
        self._next_count = self.done + self._every
        self._log_seconds = float(log_seconds)
        self._quiet_seconds = float(quiet_seconds)
        self._status = ""
        self._closed = False
        show = sys.stderr.isatty() if terminal is None else terminal
        self._bar = None
        if show:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, initial=self.done, desc=desc, unit=unit,
                             file=sys.stderr, leave=False, dynamic_ncols=True)

    @property
    def elapsed(self) -> float:
        """Wall seconds since the start."""
        return self._clock() - self._started

    def eta(self) -> float:
        """Seconds left at the mean rate so far (NaN before the first unit)."""
        counted = self.done - self.initial
        if counted <= 0:
            return float("nan")
        return self.elapsed * max(self.total - self.done, 0) / counted

    def line(self) -> str:
        """The log line now: done/total, percent, elapsed, ETA and the status."""
        percent = 100.0 * self.done / self.total
        text = (f"{self.desc}: {self.done}/{self.total} {self.unit} ({percent:.0f} %), "
                f"{format_seconds(self.elapsed)} elapsed, ETA {format_seconds(self.eta())}")
        return text + (f", {self._status}" if self._status else "")

    def update(self, n: int = 1, **status: float | str) -> None:
        """Count ``n`` more units; ``status`` (e.g. ``loss=...``) joins the bar and log line."""
        self.done += int(n)
        if status:
            self._status = " ".join(
                f"{k}={v:.3e}" if isinstance(v, float) else f"{k}={v}" for k, v in status.items())
        if self._bar is not None:
            self._bar.update(int(n))
            if status:
                self._bar.set_postfix_str(self._status, refresh=False)
        now = self._clock()
        due = self.done >= self._next_count or now - self._last_log_time >= self._log_seconds
        if due and now - self._started >= self._quiet_seconds:
            self._logger.info("%s", self.line())
            self._last_log_time = now
        if due:
            while self._next_count <= self.done:
                self._next_count += self._every

    def close(self) -> None:
        """Close the bar and log the closing line (count, wall time, rate); idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
        elapsed = self.elapsed
        counted = self.done - self.initial
        rate = f", {counted / elapsed:.3g} {self.unit}/s" if elapsed > 0 and counted else ""
        self._logger.info("%s: done %d/%d %s in %s%s", self.desc, self.done, self.total,
                          self.unit, format_seconds(elapsed), rate)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()
