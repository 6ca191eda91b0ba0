"""What the operator sees: a rich live dashboard on a terminal, plain lines otherwise."""

from __future__ import annotations

import math
from typing import Any

from rich.console import Group
from rich.panel import Panel
from rich.table import Table

from asvpilot.service.runner import Snapshot

__all__ = ["render"]

_STATE_STYLE = {
    "waiting-for-vehicle": "yellow",
    "ready": "cyan",
    "tracking": "bold green",
    "failsafe": "bold red",
    "stopped": "dim",
}


def _f(x: float | None, spec: str = ".3f") -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return format(x, spec)


def _vec(v: tuple[float, ...] | None, spec: str = ".3f") -> str:
    return "—" if v is None else "(" + ", ".join(format(x, spec) for x in v) + ")"


def render(s: Snapshot) -> Panel:
    """One frame of the dashboard."""
    head = Table.grid(padding=(0, 2))
    head.add_row(f"[{_STATE_STYLE.get(s.state, '')}]{s.state.upper()}[/]", s.reason)
    head.add_row("vehicle", f"{'ARMED' if s.armed else 'disarmed'}, mode {s.mode}")

    link = Table(title="link", title_justify="left", expand=True)
    for col in ("message", "rate Hz", "age s"):
        link.add_column(col, justify="right" if col != "message" else "left")
    for m in ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT"):
        link.add_row(m, _f(s.rates.get(m, 0.0), ".1f"), _f(s.ages.get(m), ".2f"))
    link.caption = (
        f"{s.link}  rx {s.rx_packets}  malformed {s.rx_malformed}  lost {s.rx_lost}"
        f"  rejected {sum(s.rejected.values())}"
    )

    ctl = Table(title="control", title_justify="left", expand=True)
    ctl.add_column("")
    ctl.add_column("x / u", justify="right")
    ctl.add_column("y / v", justify="right")
    ctl.add_column("psi / r", justify="right")
    ctl.add_row("pose [m, m, rad]", *(_f(x) for x in (s.eta or (None, None, None))))
    ctl.add_row("reference", *(_f(x) for x in (s.ref or (None, None, None))))
    ctl.add_row("error e_eta", *(_f(x) for x in (s.err or (None, None, None))))
    ctl.add_row("tau cmd [N, N, N m]", *(_f(x, ".2f") for x in s.tau_cmd))
    ctl.add_row(
        "sent (normalised)",
        *(
            f"[red]{x:+.2f}[/red]" if sat else f"{x:+.2f}"
            for x, sat in zip(s.tau_norm, s.tau_sat, strict=True)
        ),
    )
    ctl.caption = f"||W|| {s.w_norm:.3f}   tracking {s.tracking_s:.1f} s   steps {s.steps}"

    loop = Table.grid(padding=(0, 2))
    loop.add_row(
        "loop",
        f"{s.loop_hz:.1f} Hz",
        "lateness p50/p99",
        f"{_f(s.late_p50_ms, '.3f')} / {_f(s.late_p99_ms, '.3f')} ms",
        "missed",
        str(s.missed),
    )
    loop.add_row(
        "state->setpoint",
        f"{_f(s.latency_p50_ms, '.3f')} / {_f(s.latency_p99_ms, '.3f')} ms",
        "",
        "",
        "",
        "",
    )
    parts: list[Any] = [head, link, ctl, loop]
    if s.rejected:
        rej = Table(title="rejected", title_justify="left", expand=True)
        rej.add_column("reason")
        rej.add_column("count", justify="right")
        for k, v in sorted(s.rejected.items(), key=lambda kv: -kv[1])[:6]:
            rej.add_row(k, str(v))
        parts.append(rej)
    return Panel(Group(*parts), title="asvpilot", border_style="blue")
