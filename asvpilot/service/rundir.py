"""The run directory: ``service.csv``, ``traffic.tlog`` and ``metrics.json``, best-effort.

A directory that cannot be created, or a write that fails (disk full), disables that output
with one warning; control never waits for it (docs/service.md, "Run logs and metrics").
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from asvpilot.runlog import SEGMENT_COLUMNS, CsvLog, TlogWriter, write_metrics

__all__ = ["RunOutputs"]


class RunOutputs:
    """The CSV rows, the tlog packets and metrics.json of one run (all optional)."""

    def __init__(self, warn: Callable[[str], None]) -> None:
        self.warn = warn
        self.run_dir: Path | None = None
        self.csv: CsvLog | None = None
        self.tlog: TlogWriter | None = None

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
        if self.csv is not None:
            self.csv.append(row)

    def packet(self, data: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(data)

    def status(self) -> dict[str, Any]:
        """How each output fared (metrics.json's ``logging``)."""
        return {
            "csv": None if self.csv is None else (self.csv.failed or "ok"),
            "tlog": None if self.tlog is None else (self.tlog.failed or "ok"),
            "tlog_packets": 0 if self.tlog is None else self.tlog.packets,
        }

    def close(self, name: str, summary: dict[str, Any]) -> None:
        """Write metrics.json (``{name: summary}``) and close the CSV and tlog."""
        if self.run_dir is not None:
            try:
                write_metrics(self.run_dir / "metrics.json", {name: summary})
            except OSError as exc:
                self.warn(f"cannot write metrics.json ({exc.strerror})")
        if self.csv is not None:
            self.csv.close()
        if self.tlog is not None:
            self.tlog.close()
