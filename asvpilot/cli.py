"""``asvpilot``: the MAVLink bridge service.

Exit codes: 0 normal stop (signal or --duration), 2 bad configuration or option (nothing
started), 3 no vehicle seen within ``safety.vehicle_timeout_s``, 4 the link could not be opened.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import sys
from typing import Any

from rich.console import Console
from rich.markup import escape

from asvpilot.config import ConfigError
from asvpilot.link.codec import SigningKeyError
from asvpilot.link.url import LinkUrlError, parse_link_url

EXIT_USAGE = 2


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asvpilot",
        description="MAVLink bridge running the Pan-Lai-Yang-Wu NN tracking controller: reads "
        "LOCAL_POSITION_NED and ATTITUDE, sends surge/sway/yaw setpoints. Stops on SIGINT/"
        "SIGTERM (neutral setpoints first). Exit 0 ok, 2 bad config/option, 3 no vehicle, "
        "4 link cannot be opened.",
    )
    p.add_argument(
        "--connect",
        default=None,
        metavar="URL",
        help="link: udp:HOST:PORT (listen), udpout:, tcp:, tcpin:, /dev/ttyX:BAUD "
        "(default from config, else udp:127.0.0.1:14550)",
    )
    p.add_argument(
        "--config",
        default=None,
        metavar="FILE",
        help="service YAML (see docs/service.md; default config/service.yaml keys)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds of tracking and print the summary",
    )
    p.add_argument(
        "--schedule",
        choices=("fixed", "on_state"),
        default=None,
        help="fixed-rate deadline scheduler, or one step per new state (lockstep)",
    )
    p.add_argument("--rate", type=float, default=None, metavar="HZ", help="control rate")
    p.add_argument(
        "--encoder",
        choices=("rc_override", "manual_control", "actuator_control"),
        default=None,
        help="output message",
    )
    p.add_argument(
        "--arm",
        action="store_true",
        default=None,
        help="arm the vehicle when ready (default: wait for the operator)",
    )
    p.add_argument(
        "--set-manual",
        action="store_true",
        default=None,
        help="put the vehicle in MANUAL when ready",
    )
    p.add_argument("--sysid", type=int, default=None, help="our MAVLink sysid (default 255)")
    p.add_argument(
        "--signing-key",
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing key file (32 bytes or 64 hex digits)",
    )
    p.add_argument(
        "--run-dir",
        default=None,
        metavar="DIR",
        help="where CSV, .tlog and metrics.json go (default runs/service)",
    )
    p.add_argument("--no-log", action="store_true", help="write no run directory")
    p.add_argument("--no-dashboard", action="store_true", help="plain log lines even on a terminal")
    return p


def _apply(cfg: Any, args: argparse.Namespace) -> Any:
    link, control, safety, log, enc = cfg.link, cfg.control, cfg.safety, cfg.log, cfg.encoder
    if args.connect is not None:
        try:
            parse_link_url(args.connect)
        except LinkUrlError as exc:
            raise ConfigError(
                "command line",
                "--connect",
                f"a connection string such as udp:127.0.0.1:14550 ({exc})",
            ) from None
        link = dataclasses.replace(link, connect=args.connect)
    if args.sysid is not None:
        if not 0 < args.sysid < 256:
            raise ConfigError("command line", "--sysid", "an integer 1-255", args.sysid)
        link = dataclasses.replace(link, sysid=args.sysid)
    if args.signing_key is not None:
        link = dataclasses.replace(link, signing_key_file=args.signing_key)
    if args.schedule is not None:
        control = dataclasses.replace(control, schedule=args.schedule)
    if args.rate is not None:
        if not 0 < args.rate <= 1000:
            raise ConfigError("command line", "--rate", "a rate in (0, 1000] Hz", args.rate)
        control = dataclasses.replace(control, rate_hz=args.rate)
    if args.encoder is not None:
        enc = dataclasses.replace(enc, type=args.encoder)
    if args.arm:
        safety = dataclasses.replace(safety, arm=True)
    if args.set_manual:
        safety = dataclasses.replace(safety, set_manual=True)
    if args.run_dir is not None:
        log = dataclasses.replace(log, run_dir=args.run_dir)
    if args.no_log:
        log = dataclasses.replace(log, run_dir=None)
    duration = cfg.duration
    if args.duration is not None:
        if not args.duration > 0:
            raise ConfigError("command line", "--duration", "a number > 0", args.duration)
        duration = args.duration
    return dataclasses.replace(
        cfg, link=link, control=control, safety=safety, log=log, encoder=enc, duration=duration
    )


async def _run_with_periodic(svc: Any, fn: Any, period_s: float) -> int:
    """``svc.run()`` with ``fn()`` called every ``period_s`` beside it (display, status)."""

    async def periodic() -> None:
        while True:
            await asyncio.sleep(period_s)
            fn()

    task = asyncio.create_task(periodic())
    try:
        code: int = await svc.run()
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
    return code


async def _run(cfg: Any, dashboard: bool) -> int:
    from asvpilot.service.runner import Service

    board = None
    if dashboard:
        from asvpilot.service.dashboard import DashboardProcess

        # rendering runs in its own process: it can never hold the control loop's GIL
        board = DashboardProcess()
        board.start()

    def log(text: str) -> None:
        if board is not None and board.active:
            board.log(text)
        else:
            print(text, flush=True)

    svc = Service(cfg, log=log)
    if board is not None:

        def frame() -> None:
            board.frame(svc.snapshot())

        try:
            code = await _run_with_periodic(svc, frame, 0.25)
        finally:
            frame()
            board.close()
    else:
        code = await _run_with_periodic(
            svc, lambda: svc.log(svc.status_line()), cfg.log.status_interval_s
        )
    if svc.opened:  # after a failed open there is nothing to summarise
        with contextlib.suppress(OSError):
            _print_summary(svc)
    return code


def _print_summary(svc: Any) -> None:
    s = getattr(svc, "final_summary", None) or svc.summary()
    lat = s["service"]["lateness_ms"]
    lines = [f"asvpilot summary: {s['service']['steps']} control steps"]
    if "peak_error_norm" in s:
        seg = f"segment {s.get('segment', 1)} of {s['service'].get('segments', 1)}: "
        conv = s.get("time_to_converge_s")
        lines.append(
            "  "
            + seg
            + (
                f"converged (error norm (41) <= {svc.cfg.log.converged_m:g} m) after {conv:.1f} s"
                if conv is not None
                else f"not converged to {svc.cfg.log.converged_m:g} m in {s['duration_s']:.1f} s"
            )
            + f", peak {s['peak_error_norm']:.3f}, IAE {s['iae']:.2f}"
        )
        if s.get("rms_error_norm_ss") is not None:
            lines.append(
                f"  steady state {s['ss_window'][0]:.1f}-{s['ss_window'][1]:.1f} s: error norm "
                f"RMS {s['rms_error_norm_ss']:.4f}, max {s['max_error_norm_ss']:.4f}; max |tau| "
                f"{', '.join(f'{x:.2f}' for x in s['max_abs_tau'])}"
            )
    if lat:
        lines.append(
            f"  loop lateness p50/p99 {lat['p50']:.3f}/{lat['p99']:.3f} ms, "
            f"missed {lat['missed']} of {lat['ticks'] + lat['missed']}"
        )
    sv = s["service"]
    lines.append(
        f"  rx {sv['rx_packets']} packets, malformed {sv['rx_malformed']}, lost "
        f"{sv['rx_lost']}, rejected {sum(sv['rejected'].values())}; "
        f"cpu {sv['cpu_s']:.2f} s"
    )
    if svc.run_dir is not None:
        lines.append(f"  run directory {svc.run_dir}")
    for line in lines:
        print(line, flush=True)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    err = Console(stderr=True)
    try:
        from asvpilot.service.config import load_service_config

        cfg = _apply(load_service_config(args.config), args)
        console = Console(log_path=False)
        dashboard = console.is_terminal and not args.no_dashboard
        return asyncio.run(_run(cfg, dashboard))
    except (ConfigError, SigningKeyError, LinkUrlError) as exc:
        err.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
