"""``asvpilot-calibrate``: identify an omni boat's thrust mapping from a logged excitation run.

    asvpilot-calibrate RUN.tlog [--model skjetne2004] [--settle 2.0] [--out section.yaml]

The tlog must hold the RC_CHANNELS_OVERRIDE the ground side sent (throttle / lateral /
steering on RCMAP channels 3 / 4 / 1 by default) and the vehicle's LOCAL_POSITION_NED and
ATTITUDE, as the service's ``traffic.tlog`` does, during a run with piecewise-constant
channel commands (:func:`excitation_sequence`). From each state the body velocities nu are
formed, nu_dot by central differences on the vehicle's time stamps, and the force the hull
felt from the nominal model, ``tau = M nu_dot + C(nu) nu + D(nu) nu`` (eq. (7) without
disturbance). Only samples whose command has been constant for ``settle`` seconds are used
(shaft lag and MOT_SLEWRATE transients excluded). The forward model of
:class:`asvpilot.allocation.ChannelAllocator` is linear in ``force_max`` for fixed
(``curve_quadratic``, ``reverse_ratio``): those two are found by a grid search refined twice,
``force_max`` per axis by least squares at each grid point; the best fit is written as the
service's ``encoder.allocation`` section.

What cannot be identified is refused (:class:`NotIdentifiableError`, exit 2, nothing written):
too few settled samples, an axis without enough excitation (RMS command < 0.1, fewer than 3
command levels, or no samples of one sign: the reverse ratio needs both), commands on two
axes that move together (condition number of their normalised Gram matrix > 100), a hull
that felt no force, or a residual that is zero (states that are not a boat's response, e.g.
synthesised from the model) or larger than half the force on any axis.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.allocation import FRAMES, AllocationConfig, expo_inverse
from asvpilot.cliargs import OneLineParser
from asvpilot.frames import earth_to_body
from asvpilot.model import PARAMETER_SETS, ModelConfig, VesselParams, build_params

__all__ = [
    "CalibrationData",
    "CalibrationResult",
    "NotIdentifiableError",
    "excitation_sequence",
    "fit",
    "main",
    "read_tlog",
]

Vec3 = tuple[float, float, float]

#: Refusal thresholds (see the module docstring).
MIN_SETTLED = 20
MIN_COMMAND_RMS = 0.1
MIN_LEVELS = 3
MIN_SIGN_FRACTION = 0.05
MAX_CONDITION = 100.0
MIN_FORCE_N = 1e-3
MIN_RELATIVE_RESIDUAL = 1e-6
MAX_RELATIVE_RESIDUAL = 0.5
_AXES = ("surge", "sway", "yaw")


class NotIdentifiableError(ValueError):
    """The log does not determine the thrust mapping; the message says why."""


@dataclass(frozen=True)
class CalibrationData:
    """Aligned samples: time [s], commanded channels (surge, sway, yaw), nu, nu_dot."""

    t: np.ndarray
    channels: np.ndarray
    nu: np.ndarray
    nu_dot: np.ndarray
    age: np.ndarray
    """Seconds since the command last changed."""


@dataclass(frozen=True)
class CalibrationResult:
    config: AllocationConfig
    rms_residual: Vec3
    """RMS of (estimated tau - model) per axis over the samples used [N, N, N m]."""
    samples: int

    def yaml(self) -> str:
        c = self.config
        f = c.force_max
        return (
            "encoder:\n"
            "  allocation:                 # asvpilot-calibrate: "
            f"{self.samples} samples, RMS residual "
            f"{self.rms_residual[0]:.3g} N, {self.rms_residual[1]:.3g} N, "
            f"{self.rms_residual[2]:.3g} N m\n"
            f"    frame_type: {c.frame_type}\n"
            f"    thst_expo: {c.thst_expo:g}\n"
            f"    force_max: [{f[0]:.4f}, {f[1]:.4f}, {f[2]:.4f}]\n"
            f"    curve_quadratic: {c.curve_quadratic:.4f}\n"
            f"    reverse_ratio: {c.reverse_ratio:.4f}\n"
        )


def excitation_sequence(
    duration_s: float, hold_s: float = 3.0, amplitude: float = 0.6, seed: int = 1
) -> Iterator[tuple[float, Vec3]]:
    """Piecewise-constant random channel commands: (start time [s], (surge, sway, yaw))."""
    rng = np.random.default_rng(seed)
    t = 0.0
    while t < duration_s:
        c = rng.uniform(-amplitude, amplitude, 3)
        yield t, (float(c[0]), float(c[1]), float(c[2]))
        t += hold_s


def read_tlog(path: str | Path, rc_channels: tuple[int, int, int] = (3, 4, 1)) -> CalibrationData:
    """States and the commands in force at each state (see the module docstring)."""
    from pymavlink import mavutil

    log: Any = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    cmd = (0.0, 0.0, 0.0)
    changed_ms: float | None = None
    last_ms: float | None = None
    lp: Any = None
    rows: list[tuple[float, ...]] = []
    try:
        msgs = _messages(log)
    finally:
        log.close()
    for m in msgs:
        kind = m.get_type()
        if kind == "RC_CHANNELS_OVERRIDE":
            new: list[float] = []
            for ch in rc_channels:
                raw = getattr(m, f"chan{ch}_raw")
                new.append(cmd[len(new)] if raw in (0, 65535) else (raw - 1500) / 500.0)
            nc = (new[0], new[1], new[2])
            if nc != cmd and last_ms is not None:
                changed_ms = last_ms
            cmd = nc
        elif kind == "LOCAL_POSITION_NED":
            lp = m
        elif lp is not None and m.time_boot_ms == lp.time_boot_ms:
            last_ms = float(m.time_boot_ms)
            u, v = earth_to_body(m.yaw, lp.vx, lp.vy)
            age = math.inf if changed_ms is None else (last_ms - changed_ms) / 1000.0
            rows.append((last_ms / 1000.0, *cmd, u, v, m.yawspeed, age))
    a = np.array(rows, dtype=float).reshape(-1, 8)
    if len(a) < 10:
        raise NotIdentifiableError(
            f"too few state samples ({len(a)}): the log needs the vehicle's "
            "LOCAL_POSITION_NED and ATTITUDE and the RC_CHANNELS_OVERRIDE sent to it"
        )
    t = a[:, 0]
    nu = a[:, 4:7]
    nu_dot = np.gradient(nu, t, axis=0)
    # The command that acted over (t_k, t_k+1] was recorded at t_k; the central difference
    # mixes both neighbours, so keep only samples well inside a constant stretch.
    return CalibrationData(t, a[:, 1:4], nu, nu_dot, a[:, 7])


def _messages(log: Any) -> list[Any]:
    out: list[Any] = []
    while True:
        m = log.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE", "RC_CHANNELS_OVERRIDE"])
        if m is None:
            return out
        out.append(m)


def hull_force(p: VesselParams, nu: np.ndarray, nu_dot: np.ndarray) -> np.ndarray:
    """M nu_dot + C(nu) nu + D(nu) nu per sample (N x 3)."""
    out = np.empty_like(nu)
    M = np.array(p.mass_matrix())
    for k in range(len(nu)):
        u, v, r = nu[k]
        C = np.array(p.coriolis(u, v, r))
        D = np.array(p.damping(u, v, r))
        out[k] = M @ nu_dot[k] + (C + D) @ nu[k]
    return out


def _basis(channels: np.ndarray, frame: int, expo: float, a: float, r: float) -> np.ndarray:
    """Per-sample per-axis model for force_max = 1 (N x 3, axis order surge, sway, yaw)."""
    F = np.array(FRAMES[frame])
    P = np.linalg.pinv(F)
    tsl = channels[:, [0, 2, 1]]  # throttle, steering, lateral
    o = tsl @ F.T
    o = o / np.maximum(1.0, np.max(np.abs(o), axis=1))[:, None]
    if expo != 0.0:
        o = np.vectorize(lambda x: expo_inverse(float(x), expo))(o)
    w = (1.0 - a) * o + a * o * np.abs(o)
    w = np.where(o < 0, w * r, w)
    g: np.ndarray = w @ P.T  # throttle, steering, lateral
    return np.asarray(g[:, [0, 2, 1]], dtype=float)


def fit(
    data: CalibrationData,
    params: VesselParams,
    *,
    frame_type: int = 2,
    thst_expo: float = 0.0,
    settle_s: float = 2.0,
) -> CalibrationResult:
    """Least-squares thrust mapping (see the module docstring)."""
    keep = data.age >= settle_s
    keep[0] = keep[-1] = False
    if keep.sum() < MIN_SETTLED:
        raise NotIdentifiableError(
            f"only {int(keep.sum())} samples with a command held for {settle_s:g} s (at least "
            f"{MIN_SETTLED} needed): record an excitation run (tools/excite.py, "
            "piecewise-constant commands), not a tracking run"
        )
    tau = hull_force(params, data.nu[keep], data.nu_dot[keep])
    ch = data.channels[keep]
    _check_excitation(ch)
    force_rms = np.sqrt(np.mean(tau**2, axis=0))
    if np.any(force_rms < MIN_FORCE_N):
        axis = _AXES[int(np.argmin(force_rms))]
        raise NotIdentifiableError(
            f"the hull felt no {axis} force (RMS {float(np.min(force_rms)):.2g}): the states do "
            "not respond to the commands (vehicle disarmed, not in MANUAL, or overrides refused?)"
        )
    scale = force_rms

    def solve(a: float, r: float) -> tuple[float, np.ndarray, np.ndarray]:
        g = _basis(ch, frame_type, thst_expo, a, r)
        den = np.sum(g * g, axis=0)
        f = np.where(den > 0, np.sum(g * tau, axis=0) / np.maximum(den, 1e-300), 1.0)
        res = tau - g * f
        cost = float(np.sum((res / scale) ** 2))
        return cost, f, res

    lo_a, hi_a, lo_r, hi_r = 0.0, 1.0, 0.3, 3.0
    best: tuple[float, float, float] = (math.inf, 0.0, 1.0)
    for _ in range(3):
        for a in np.linspace(lo_a, hi_a, 21):
            for r in np.linspace(lo_r, hi_r, 28):
                cost = solve(float(a), float(r))[0]
                if cost < best[0]:
                    best = (cost, float(a), float(r))
        da, dr = (hi_a - lo_a) / 10, (hi_r - lo_r) / 10
        lo_a, hi_a = max(0.0, best[1] - da), min(1.0, best[1] + da)
        lo_r, hi_r = max(0.05, best[2] - dr), best[2] + dr
    _, a, r = best
    _, f, res = solve(a, r)
    rms = np.sqrt(np.mean(res**2, axis=0))
    rel = rms / force_rms
    if np.all(rel < MIN_RELATIVE_RESIDUAL):
        raise NotIdentifiableError(
            "the fit is exact (residual 0): the states are not a real boat's response "
            "(synthesised from the model?); nothing to calibrate against"
        )
    worst = int(np.argmax(rel))
    if rel[worst] > MAX_RELATIVE_RESIDUAL:
        raise NotIdentifiableError(
            f"the {_AXES[worst]} residual is {100 * rel[worst]:.0f} % of the force (at most "
            f"{100 * MAX_RELATIVE_RESIDUAL:.0f} %): the model does not explain the log "
            "(wrong --model, --frame-type or --rc-channels, or disturbances during the run)"
        )
    if not np.all(f > 0):
        axis = _AXES[int(np.argmin(f))]
        raise NotIdentifiableError(
            f"the fitted {axis} force at full command is {float(np.min(f)):.3g} (not > 0): the "
            "commands and the motion disagree (wrong --rc-channels or --frame-type?)"
        )
    cfg = AllocationConfig(
        frame_type=frame_type,
        thst_expo=thst_expo,
        force_max=(float(f[0]), float(f[1]), float(f[2])),
        curve_quadratic=a,
        reverse_ratio=r,
    )
    return CalibrationResult(cfg, (float(rms[0]), float(rms[1]), float(rms[2])), int(keep.sum()))


def _check_excitation(ch: np.ndarray) -> None:
    """Refuse commands that cannot determine force_max, the curve and the reverse ratio."""
    for i, axis in enumerate(_AXES):
        c = ch[:, i]
        rms = float(np.sqrt(np.mean(c**2)))
        levels = len(np.unique(np.round(c, 3)))
        neg, pos = float(np.mean(c < -1e-3)), float(np.mean(c > 1e-3))
        if rms < MIN_COMMAND_RMS or levels < MIN_LEVELS or min(neg, pos) < MIN_SIGN_FRACTION:
            raise NotIdentifiableError(
                f"too little {axis} excitation (command RMS {rms:.2f}, {levels} level(s), "
                f"{100 * neg:.0f} % negative, {100 * pos:.0f} % positive; needed RMS >= "
                f"{MIN_COMMAND_RMS:g}, >= {MIN_LEVELS} levels, >= "
                f"{100 * MIN_SIGN_FRACTION:.0f} % of each sign)"
            )
    gram = ch.T @ ch
    d = np.sqrt(np.diag(gram))
    cond = float(np.linalg.cond(gram / np.outer(d, d)))
    if not cond <= MAX_CONDITION:
        raise NotIdentifiableError(
            f"poorly conditioned: the axes' commands move together (condition number "
            f"{cond:.3g} > {MAX_CONDITION:g}); excite each axis independently"
        )


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(
        prog="asvpilot-calibrate", description="thrust mapping of an omni boat from a tlog"
    )
    ap.add_argument("tlog", help="excitation run (service traffic.tlog or equivalent)")
    ap.add_argument("--model", default="skjetne2004", help="nominal hull model parameter set")
    ap.add_argument("--frame-type", type=int, default=2, help="the autopilot's FRAME_TYPE")
    ap.add_argument("--thst-expo", type=float, default=0.0, help="the autopilot's MOT_THST_EXPO")
    ap.add_argument("--settle", type=float, default=2.0, help="seconds after a command change")
    ap.add_argument(
        "--rc-channels", type=int, nargs=3, default=(3, 4, 1), help="surge, sway, yaw channels"
    )
    ap.add_argument("--out", help="write the encoder.allocation section here (else stdout)")
    args = ap.parse_args(argv)
    bad = _bad_argument(args)
    if bad:
        print(f"error: {bad}", file=sys.stderr)
        return 2
    try:
        params = build_params(ModelConfig(parameters=args.model))
        data = read_tlog(args.tlog, tuple(args.rc_channels))
        res = fit(
            data,
            params,
            frame_type=args.frame_type,
            thst_expo=args.thst_expo,
            settle_s=args.settle,
        )
    except OSError as exc:
        print(f"error: {args.tlog}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except (ValueError, KeyError) as exc:
        text = str(exc).strip("'\"")
        print(f"error: {args.tlog}: {text}", file=sys.stderr)
        return 2
    text = res.yaml()
    if args.out:
        try:
            Path(args.out).write_text(text)
        except OSError as exc:
            print(f"error: --out {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    print(text, end="")
    return 0


def _bad_argument(args: argparse.Namespace) -> str:
    """What is wrong with the command line, before anything is read ('' when nothing)."""
    path = Path(args.tlog)
    if not path.exists():
        return f"{args.tlog}: no such file"
    if not path.is_file():
        return f"{args.tlog}: not a file (a .tlog of the excitation run)"
    if args.model not in PARAMETER_SETS:
        return f"--model: one of {', '.join(sorted(PARAMETER_SETS))}, got {args.model!r}"
    if args.frame_type not in FRAMES:
        return f"--frame-type: one of {sorted(FRAMES)} (an omni FRAME_TYPE), got {args.frame_type}"
    if not (math.isfinite(args.thst_expo) and -1.0 <= args.thst_expo <= 1.0):
        return f"--thst-expo: a number in [-1, 1] (MOT_THST_EXPO), got {args.thst_expo}"
    if not (math.isfinite(args.settle) and args.settle >= 0.0):
        return f"--settle: a number of seconds >= 0, got {args.settle}"
    chans = list(args.rc_channels)
    if not all(1 <= c <= 18 for c in chans) or len(set(chans)) != 3:
        return f"--rc-channels: three different channels 1-18, got {' '.join(map(str, chans))}"
    return ""


if __name__ == "__main__":
    sys.exit(main())
