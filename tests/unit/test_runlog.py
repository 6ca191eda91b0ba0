"""The end-of-run figures: convergence means staying in the band, and the summary says so."""

from __future__ import annotations

import numpy as np
import pytest

from asvpilot.runlog import COLUMNS, RunningMetrics, summary_lines


def _rows(en: np.ndarray, dt: float) -> list[tuple[float, ...]]:
    out = []
    for k, e in enumerate(en):
        row = [0.0] * len(COLUMNS)
        row[0] = k * dt
        row[COLUMNS.index("e_x")] = float(e)  # error norm = |e_x|
        row[COLUMNS.index("tau_u")] = 1.0
        out.append(tuple(row))
    return out


def _run(en: np.ndarray, dt: float, **kw: float) -> dict[str, object]:
    m = RunningMetrics(dt, **kw)
    for row in _rows(en, dt):
        m.add(row)
    return m.result()


def test_an_overshoot_after_the_first_crossing_is_not_convergence() -> None:
    # the run: crosses 0.1 m at 8.1 s, overshoots to 1.09 m, ends at 12.2 s
    dt = 0.02
    t = np.arange(0.0, 12.2 + dt / 2, dt)
    en = np.where(t < 8.1, 2.0 - 1.9 * t / 8.1, 0.05 + 1.04 * np.sin(np.pi * (t - 8.1) / 4.1))
    en = np.abs(en)
    res = _run(en, dt, converged_m=0.1, hold_s=5.0)
    assert not res["converged"] and res["time_to_converge_s"] is None
    assert res["rms_error_norm_ss"] is None and res["ss_window"] is None
    assert res["peak_error_norm"] == pytest.approx(float(en.max()))
    text = "\n".join(summary_lines({**res, "segment": 1, "segments": 1}, controller="nn"))
    assert "not converged in 12.2 s" in text and "steady state" not in text
    assert "controller nn" in text


def test_convergence_is_the_start_of_the_first_stay_of_hold_s_and_the_steady_state_follows() -> (
    None
):
    dt = 0.1
    # in the band at 2.0-3.0 s (too short), out again, then in from 6.0 s to the end (14 s)
    t = np.arange(0.0, 14.0 + dt / 2, dt)
    en = np.full_like(t, 0.5)
    en[(t > 1.95) & (t < 3.05)] = 0.05
    en[t > 5.95] = 0.02
    en[(t > 9.95) & (t < 10.05)] = 0.09  # inside the band: still the same stay
    res = _run(en, dt, converged_m=0.1, hold_s=4.0)
    assert res["converged"] and res["time_to_converge_s"] == pytest.approx(6.0)
    assert res["ss_window"] == pytest.approx([6.0, 14.0])
    ss = en[t > 5.95]
    assert res["rms_error_norm_ss"] == pytest.approx(float(np.sqrt(np.mean(ss**2))))
    assert res["max_error_norm_ss"] == pytest.approx(0.09)
    text = "\n".join(summary_lines({**res, "segment": 2, "segments": 3}, controller="pid_x"))
    assert "segment 2 of 3, controller pid_x: converged after 6.0 s" in text
    assert "stayed <= 0.1 m for 4 s" in text
    rms = float(np.sqrt((80 * 0.02**2 + 0.09**2) / 81))  # 80 rows at 0.02 m, one at 0.09 m
    assert f"RMS {rms:.4f} m" in text and "max 0.0900 m" in text
    assert "IAE" in text and "m s" in text and "1.00 N" in text


def test_a_stay_that_ends_with_the_segment_before_hold_s_is_not_convergence() -> None:
    dt = 0.1
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    en = np.where(t < 7.0, 1.0, 0.01)  # 3 s in the band at the end, 5 s required
    res = _run(en, dt, converged_m=0.1, hold_s=5.0)
    assert not res["converged"]
    assert res["longest_within_s"] == pytest.approx(2.9, abs=0.11)
    text = "\n".join(summary_lines({**res, "segment": 1, "segments": 1}, controller="nn"))
    assert "at most 2.9 s of the 5 s required" in text or "at most 3.0 s" in text


def test_a_fixed_steady_state_start_still_reports_convergence_separately() -> None:
    dt = 0.1
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    en = np.where(t < 3.0, 1.0, 0.01)
    res = _run(en, dt, converged_m=0.1, hold_s=2.0, ss_start_s=1.0)
    assert res["ss_window"] == pytest.approx([1.0, 10.0])
    assert res["time_to_converge_s"] == pytest.approx(3.0)
