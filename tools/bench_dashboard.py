"""What the live dashboard costs the control loop: lateness of a 50 Hz deadline loop.

    python -m tools.bench_dashboard [--seconds 8] [--reps 3] [--json out.json]

Three cases, interleaved rep by rep so that machine load hits them alike: ``none`` (no display),
``thread`` (rich ``Live`` rendering in a thread of the control process, what the service did
before) and ``process`` (:class:`asvpilot.service.dashboard.DashboardProcess`, what it does now).
Both displays draw the same 80x24 frame 4 times a second on a pseudo-terminal, drained by a
``cat`` process like a terminal emulator would. Prints JSON: per case the lateness p50/p99/max
[ms] and missed ticks of each rep, and the medians over reps.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import fcntl
import json
import os
import statistics
import struct
import subprocess
import sys
import termios
from typing import Any

from rich.console import Console
from rich.live import Live

from asvpilot.service.dashboard import DashboardProcess, render
from asvpilot.service.report import ControlView, LinkView, LoopView, Snapshot, VehicleView
from asvpilot.service.scheduler import DeadlineScheduler

RATE_HZ = 50.0
FRAME_HZ = 4.0


def sample_snapshot(k: int) -> Snapshot:
    """A realistic, changing frame (values move so nothing can be cached)."""
    x = 0.001 * k
    return Snapshot(
        state="tracking",
        reason="vehicle armed and ready",
        link=LinkView(
            url="udpin:127.0.0.1:14550",
            rates={"LOCAL_POSITION_NED": 50.0, "ATTITUDE": 50.0, "HEARTBEAT": 1.0},
            ages={"LOCAL_POSITION_NED": 0.01, "ATTITUDE": 0.01, "HEARTBEAT": 0.4},
            rx_packets=1000 + k,
            rx_malformed=0,
            rx_lost=0,
            rejected={"foreign sysid": 3},
        ),
        vehicle=VehicleView(armed=True, mode=0),
        control=ControlView(
            eta=(7.6 + x, 6.4 - x, -0.88),
            ref=(7.66, 6.42, -0.87),
            err=(-0.016, 0.017, -0.013),
            tau_cmd=(1.74, 0.06, 0.03),
            tau_norm=(0.22, 0.01, 0.01),
            tau_sat=(False, False, False),
            w_norm=2.23,
            tracking_s=17.5 + x,
            steps=874 + k,
        ),
        loop=LoopView(
            loop_hz=50.0,
            late_p50_ms=0.1,
            late_p99_ms=0.3,
            missed=0,
            latency_p50_ms=1.1,
            latency_p99_ms=2.0,
        ),
    )


def _pty() -> tuple[int, int, subprocess.Popen[bytes]]:
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    drain = subprocess.Popen(["cat"], stdin=master, stdout=subprocess.DEVNULL)
    return master, slave, drain


async def _case(mode: str, seconds: float) -> dict[str, Any]:
    master, slave, drain = _pty()
    k = 0

    def tick(now: float, missed: int) -> None:
        nonlocal k
        k += 1

    sched = DeadlineScheduler(RATE_HZ, tick)
    board: DashboardProcess | None = None
    live: Live | None = None
    feeder: asyncio.Task[None] | None = None
    try:
        if mode == "thread":
            out = os.fdopen(os.dup(slave), "w")
            con = Console(file=out, force_terminal=True, width=80, height=24)
            live = Live(
                console=con,
                refresh_per_second=FRAME_HZ,
                get_renderable=lambda: render(sample_snapshot(k)),
            )
            live.start()
        elif mode == "process":
            board = DashboardProcess()
            board.start(stdout=slave)

            async def feed() -> None:
                assert board is not None
                while True:
                    board.frame(sample_snapshot(k))
                    await asyncio.sleep(1.0 / FRAME_HZ)

            feeder = asyncio.create_task(feed())
        await asyncio.sleep(0.5)  # let the child start before measuring
        sched.start()
        await asyncio.sleep(seconds)
        await sched.stop()
    finally:
        if feeder is not None:
            feeder.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await feeder
        if live is not None:
            live.stop()
        if board is not None:
            board.close()
        os.close(slave)
        drain.terminate()
        drain.wait()
        os.close(master)
    lat = sched.lateness
    return {
        "p50_ms": lat.p50 * 1e3,
        "p99_ms": lat.p99 * 1e3,
        "max_ms": lat.max * 1e3,
        "missed": sched.missed,
        "ticks": sched.ticks,
        "frames_dropped": board.dropped if board is not None else None,
    }


def run(seconds: float, reps: int) -> dict[str, Any]:
    modes = ("none", "thread", "process")
    raw: dict[str, list[dict[str, Any]]] = {m: [] for m in modes}
    for _ in range(reps):
        for m in modes:
            raw[m].append(asyncio.run(_case(m, seconds)))
    out: dict[str, Any] = {
        "rate_hz": RATE_HZ,
        "frame_hz": FRAME_HZ,
        "seconds": seconds,
        "reps": reps,
        "load_avg_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }
    for m in modes:
        out[m] = {
            "runs": raw[m],
            "median_p50_ms": statistics.median(r["p50_ms"] for r in raw[m]),
            "median_p99_ms": statistics.median(r["p99_ms"] for r in raw[m]),
            "median_max_ms": statistics.median(r["max_ms"] for r in raw[m]),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    result = run(args.seconds, args.reps)
    text = json.dumps(result, indent=2, default=lambda o: dataclasses.asdict(o))
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
