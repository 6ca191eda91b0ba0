"""The run directory's CSV is written after the control step, never during it."""

from __future__ import annotations

import asyncio
from pathlib import Path

from asvpilot.runlog import SEGMENT_COLUMNS, CsvLog
from asvpilot.service.rundir import MAX_PENDING_ROWS, RunOutputs

ROW = tuple(float(i) for i in range(len(SEGMENT_COLUMNS)))


def test_inside_the_event_loop_a_row_is_written_after_the_callback_that_made_it(
    tmp_path: Path,
) -> None:
    out = RunOutputs(lambda _s: None)
    out.csv = CsvLog(tmp_path / "s.csv", flush_s=0.0, columns=SEGMENT_COLUMNS)
    written: list[int] = []

    def control_step() -> None:  # the tick: step, row, setpoint sent, all in one callback
        out.row(ROW)
        out.row(ROW)
        written.append(out.csv.written if out.csv else -1)

    async def main() -> None:
        asyncio.get_running_loop().call_soon(control_step)
        await asyncio.sleep(0)  # the tick runs
        await asyncio.sleep(0)  # then the queued rows are written
        written.append(out.csv.written if out.csv else -1)

    asyncio.run(main())
    assert written == [0, 2]
    out.close("nn", {})
    assert len((tmp_path / "s.csv").read_text().splitlines()) == 3


def test_the_row_queue_is_bounded_and_close_writes_what_is_queued(tmp_path: Path) -> None:
    out = RunOutputs(lambda _s: None)
    out.csv = CsvLog(tmp_path / "s.csv", flush_s=0.0, columns=SEGMENT_COLUMNS)

    async def main() -> None:  # a loop that never turns between the rows
        for _ in range(MAX_PENDING_ROWS + 5):
            out.row(ROW)
        out.close("nn", {})

    asyncio.run(main())
    assert out.rows_dropped == 5 and out.status()["csv_rows_dropped"] == 5
    assert len((tmp_path / "s.csv").read_text().splitlines()) == MAX_PENDING_ROWS + 1
    # outside an event loop a row is written at once
    out2 = RunOutputs(lambda _s: None)
    out2.csv = CsvLog(tmp_path / "t.csv", flush_s=0.0, columns=SEGMENT_COLUMNS)
    out2.row(ROW)
    assert out2.csv.written == 1
    out2.close("nn", {})
