"""Run logs shared by the offline runner and the service: named CSV columns, the summary
metrics of the paper's comparison, and a .tlog writer for MAVLink traffic.

The service's writers are **best-effort** and bounded: rows go to disk as they come (nothing
is kept in memory), metrics are running statistics (:class:`RunningMetrics`), and a write
that fails (disk full, unwritable directory, closed pipe) disables that writer and reports
one warning through ``on_error``; it never raises into the control loop."""

from __future__ import annotations

import contextlib
import csv
import json
import math
import struct
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from asvpilot.frames import wrap_pi
from asvpilot.metrics import TrackingMetrics, error_norm, window_mask

__all__ = [
    "COLUMNS",
    "ESTIMATE_COLUMNS",
    "MEASURED_COLUMNS",
    "NO_ESTIMATE",
    "SEGMENT_COLUMNS",
    "CsvLog",
    "RunningMetrics",
    "TlogWriter",
    "error_norm",
    "run_row",
    "summary_lines",
    "summary_metrics",
    "write_metrics",
]

#: CSV columns of a run (earth-frame errors, heading wrapped; tau commanded and applied).
COLUMNS = (
    "t",
    "x",
    "y",
    "psi",
    "u",
    "v",
    "r",
    "x_d",
    "y_d",
    "psi_d",
    "e_x",
    "e_y",
    "e_psi",
    "tau_cmd_u",
    "tau_cmd_v",
    "tau_cmd_r",
    "tau_u",
    "tau_v",
    "tau_r",
    "w_norm",
)


#: The state estimate the controller was given behind the state estimator
#: (:mod:`asvpilot.estimation`): (eta_hat, nu_hat), beside the measurement the row's x..r hold
#: in the service (the pose received) and the truth they hold offline.
ESTIMATE_COLUMNS = ("x_hat", "y_hat", "psi_hat", "u_hat", "v_hat", "r_hat")

#: What the sensors reported (the offline runner with ``sensors:``, where x..r are the truth).
MEASURED_COLUMNS = ("x_meas", "y_meas", "psi_meas", "u_meas", "v_meas", "r_meas")

#: The estimate columns of a row without an estimator (the controller took the measurement).
NO_ESTIMATE = (math.nan,) * len(ESTIMATE_COLUMNS)

#: The service's CSV: :data:`COLUMNS`, the tracking segment (1, 2, ... : each entry to
#: TRACKING starts one; ``t`` is the trajectory time inside it), then the estimate
#: (:data:`ESTIMATE_COLUMNS`; ``nan`` when no estimator runs, so that the file has the same
#: columns whatever the configuration).
SEGMENT_COLUMNS = (*COLUMNS, "segment", *ESTIMATE_COLUMNS)

_E = (COLUMNS.index("e_x"), COLUMNS.index("e_y"), COLUMNS.index("e_psi"))
_TAU = (COLUMNS.index("tau_u"), COLUMNS.index("tau_v"), COLUMNS.index("tau_r"))


def run_row(
    t: float, eta: Any, nu: Any, ref: Any, tau_cmd: Any, tau: Any, w_norm: float
) -> tuple[float, ...]:
    """One row in :data:`COLUMNS` order (earth-frame errors, heading error wrapped)."""
    return (
        t, eta[0], eta[1], eta[2], nu[0], nu[1], nu[2], ref.x_d, ref.y_d, ref.psi_d,
        eta[0] - ref.x_d, eta[1] - ref.y_d, wrap_pi(eta[2] - ref.psi_d),
        tau_cmd[0], tau_cmd[1], tau_cmd[2], tau[0], tau[1], tau[2], w_norm,
    )  # fmt: skip


_SCALARS = ("rms_error_norm_ss", "max_error_norm_ss", "peak_error_norm", "iae")


def summary_metrics(data: np.ndarray, dt: float, window: tuple[float, float]) -> dict[str, Any]:
    """Figures over a run's rows (``COLUMNS`` order), as defined in :mod:`asvpilot.metrics`:
    error norm (41) RMS/max over the steady-state ``window``, peak and IAE (rectangle rule,
    step ``dt``) over the run, the largest applied |tau| per axis, and the control effort
    over the window per axis: ``tau_tv`` (total variation of the applied tau per second,
    sum |tau_k+1 - tau_k| / T) and ``tau_rms``."""
    t = data[:, 0]
    en = error_norm(*(data[:, COLUMNS.index(c)] for c in ("e_x", "e_y", "e_psi")))
    tau = data[:, list(_TAU)]
    acc = TrackingMetrics(1, dt)
    acc.add(slice(None), t, en[:, None], tau[:, :, None], window_mask(t, window), last=True)
    res = acc.result()
    out: dict[str, Any] = {k: float(res[k][0]) for k in _SCALARS}
    for k in ("max_abs_tau", "tau_tv", "tau_rms"):
        out[k] = [float(x) for x in res[k][:, 0]]
    return out


#: How long the error norm must stay within the band before a segment counts as converged.
CONVERGED_HOLD_S = 5.0


class _Window:
    """Running figures of the error norm and the applied tau over a window of rows."""

    def __init__(self, t0: float) -> None:
        self.t0 = t0
        self.t_last = t0
        self.n = 0
        self.sq = 0.0
        self.max = 0.0
        self.tau_prev: list[float] | None = None
        self.tv = [0.0, 0.0, 0.0]
        self.tau_sq = [0.0, 0.0, 0.0]

    def add(self, t: float, en: float, tau: list[float]) -> None:
        self.t_last = t
        self.n += 1
        self.sq += en * en
        self.max = max(self.max, en)
        for i in range(3):
            self.tau_sq[i] += tau[i] * tau[i]
            if self.tau_prev is not None:
                self.tv[i] += abs(tau[i] - self.tau_prev[i])
        self.tau_prev = tau


class RunningMetrics:
    """The figures of :func:`summary_metrics` for one tracking segment, accumulated row by
    row in constant memory, with convergence reported apart from steady state.

    Convergence: the segment has converged at time t_c when the error norm (41) is
    ``<= converged_m`` at t_c and **stays** there for at least ``hold_s`` (trajectory time);
    ``time_to_converge_s`` is t_c from the segment's start. An error that dips into the band
    and leaves it again before ``hold_s`` is a transient, not convergence.

    Steady-state window: from ``ss_start_s`` (trajectory time) when it is given, else from
    t_c; it ends at the last row. A segment that never converged (and has no ``ss_start_s``)
    has no steady-state figures (None), never a transient passed off as steady state.
    """

    def __init__(
        self,
        dt: float,
        *,
        converged_m: float = 0.1,
        ss_start_s: float | None = None,
        hold_s: float = CONVERGED_HOLD_S,
    ):
        self.dt = dt
        self.converged_m = converged_m
        self.ss_start_s = ss_start_s
        self.hold_s = hold_s
        self.rows = 0
        self.t_first = math.nan
        self.t_last = math.nan
        self.t_converged: float | None = None
        self.peak = 0.0
        self.iae = 0.0
        self._prev_en: float | None = None
        self.max_abs_tau = [0.0, 0.0, 0.0]
        self._ss: _Window | None = None  # the steady-state window, once it has started
        self._inside: _Window | None = None  # since the error last entered the band
        self.longest_inside_s = 0.0

    @property
    def ss_t0(self) -> float | None:
        return None if self._ss is None else self._ss.t0

    def add(self, row: Sequence[float]) -> None:
        t = row[0]
        en = math.sqrt(row[_E[0]] ** 2 + row[_E[1]] ** 2 + row[_E[2]] ** 2)
        tau = [row[c] for c in _TAU]
        if self.rows == 0:
            self.t_first = t
        self.rows += 1
        self.t_last = t
        if self._prev_en is not None:
            self.iae += self._prev_en * self.dt
        self._prev_en = en
        self.peak = max(self.peak, en)
        for i in range(3):
            self.max_abs_tau[i] = max(self.max_abs_tau[i], abs(tau[i]))
        if self.ss_start_s is not None and self._ss is None and t >= self.ss_start_s - 1e-9:
            self._ss = _Window(t)
        if self._ss is not None:
            self._ss.add(t, en, tau)
        if self.t_converged is not None:
            return
        # convergence candidate: the rows since the error entered the band, kept as a
        # window so that, once it has held for hold_s, it becomes the steady state
        if en <= self.converged_m:
            if self._inside is None:
                self._inside = _Window(t)
            self._inside.add(t, en, tau)
            held = t - self._inside.t0
            self.longest_inside_s = max(self.longest_inside_s, held)
            if held >= self.hold_s - 1e-9:
                self.t_converged = self._inside.t0
                if self._ss is None:
                    self._ss = self._inside
                self._inside = None
        else:
            self._inside = None

    def result(self) -> dict[str, Any]:
        """Same keys as :func:`summary_metrics`, plus convergence and the window used."""
        w = self._ss
        ss = w is not None and w.n > 0
        span = w.t_last - w.t0 if w is not None else 0.0
        return {
            "rms_error_norm_ss": math.sqrt(w.sq / w.n) if w is not None and ss else None,
            "max_error_norm_ss": w.max if w is not None and ss else None,
            "peak_error_norm": self.peak,
            "iae": self.iae,
            "max_abs_tau": list(self.max_abs_tau),
            "ss_window": [w.t0, w.t_last] if w is not None and ss else None,
            "tau_tv": (
                ([x / span for x in w.tv] if span > 0.0 else [0.0, 0.0, 0.0])
                if w is not None and ss
                else None
            ),
            "tau_rms": [math.sqrt(x / w.n) for x in w.tau_sq] if w is not None and ss else None,
            "ss_rule": (
                f"from t = {self.ss_start_s:g} s"
                if self.ss_start_s is not None
                else f"from when the error norm stayed <= {self.converged_m:g} m for "
                f"{self.hold_s:g} s"
            ),
            "converged_m": self.converged_m,
            "converged_hold_s": self.hold_s,
            "time_to_converge_s": (
                None if self.t_converged is None else self.t_converged - self.t_first
            ),
            "converged": self.t_converged is not None,
            "longest_within_s": (
                self.hold_s if self.t_converged is not None else self.longest_inside_s
            ),
            "steps": self.rows,
            "duration_s": 0.0 if self.rows == 0 else self.t_last - self.t_first,
        }


#: Units of the summary figures (error norm (41) mixes m and rad, like the paper's).
_TAU_UNITS = ("N", "N", "N m")


def summary_lines(s: dict[str, Any], *, controller: str) -> list[str]:
    """The end-of-run summary of one segment's :meth:`RunningMetrics.result` (plus
    ``segment`` / ``segments``), with units and the controller's name."""
    band, hold = s.get("converged_m", 0.1), s.get("converged_hold_s", CONVERGED_HOLD_S)
    seg = f"segment {s.get('segment', 1)} of {s.get('segments', 1)}, controller {controller}: "
    conv = s.get("time_to_converge_s")
    if conv is not None:
        head = f"converged after {conv:.1f} s (error norm (41) stayed <= {band:g} m for {hold:g} s)"
    else:
        head = (
            f"not converged in {s['duration_s']:.1f} s (error norm (41) within {band:g} m "
            f"for at most {s.get('longest_within_s', 0.0):.1f} s of the {hold:g} s required)"
        )
    lines = [
        "  " + seg + head,
        f"  peak error norm {s['peak_error_norm']:.3f} m, IAE {s['iae']:.2f} m s, max |tau| "
        + ", ".join(f"{x:.2f} {u}" for x, u in zip(s["max_abs_tau"], _TAU_UNITS, strict=True)),
    ]
    if s.get("rms_error_norm_ss") is not None:
        w = s["ss_window"]
        lines.append(
            f"  steady state {w[0]:.1f}-{w[1]:.1f} s ({s['ss_rule']}): error norm RMS "
            f"{s['rms_error_norm_ss']:.4f} m, max {s['max_error_norm_ss']:.4f} m"
        )
    return lines


def _disable(log: Any, exc: OSError, what: str) -> None:
    """Best-effort logs: close ``log``'s file, remember why, tell ``on_error`` once."""
    log.failed = f"{log.path}: {exc.strerror or exc}"
    fh, log._fh = log._fh, None
    if fh is not None:
        with contextlib.suppress(OSError):
            fh.close()
    if log.on_error is not None:
        log.on_error(f"{what} disabled: {log.failed}")


class CsvLog:
    """Rows written as they come (flushed every ``flush_s``); nothing is kept in memory.

    Best-effort: the first failing write (or a directory that cannot be created) closes the
    log and calls ``on_error`` once with the reason; later rows are dropped.
    """

    def __init__(
        self,
        path: Path,
        flush_s: float = 1.0,
        *,
        columns: Sequence[str] = COLUMNS,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.path = path
        self.on_error = on_error
        self.failed = ""
        self.written = 0
        self._flush_s = flush_s
        self._last_flush = time.monotonic()
        self._fh: IO[str] | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(path, "w", newline="")  # noqa: SIM115 - closed in close()
            self._w = csv.writer(self._fh)
            self._w.writerow(columns)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        _disable(self, exc, "logging")

    def append(self, row: Sequence[float]) -> None:
        if self._fh is None:
            return
        try:
            self._w.writerow([f"{x:.12g}" for x in row])
            self.written += 1
            now = time.monotonic()
            if now - self._last_flush > self._flush_s:
                self._fh.flush()
                self._last_flush = now
        except OSError as exc:
            self._fail(exc)

    def close(self) -> None:
        fh, self._fh = self._fh, None
        if fh is not None:
            try:
                fh.close()
            except OSError as exc:
                self._fh = None
                self.failed = f"{self.path}: {exc.strerror or exc}"


class TlogWriter:
    """MAVLink telemetry log: each packet prefixed by a big-endian uint64 of microseconds
    since the Unix epoch (the format pymavlink's ``mavlogdump.py`` and MAVProxy read)."""

    def __init__(self, path: Path, *, on_error: Callable[[str], None] | None = None) -> None:
        self.path = path
        self.on_error = on_error
        self.packets = 0
        self.failed = ""
        self._fh: IO[bytes] | None = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        _disable(self, exc, "tlog")

    def write(self, data: bytes, t_unix: float | None = None) -> None:
        if self._fh is None:
            return
        us = int((time.time() if t_unix is None else t_unix) * 1e6)
        try:
            self._fh.write(struct.pack(">Q", us) + data)
        except OSError as exc:
            self._fail(exc)
            return
        self.packets += 1

    def close(self) -> None:
        fh, self._fh = self._fh, None
        if fh is not None:
            try:
                fh.close()
            except OSError as exc:
                self.failed = f"{self.path}: {exc.strerror or exc}"


def write_metrics(path: Path, metrics: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(metrics, indent=2) + "\n")
