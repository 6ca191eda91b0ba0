"""The run directory: ``service.csv``, ``traffic.tlog`` and ``metrics.json``, best-effort.

A directory that cannot be created, or a write that fails (disk full), disables that output
with one warning; control never waits for it (docs/service.md, "Run logs and metrics").

A CSV row is made during the control step, but written after it: inside the event loop
:meth:`RunOutputs.row` only queues the row and writes the queue from a ``call_soon``
callback, which runs once the callback that stepped the controller (and sent the setpoint)
has returned. The queue is bounded (:data:`MAX_PENDING_ROWS`); rows beyond it are counted
and dropped, never waited for.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from asvpilot.runlog import SEGMENT_COLUMNS, CsvLog, TlogWriter, write_metrics

__all__ = ["MAX_PENDING_ROWS", "RunOutputs"]

#: Rows queued for the CSV at most (seconds of rows at any control rate; the queue is written
#: at the next turn of the event loop, so it only grows if the loop never turns).
MAX_PENDING_ROWS = 10_000


class RunOutputs:
    """The CSV rows, the tlog packets and metrics.json of one run (all optional)."""

    def __init__(self, warn: Callable[[str], None]) -> None:
        self.warn = warn
        self.run_dir: Path | None = None
        self.csv: CsvLog | None = None
        self.tlog: TlogWriter | None = None
        self.rows_dropped = 0
        """Rows dropped because the queue was full (the loop did not turn)."""
        self._pending: list[tuple[float, ...]] = []
        self._scheduled = False

    def open(self, base: str | None, *, tlog: bool) -> None:
        """Create ``base/<date-time>[-n]`` and open the CSV (and the tlog)."""
        if base is None:
            return
        stamp = time.strftime("%Y%m%d-%H%M%S")  # a name, not a measurement
        d = Path(base) / stamp
        n = 1
        while d.exists():
            n += 1
            d = Path(base) / f"{stamp}-{n}"
        try:
            d.mkdir(parents=True)
        except OSError as exc:
            self.warn(f"cannot create run directory {d} ({exc.strerror}): no run log")
            return
        self.run_dir = d
        self.csv = CsvLog(d / "service.csv", columns=SEGMENT_COLUMNS, on_error=self.warn)
        if tlog:
            self.tlog = TlogWriter(d / "traffic.tlog", on_error=self.warn)

    def row(self, row: tuple[float, ...]) -> None:
        """Queue one CSV row; it is written after the current event-loop callback (at once
        outside an event loop)."""
        if self.csv is None:
            return
        if len(self._pending) >= MAX_PENDING_ROWS:
            self.rows_dropped += 1
            return
        self._pending.append(row)
        if self._scheduled:
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            self.flush_rows()
            return
        self._scheduled = True
        loop.call_soon(self.flush_rows)

    def flush_rows(self) -> None:
        """Write the queued rows (best-effort: :class:`CsvLog` never raises)."""
        self._scheduled = False
        rows, self._pending = self._pending, []
        if self.csv is not None:
            for r in rows:
                self.csv.append(r)

    def packet(self, data: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(data)

    def status(self) -> dict[str, Any]:
        """How each output fared (metrics.json's ``logging``)."""
        return {
            "csv": None if self.csv is None else (self.csv.failed or "ok"),
            "tlog": None if self.tlog is None else (self.tlog.failed or "ok"),
            "tlog_packets": 0 if self.tlog is None else self.tlog.packets,
            "csv_rows_dropped": self.rows_dropped,
        }

    def close(self, name: str, summary: dict[str, Any]) -> None:
        """Write metrics.json (``{name: summary}``) and close the CSV and tlog."""
        if self.run_dir is not None:
            try:
                write_metrics(self.run_dir / "metrics.json", {name: summary})
            except OSError as exc:
                self.warn(f"cannot write metrics.json ({exc.strerror})")
        self.flush_rows()
        if self.csv is not None:
            self.csv.close()
        if self.tlog is not None:
            self.tlog.close()
