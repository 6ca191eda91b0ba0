"""The operator's dashboard: fits the terminal, labels frames and units, never blocks control."""

from __future__ import annotations

import dataclasses
import io
import math
import os
import signal
import subprocess
from pathlib import Path

import pytest
from rich.console import Console

from asvpilot.service.dashboard import (
    PIPE_ATOMIC,
    DashboardProcess,
    decode_line,
    encode_frame,
    encode_log,
    render,
)
from tools.bench_dashboard import sample_snapshot


def _text(snap: object, width: int, height: int) -> list[str]:
    con = Console(width=width, height=height, record=True, file=io.StringIO())
    con.print(render(snap, width=width, height=height))  # type: ignore[arg-type]
    return con.export_text().rstrip("\n").split("\n")


@pytest.mark.parametrize(("width", "height"), [(80, 24), (100, 30), (160, 50)])
def test_fits_the_terminal_without_cropping(width: int, height: int) -> None:
    lines = _text(sample_snapshot(0), width, height)
    assert max(len(line) for line in lines) <= width
    assert len(lines) <= height - 1  # one row spare: rich's Live crops taller output to "..."
    body = "\n".join(lines)
    for label in ("north x [m]", "east y [m]", "yaw psi [rad]", "surge [N]", "yaw [N m]"):
        assert label in body  # units survive (no markup eating "[m]")
    assert "…" not in body  # nothing is cut at 80 columns


def test_larger_terminals_show_more() -> None:
    small = "\n".join(_text(sample_snapshot(0), 80, 24))
    large = "\n".join(_text(sample_snapshot(0), 120, 40))
    assert "body error e (5)" not in small and "body error e (5)" in large
    assert "rate Hz" in large and "LOCAL_POSITION_NED" in large
    assert "rejected: foreign sysid 3" in small


def test_mode_is_named_and_error_is_the_earth_frame_error() -> None:
    base = sample_snapshot(0)
    snap = dataclasses.replace(
        base,
        vehicle=dataclasses.replace(base.vehicle, mode=4),
        control=dataclasses.replace(
            base.control,
            eta=(1.0, 2.0, 3.1),
            ref=(1.5, 1.25, -3.1),
            err=(9.0, 9.0, 9.0),  # the body-frame error (5) must not appear in the NED row
        ),
    )
    text = "\n".join(_text(snap, 80, 24))
    assert "HOLD" in text and "mode 4" not in text
    row = next(line for line in text.split("\n") if "error eta - eta_d" in line)
    wrapped = 3.1 - (-3.1) - 2 * math.pi
    assert row.split()[-4:-1] == ["-0.500", "0.750", f"{wrapped:.3f}"]
    assert (
        "\n".join(
            _text(
                dataclasses.replace(snap, vehicle=dataclasses.replace(snap.vehicle, mode=42)),
                80,
                24,
            )
        ).count("mode 42")
        == 1
    )


def test_frame_round_trip_and_the_line_is_always_atomic() -> None:
    snap = sample_snapshot(7)
    kind, (back, total) = decode_line(encode_frame(snap))
    assert kind == "frame" and total == 3
    assert back.control.steps == snap.control.steps
    assert back.control.eta is not None and tuple(back.control.eta) == snap.control.eta
    hostile = dataclasses.replace(
        snap,
        reason="x" * 100_000,
        link=dataclasses.replace(
            snap.link, rejected={f"reason {i} " + "y" * 500: i for i in range(10_000)}
        ),
    )
    line = encode_frame(hostile)
    assert len(line) <= PIPE_ATOMIC and line.endswith(b"\n")
    kind, (back, total) = decode_line(line)
    assert kind == "frame" and len(back.link.rejected) == 6 and total == sum(range(10_000))
    assert decode_line(encode_log("hello")) == ("log", "hello")
    assert decode_line(b"not json\n") == ("bad", None)
    assert decode_line(b'{"frame": {"state": 1}}\n') == ("bad", None)


def test_child_draws_frames_and_log_lines_then_exits(tmp_path: Path) -> None:
    out = tmp_path / "screen.txt"
    with open(out, "wb") as fh:
        board = DashboardProcess()
        board.start(stdout=fh.fileno())
        board.log("state ready -> tracking: vehicle armed and ready")
        for k in range(5):
            board.frame(sample_snapshot(k))
        board.close(timeout_s=20)
    text = out.read_text()
    assert "state ready -> tracking: vehicle armed and ready" in text
    assert "TRACKING" in text and "north x [m]" in text
    assert board.failed is None and board.sent == 6


def test_a_dead_child_disables_the_dashboard_once_and_never_raises(tmp_path: Path) -> None:
    warnings: list[str] = []
    board = DashboardProcess(warn=warnings.append)
    board.start(stdout=subprocess.DEVNULL)
    assert board._proc is not None
    board._proc.kill()
    board._proc.wait(timeout=10)
    for k in range(50):
        board.frame(sample_snapshot(k))
        board.log("line")
    assert not board.active
    assert len(warnings) == 1 and "control continues" in warnings[0]
    board.close()


def test_a_stalled_child_drops_frames_instead_of_blocking() -> None:
    board = DashboardProcess()
    board.start(stdout=subprocess.DEVNULL)
    assert board._proc is not None
    os.kill(board._proc.pid, signal.SIGSTOP)
    try:
        for k in range(2000):  # far more than a 64 KiB pipe holds: the writes must not block
            board.frame(sample_snapshot(k))
        assert board.dropped > 0
        assert board.sent + board.dropped == 2000
        assert board.active
    finally:
        os.kill(board._proc.pid, signal.SIGCONT)
        board.close(timeout_s=20)


@pytest.mark.parametrize("width", [80, 100, 160])
def test_a_long_reason_is_shown_whole_on_lines_of_its_own(width: int) -> None:
    """operator.md: the layout fits the terminal; a diagnosis hint is not cut to '…'."""
    reason = (
        "waiting for the vehicle: no HEARTBEAT from sysid 1 on udpin:127.0.0.1:14550 - is the "
        "vehicle or `asvpilot-sim sitl` running?"
    )
    snap = dataclasses.replace(sample_snapshot(0), reason=reason)
    lines = _text(snap, width, 24)
    assert max(len(line) for line in lines) <= width and len(lines) <= 23
    body = " ".join(line.strip("│ ") for line in lines)
    assert " ".join(reason.split()) in " ".join(body.split())
    assert "…" not in "\n".join(lines)
    assert "tracking" in lines[1] and "s" in lines[1].rstrip("│ ")[-1]  # right column whole
    # an unbounded reason is bounded: at most REASON_LINES extra lines, marked as cut
    huge = dataclasses.replace(snap, reason="x " * 400)
    assert len(_text(huge, width, 24)) <= len(lines) + 3


def test_plain_text_on_the_link_is_shown_apart_from_malformed() -> None:
    base = sample_snapshot(0)
    snap = dataclasses.replace(base, link=dataclasses.replace(base.link, rx_text=4, rx_malformed=0))
    body = "\n".join(_text(snap, 80, 24))
    assert "malformed 0  text 4" in body
