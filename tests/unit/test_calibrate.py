"""asvpilot-calibrate on an excitation run of the SITL vehicle (tools/excite.py, lockstep,
in process) with known thruster coefficients: the mapping is recovered within 5 %."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from asvpilot.calibrate import main as calibrate_main
from asvpilot_sim.actuators import PropellerParams, omni_full_scale, omnix_layout
from tools.excite import record

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_calibration_recovers_known_coefficients(tmp_path: Path) -> None:
    data = yaml.safe_load((ROOT / "config/scenarios/realistic-circle-thrusters.yaml").read_text())
    data["actuators"]["T_nu"] = [0.0, 0.0]  # thrust independent of advance speed: known exactly
    data["duration"] = 150.0
    scen = tmp_path / "scen.yaml"
    scen.write_text(yaml.safe_dump(data))
    tlog = tmp_path / "excite.tlog"
    record(scen, tlog, duration_s=150.0, seed=3)
    out = tmp_path / "section.yaml"
    assert calibrate_main([str(tlog), "--out", str(out)]) == 0
    got = yaml.safe_load(out.read_text())["encoder"]["allocation"]
    prop = PropellerParams(n_max=data["actuators"]["n_max"], T_nu_fwd=0.0, T_nu_rev=0.0)
    truth = omni_full_scale(omnix_layout(), prop)
    for g, t in zip(got["force_max"], truth, strict=True):
        assert g == pytest.approx(t, rel=0.05)
    assert got["curve_quadratic"] == pytest.approx(1.0, rel=0.05)
    assert got["reverse_ratio"] == pytest.approx(prop.T_nn_rev / prop.T_nn_fwd, rel=0.05)


def test_calibrate_reports_a_bad_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "empty.tlog"
    bad.write_bytes(b"")
    assert calibrate_main([str(bad)]) == 2
    assert "error" in capsys.readouterr().err


# --- what cannot be identified is refused (issue 17) -----------------------------------

from asvpilot.calibrate import (  # noqa: E402
    CalibrationData,
    NotIdentifiableError,
    _basis,
    fit,
)
from asvpilot.model import ModelConfig, build_params  # noqa: E402

PARAMS = build_params(ModelConfig(parameters="skjetne2004"))
TRUE_F = np.array([8.0, 7.5, 4.0])


def _data(ch: np.ndarray, *, noise: float, rng: np.random.Generator) -> CalibrationData:
    """Samples whose hull force is the true mapping of ``ch`` (nu = 0: tau = M nu_dot),
    plus relative noise on nu_dot."""
    n = len(ch)
    tau = _basis(ch, 2, 0.0, 0.5, 1.3) * TRUE_F
    m_inv = np.linalg.inv(np.array(PARAMS.mass_matrix()))
    nu_dot = tau @ m_inv.T
    nu_dot = nu_dot * (1.0 + noise * rng.standard_normal(nu_dot.shape))
    t = np.arange(n) * 0.02
    return CalibrationData(t, ch, np.zeros((n, 3)), nu_dot, np.full(n, 10.0))


def _steps(rng: np.random.Generator, n: int = 3000, hold: int = 150) -> np.ndarray:
    levels = rng.uniform(-0.6, 0.6, (n // hold + 1, 3))
    return np.repeat(levels, hold, axis=0)[:n]


def test_a_noisy_but_well_excited_log_is_fitted() -> None:
    rng = np.random.default_rng(1)
    res = fit(_data(_steps(rng), noise=0.05, rng=rng), PARAMS)
    assert res.config.force_max == pytest.approx(tuple(TRUE_F), rel=0.05)


def test_no_excitation_is_refused() -> None:
    rng = np.random.default_rng(2)
    ch = _steps(rng)
    ch[:, 1] = 0.0  # the sway channel never moved (the tracking tlog: all zero)
    with pytest.raises(NotIdentifiableError, match="too little sway excitation"):
        fit(_data(ch, noise=0.05, rng=rng), PARAMS)


def test_one_signed_excitation_is_refused() -> None:
    rng = np.random.default_rng(3)
    ch = _steps(rng)
    ch[:, 0] = np.abs(ch[:, 0]) + 0.05  # surge only forward: no reverse ratio in it
    with pytest.raises(NotIdentifiableError, match=r"too little surge excitation.*0 % negative"):
        fit(_data(ch, noise=0.05, rng=rng), PARAMS)


def test_axes_that_move_together_are_poorly_conditioned() -> None:
    rng = np.random.default_rng(4)
    ch = _steps(rng)
    ch[:, 1] = ch[:, 0]  # sway commanded exactly as surge
    with pytest.raises(NotIdentifiableError, match="poorly conditioned"):
        fit(_data(ch, noise=0.05, rng=rng), PARAMS)


def test_a_zero_residual_is_refused() -> None:
    rng = np.random.default_rng(5)
    with pytest.raises(NotIdentifiableError, match="residual 0"):
        fit(_data(_steps(rng), noise=0.0, rng=rng), PARAMS)


def test_a_residual_larger_than_half_the_force_is_refused() -> None:
    rng = np.random.default_rng(6)
    d = _data(_steps(rng), noise=0.05, rng=rng)
    shuffled = CalibrationData(d.t, d.channels, d.nu, rng.permutation(d.nu_dot), d.age)
    with pytest.raises(NotIdentifiableError, match=r"residual is \d+ % of the force"):
        fit(shuffled, PARAMS)


def test_a_hull_that_felt_nothing_is_refused() -> None:
    rng = np.random.default_rng(7)
    d = _data(_steps(rng), noise=0.0, rng=rng)
    still = CalibrationData(d.t, d.channels, d.nu, np.zeros_like(d.nu_dot), d.age)
    with pytest.raises(NotIdentifiableError, match="felt no surge force"):
        fit(still, PARAMS)


def test_a_log_without_commands_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's case: a tlog of states with no RC override (all commands 0, 'settled'
    forever) was fitted to force_max [1, 1, 1], residual 0."""
    from pymavlink import mavutil

    from asvpilot.runlog import TlogWriter

    full = tmp_path / "excite.tlog"
    record(ROOT / "config/scenarios/realistic-circle-thrusters.yaml", full, duration_s=20.0)
    log = mavutil.mavlink_connection(str(full), dialect="ardupilotmega")
    stripped = tmp_path / "states-only.tlog"
    w = TlogWriter(stripped)
    while (m := log.recv_match()) is not None:
        if m.get_type() != "RC_CHANNELS_OVERRIDE":
            w.write(m.get_msgbuf(), getattr(m, "_timestamp", None))
    w.close()
    log.close()
    out = tmp_path / "section.yaml"
    assert calibrate_main([str(stripped), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "too little surge excitation" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
