"""What the operator sees on a terminal: a live dashboard rendered in a separate process.

Why a process: rich needs ~6 ms of CPU per frame and holds the GIL while it renders, which in a
thread pushed the control loop's lateness p99 to ~4-5 ms. The service only copies a
:class:`~asvpilot.service.runner.Snapshot` a few times a second, encodes it as one JSON line
(< ``PIPE_BUF``, so a write is atomic) and writes it to the child's stdin without blocking; a
full pipe drops the frame, a dead child disables the dashboard with one warning. Control never
waits for the terminal.

The child (``python -m asvpilot.service.dashboard``) owns the terminal: log lines arrive through
the same pipe and scroll above the live panel, which is laid out to fit the terminal (80x24 and
up; larger terminals get more detail). It ignores SIGINT (the service handles Ctrl-C and closes
the pipe) and exits when the pipe closes, after drawing the last frame.

Frames are labelled with their frame of reference: pose, reference and the error in NED (the
error as in the run CSV, ``eta - eta_d`` with the heading wrapped), the controller's body-frame
error of eq. (5) on larger terminals; forces in N, N, N m; modes by their ArduPilot names.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections import deque
from typing import IO, Any

from rich.console import Console, Group, RenderableType
from rich.live import Live
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from asvpilot.frames import wrap_pi
from asvpilot.link.modes import rover_mode_name
from asvpilot.service.runner import Snapshot

__all__ = ["DashboardProcess", "decode_line", "encode_frame", "encode_log", "render"]

#: Writes of at most this many bytes to a pipe are atomic (POSIX guarantees >= 512; Linux 4096).
PIPE_ATOMIC = 4096
LOG_LINE_MAX = 300
#: A reason too long for the state's line wraps onto at most this many lines of its own.
REASON_LINES = 3

_STATE_STYLE = {
    "waiting-for-vehicle": "yellow",
    "ready": "cyan",
    "tracking": "bold green",
    "failsafe": "bold red",
    "stopped": "dim",
}


# ---------------------------------------------------------------------------- wire format
def encode_frame(s: Snapshot) -> bytes:
    """One snapshot as a JSON line short enough for an atomic pipe write."""
    d = dataclasses.asdict(s)
    top = sorted(s.link.rejected.items(), key=lambda kv: -kv[1])[:6]
    d["link"]["rejected"] = {k[:60]: v for k, v in top}
    d["rejected_total"] = sum(s.link.rejected.values())
    d["reason"] = s.reason[:200]
    d["link"]["url"] = s.link.url[:120]
    d["link"]["last_text"] = s.link.last_text[:120]
    line = (json.dumps({"frame": d}) + "\n").encode()
    if len(line) > PIPE_ATOMIC:  # cannot happen with the caps above; never send a torn line
        raise ValueError(f"dashboard frame of {len(line)} bytes")
    return line


def encode_log(text: str) -> bytes:
    """One log line for the child to print above the panel."""
    return (json.dumps({"log": text[:LOG_LINE_MAX]}) + "\n").encode()


def decode_line(line: bytes) -> tuple[str, Any]:
    """``("frame", (Snapshot, rejected_total))`` or ``("log", text)``; ``("bad", None)``."""
    try:
        obj = json.loads(line)
    except ValueError:
        return "bad", None
    if not isinstance(obj, dict):
        return "bad", None
    if isinstance(obj.get("log"), str):
        return "log", obj["log"]
    frame = obj.get("frame")
    if isinstance(frame, dict):
        total = frame.pop("rejected_total", None)
        try:
            snap = Snapshot.from_dict(frame)
        except (TypeError, AttributeError):
            return "bad", None
        return "frame", (
            snap,
            total if isinstance(total, int) else sum(snap.link.rejected.values()),
        )
    return "bad", None


# ---------------------------------------------------------------------------- layout
def _f(x: float | None, spec: str = ".3f") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return format(x, spec)


def _ned_error(s: Snapshot) -> tuple[float, float, float] | None:
    """eta - eta_d with the heading wrapped: the run CSV's e_x, e_y, e_psi."""
    if s.control.eta is None or s.control.ref is None:
        return None
    return (
        s.control.eta[0] - s.control.ref[0],
        s.control.eta[1] - s.control.ref[1],
        wrap_pi(s.control.eta[2] - s.control.ref[2]),
    )


def render(
    s: Snapshot,
    *,
    width: int = 80,
    height: int = 24,
    rejected_total: int | None = None,
) -> RenderableType:
    """One frame of the dashboard, at most ``width`` columns and ``height - 1`` rows.

    80x24 gets the compact layout (15 rows); from 100 columns the link rates get their own
    table, from 150 columns the link table moves beside the control numbers, from 30 rows the
    controller's body-frame error and the rejection reasons are added.
    """
    wide = width >= 100
    tall = height >= 30
    rej_total = sum(s.link.rejected.values()) if rejected_total is None else rejected_total

    state = Text(s.state.upper(), style=_STATE_STYLE.get(s.state, ""))
    right = f"tracking {s.control.tracking_s:7.1f} s"
    steps = f"steps {s.control.steps}  ||W|| {s.control.w_norm:.3f}"
    head = Table.grid(expand=True, padding=(0, 2))
    head.add_column(no_wrap=True, overflow="ellipsis", ratio=1)
    head.add_column(justify="right", no_wrap=True, min_width=max(len(right), len(steps)))
    # the reason shares the state's line when it fits; a long one (a diagnosis hint) wraps
    # onto lines of its own below, so that neither it nor the right column is cut
    room = width - 4 - max(len(right), len(steps)) - 2 - len(state) - 2
    long_reason = len(s.reason) > room
    head.add_row(state if long_reason else state + Text("  ") + Text(s.reason), right)
    vehicle = Text(
        f"vehicle {'ARMED' if s.vehicle.armed else 'disarmed'}, {rover_mode_name(s.vehicle.mode)}"
    )
    reason_lines: list[RenderableType] = []
    if long_reason:
        wrapped = textwrap.wrap(s.reason, width - 4, break_on_hyphens=False)
        if len(wrapped) > REASON_LINES:  # bounded: never push the panel past the terminal
            wrapped = wrapped[:REASON_LINES]
            wrapped[-1] = wrapped[-1][: width - 6] + " …"
        reason_lines += [Text(line, no_wrap=True) for line in wrapped]
    tail = Table.grid(expand=True, padding=(0, 2))
    tail.add_column(no_wrap=True, overflow="ellipsis", ratio=1)
    tail.add_column(justify="right", no_wrap=True, min_width=max(len(right), len(steps)))
    tail.add_row(vehicle, steps)
    head_parts: list[RenderableType] = [head, *reason_lines, tail]

    def rate(m: str, short: str) -> str:
        return (
            f"{short} {_f(s.link.rates.get(m, 0.0), '5.1f')} Hz {_f(s.link.ages.get(m), '5.2f')} s"
        )

    ln = s.link
    counters = (
        f"rx {ln.rx_packets}  malformed {ln.rx_malformed}  text {ln.rx_text}  lost {ln.rx_lost}  "
        f"rejected {rej_total}"
    )
    link = Table.grid(padding=(0, 2))
    if wide:
        link.add_column(no_wrap=True)
        link.add_column(justify="right", no_wrap=True)
        link.add_column(justify="right", no_wrap=True)
        link.add_row("[bold]link[/]", "rate Hz", "age s")
        for m in ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT"):
            link.add_row(
                Text(m), _f(s.link.rates.get(m, 0.0), ".1f"), _f(s.link.ages.get(m), ".2f")
            )
        link.add_row(Text(counters), "", "")
    else:
        link.add_column(no_wrap=True, overflow="ellipsis")
        link.add_row(
            "[bold]link[/] "
            + rate("LOCAL_POSITION_NED", "LPN")
            + "  "
            + rate("ATTITUDE", "ATT")
            + "  "
            + rate("HEARTBEAT", "HB")
        )
        link.add_row(Text("     " + counters))

    ned = Table.grid(padding=(0, 2))
    ned.add_column(no_wrap=True, min_width=22)
    for _ in range(3):
        ned.add_column(justify="right", no_wrap=True, min_width=13)
    ned.add_row(
        "[bold]NED frame[/]", *(Text(u) for u in ("north x [m]", "east y [m]", "yaw psi [rad]"))
    )
    ned.add_row("pose", *(_f(x) for x in (s.control.eta or (None, None, None))))
    ned.add_row("reference", *(_f(x) for x in (s.control.ref or (None, None, None))))
    ned.add_row("error eta - eta_d", *(_f(x) for x in (_ned_error(s) or (None, None, None))))
    if tall:
        ned.add_row(
            "[dim]body error e (5)[/]", *(_f(x) for x in (s.control.err or (None, None, None)))
        )
    ned.add_row("[bold]body frame[/]", *(Text(u) for u in ("surge [N]", "sway [N]", "yaw [N m]")))
    ned.add_row("tau commanded", *(_f(x, "+.2f") for x in s.control.tau_cmd))
    ned.add_row(
        "sent (normalised)",
        *(
            f"[red]{x:+.2f} sat[/red]" if sat else f"{x:+.2f}"
            for x, sat in zip(s.control.tau_norm, s.control.tau_sat, strict=True)
        ),
    )

    loop = Text(
        f"loop {s.loop.loop_hz:5.1f} Hz  late p50/p99 {_f(s.loop.late_p50_ms, '.2f')}/"
        f"{_f(s.loop.late_p99_ms, '.2f')} ms  missed {s.loop.missed}  pose->cmd "
        f"{_f(s.loop.latency_p50_ms, '.1f')}/{_f(s.loop.latency_p99_ms, '.1f')} ms",
        no_wrap=True,
        overflow="ellipsis",
    )
    parts: list[RenderableType] = list(head_parts)
    if width >= 150:  # two columns: the control numbers left, the link right
        cols = Table.grid(padding=(0, 4))
        cols.add_column(min_width=70, no_wrap=True)
        cols.add_column(no_wrap=True)
        cols.add_row(ned, link)
        parts += [cols, loop]
    else:
        parts += [link, ned, loop]
    if s.link.rejected:
        top = sorted(s.link.rejected.items(), key=lambda kv: -kv[1])
        if tall:
            rej = Table.grid(padding=(0, 2))
            rej.add_column(no_wrap=True, overflow="ellipsis")
            rej.add_column(justify="right", no_wrap=True)
            rej.add_row("[bold]rejected[/]", "count")
            for k, v in top[: max(1, min(6, height - 28))]:
                rej.add_row(Text(k), str(v))
            parts.append(rej)
        else:
            parts.append(
                Text(
                    "rejected: " + ", ".join(f"{k} {v}" for k, v in top),
                    no_wrap=True,
                    overflow="ellipsis",
                    style="yellow",
                )
            )
    title = f"asvpilot  {s.link.url}"
    return Panel(Group(*parts), title=Text(title[: max(10, width - 6)]), border_style="blue")


# ---------------------------------------------------------------------------- parent side
class DashboardProcess:
    """The dashboard child process, fed without ever blocking the caller.

    ``frame()`` and ``log()`` return at once: a full pipe drops the write (counted in
    ``dropped``), a dead child or closed pipe disables the dashboard and reports one warning
    through ``warn``. ``close()`` ends the child (it draws the last frame first).
    """

    def __init__(self, *, warn: Any = None) -> None:
        self._warn = warn or (lambda text: print(text, file=sys.stderr, flush=True))
        self._proc: subprocess.Popen[bytes] | None = None
        self._fd: int | None = None
        self.dropped = 0
        self.sent = 0
        self.failed: str | None = None

    def start(self, *, stdout: int | None = None) -> None:
        """Start the child; it draws on our stdout (a terminal) unless ``stdout`` is given."""
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "asvpilot.service.dashboard"],
            stdin=subprocess.PIPE,
            stdout=stdout,
        )
        assert self._proc.stdin is not None
        self._fd = self._proc.stdin.fileno()
        os.set_blocking(self._fd, False)

    @property
    def active(self) -> bool:
        return self._fd is not None and self.failed is None

    def _write(self, data: bytes) -> None:
        if not self.active or self._fd is None:
            return
        try:
            n = os.write(self._fd, data)
        except BlockingIOError:
            self.dropped += 1
            return
        except OSError as exc:  # EPIPE: the child is gone
            self._fail(f"dashboard stopped ({exc.strerror}); control continues")
            return
        if n != len(data):  # cannot happen for writes <= PIPE_BUF; keep the stream parseable
            self._fail("dashboard pipe write was torn; dashboard disabled")
            return
        self.sent += 1

    def _fail(self, why: str) -> None:
        if self.failed is None:
            self.failed = why
            self._warn(f"warning: {why}")

    def frame(self, s: Snapshot) -> None:
        """Send one snapshot (dropped if the child is behind)."""
        self._write(encode_frame(s))

    def log(self, text: str) -> None:
        """Send one log line (dropped if the child is behind)."""
        self._write(encode_log(text))

    def close(self, timeout_s: float = 2.0) -> None:
        proc = self._proc
        if proc is None:
            return
        self._proc = None
        if proc.stdin is not None:
            try:
                os.set_blocking(proc.stdin.fileno(), True)
                proc.stdin.close()
            except OSError:
                pass
        self._fd = None
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=timeout_s)


# ---------------------------------------------------------------------------- child side
class _Feed:
    """What the child has received: the newest frame and the log lines not yet printed."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.snap: Snapshot | None = None
        self.rejected_total: int | None = None
        self.logs: deque[str] = deque(maxlen=200)
        self.closed = False

    def read(self, stream: IO[bytes]) -> None:
        for line in stream:
            kind, value = decode_line(line)
            with self.lock:
                if kind == "frame":
                    self.snap, self.rejected_total = value
                elif kind == "log":
                    self.logs.append(time.strftime("%H:%M:%S ") + value)
        with self.lock:
            self.closed = True


def run_child(stream: IO[bytes], console: Console, refresh_hz: float = 4.0) -> int:
    """Draw frames from ``stream`` until it closes (the child's main loop)."""
    feed = _Feed()
    reader = threading.Thread(target=feed.read, args=(stream,), daemon=True)
    reader.start()
    waiting = Text("asvpilot: waiting for the first frame", style="dim")

    def current() -> RenderableType:
        with feed.lock:
            snap, total = feed.snap, feed.rejected_total
        if snap is None:
            return waiting
        size = console.size
        return render(snap, width=size.width, height=size.height, rejected_total=total)

    with Live(console=console, auto_refresh=False, transient=False) as live:
        while True:
            with feed.lock:
                logs = list(feed.logs)
                feed.logs.clear()
                closed = feed.closed
            for text in logs:
                live.console.print(text, markup=False, highlight=False, soft_wrap=True)
            live.update(current(), refresh=True)
            if closed:
                break
            time.sleep(1.0 / refresh_hz)
    return 0


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the service handles Ctrl-C, then closes us
    # the lowest CPU priority: on a busy machine the control loop wins every contended wake-up
    # and the display merely updates less often
    with contextlib.suppress(OSError):
        os.nice(19)
    return run_child(sys.stdin.buffer, Console())


if __name__ == "__main__":
    sys.exit(main())
