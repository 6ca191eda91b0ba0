"""The tracking figures of the paper's comparison, defined once over arrays.

:class:`TrackingMetrics` accumulates, for ``n`` runs at once, blocks of rows (``k`` rows of
``m`` of the runs): the offline runner's :func:`asvpilot.runlog.summary_metrics` feeds a
whole run as one block (``m = 1``), the batch simulator feeds one control step of every
vessel still running (``k = 1``). The figures:

- error norm (41) ``sqrt(x_e^2 + y_e^2 + psi_e^2)`` (heading error wrapped; m and rad mixed,
  as in the paper): RMS and maximum over the steady-state window, peak over the run, IAE
  (rectangle rule with the control period, every row but the run's last);
- the applied force: largest ``|tau|`` per axis over the run, and over the window its RMS
  and total variation per second (``sum |tau_k+1 - tau_k| / T``, T the window's span).

The service's :class:`asvpilot.runlog.RunningMetrics` (one scalar row per tick, a window
that starts at convergence) keeps its own scalar arithmetic of the same formulas.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["METRIC_UNITS", "TrackingMetrics", "error_norm", "window_mask"]

Arr = np.ndarray[Any, Any]

#: Unit of each figure (error norm (41) mixes m and rad; per axis: surge, sway, yaw).
METRIC_UNITS = {
    "rms_error_norm_ss": "m",
    "max_error_norm_ss": "m",
    "peak_error_norm": "m",
    "iae": "m s",
    "max_abs_tau": "N, N, N m",
    "tau_tv": "N/s, N/s, N m/s",
    "tau_rms": "N, N, N m",
}


def error_norm(e_x: Arr, e_y: Arr, e_psi: Arr) -> Arr:
    """Error norm (41): sqrt(x_e^2 + y_e^2 + psi_e^2) (heading error already wrapped)."""
    norm: Arr = np.sqrt(e_x * e_x + e_y * e_y + e_psi * e_psi)
    return norm


def window_mask(t: Arr, window: tuple[float, float]) -> Arr:
    """Rows of times ``t`` inside the steady-state window (1e-9 s tolerance); every row
    when none is."""
    sel: Arr = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if not sel.any():
        sel = np.ones_like(t, dtype=bool)
    return sel


class TrackingMetrics:
    """Running figures of ``n`` runs sharing a control period ``dt`` and a window."""

    def __init__(self, n: int, dt: float) -> None:
        self.dt = dt
        self.sum_sq = np.zeros(n)
        self.n_win = np.zeros(n)
        self.max_ss = np.full(n, -math.inf)
        self.peak = np.full(n, -math.inf)
        self.iae = np.zeros(n)
        self.max_tau = np.full((3, n), -math.inf)
        self.tau_sq = np.zeros((3, n))
        self.tv = np.zeros((3, n))
        self.prev_tau = np.full((3, n), math.nan)  # last windowed tau of each run
        self.started = False  # a windowed row was seen (then every running run has one)
        self.t_win = [math.inf, -math.inf]  # first and last windowed time seen

    def add(self, idx: Any, t: Arr, en: Arr, tau: Arr, window: Arr, last: bool) -> None:
        """Rows at times ``t`` (k,) of runs ``idx`` (m of them; a slice for all): error
        norms ``en`` (k, m), applied force ``tau`` (k, 3, m), ``window`` (k,) the rows in the
        steady-state window; ``last``: the block ends the run (its final row is not
        integrated). The window is the same for every run, so runs start it together."""
        if en.shape[0] == 1:  # the batch's case: one control step, 1-D arithmetic
            self._add_row(idx, float(t[0]), en[0], tau[0], bool(window[0]), last)
            return
        self.peak[idx] = np.maximum(self.peak[idx], en.max(axis=0))
        integrated = en[:-1] if last else en
        if integrated.shape[0]:
            self.iae[idx] += integrated.sum(axis=0)
        self.max_tau[:, idx] = np.maximum(self.max_tau[:, idx], np.abs(tau).max(axis=0))
        if not window.any():
            return
        ew, tw, tt = en[window], tau[window], t[window]
        self._window_times(float(tt[0]), float(tt[-1]))
        self.sum_sq[idx] += (ew * ew).sum(axis=0)
        self.n_win[idx] += ew.shape[0]
        self.max_ss[idx] = np.maximum(self.max_ss[idx], ew.max(axis=0))
        self.tau_sq[:, idx] += (tw * tw).sum(axis=0)
        steps = np.abs(np.diff(tw, axis=0)).sum(axis=0) if tw.shape[0] > 1 else 0.0
        if self.started:
            steps = steps + np.abs(tw[0] - self.prev_tau[:, idx])
        self.tv[:, idx] += steps
        self.prev_tau[:, idx] = tw[-1]
        self.started = True

    def _add_row(self, idx: Any, t: float, en: Arr, tau: Arr, window: bool, last: bool) -> None:
        if isinstance(idx, slice) and idx == slice(None):
            self._add_row_all(t, en, tau, window, last)
            return
        self.peak[idx] = np.maximum(self.peak[idx], en)
        if not last:
            self.iae[idx] += en
        self.max_tau[:, idx] = np.maximum(self.max_tau[:, idx], np.abs(tau))
        if not window:
            return
        self._window_times(t, t)
        self.sum_sq[idx] += en * en
        self.n_win[idx] += 1.0
        self.max_ss[idx] = np.maximum(self.max_ss[idx], en)
        self.tau_sq[:, idx] += tau * tau
        if self.started:
            self.tv[:, idx] += np.abs(tau - self.prev_tau[:, idx])
        self.prev_tau[:, idx] = tau
        self.started = True

    def _add_row_all(self, t: float, en: Arr, tau: Arr, window: bool, last: bool) -> None:
        """:meth:`_add_row` for every run: the same arithmetic, in place."""
        np.maximum(self.peak, en, out=self.peak)
        if not last:
            self.iae += en
        np.maximum(self.max_tau, np.abs(tau), out=self.max_tau)
        if not window:
            return
        self._window_times(t, t)
        self.sum_sq += en * en
        self.n_win += 1.0
        np.maximum(self.max_ss, en, out=self.max_ss)
        self.tau_sq += tau * tau
        if self.started:
            self.tv += np.abs(tau - self.prev_tau)
        self.prev_tau[...] = tau
        self.started = True

    def _window_times(self, first: float, last: float) -> None:
        self.t_win[0] = min(self.t_win[0], first)
        self.t_win[1] = max(self.t_win[1], last)

    def result(self) -> dict[str, Arr]:
        """Per run: ``rms_error_norm_ss``, ``max_error_norm_ss``, ``peak_error_norm``,
        ``iae`` (n,), and ``max_abs_tau``, ``tau_tv``, ``tau_rms`` (3, n)."""
        span = self.t_win[1] - self.t_win[0]
        nw = np.maximum(self.n_win, 1.0)
        return {
            "rms_error_norm_ss": np.sqrt(self.sum_sq / nw),
            "max_error_norm_ss": self.max_ss,
            "peak_error_norm": self.peak,
            "iae": self.iae * self.dt,
            "max_abs_tau": self.max_tau,
            "tau_tv": self.tv / span if span > 0.0 else np.zeros_like(self.tv),
            "tau_rms": np.sqrt(self.tau_sq / nw),
        }
