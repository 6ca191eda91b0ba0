"""Issue 18: the default NN at the rates, sensors and references a boat has (offline).

Each case is one deterministic run of a shipped preset; the figures it checks are in
docs/results.md ("Real rates, real sensors") with the command that reproduces them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from asvpilot_sim.scenario import ScenarioConfig, load_scenario, metrics, run_controller

from .conftest import SCENARIOS

TAU = ("tau_u", "tau_v", "tau_r")


def _run(cfg: ScenarioConfig, name: str) -> tuple[dict, np.ndarray]:  # type: ignore[type-arg]
    ctl = next(c for c in cfg.controllers if c.name == name)
    log = run_controller(cfg, ctl)
    m = metrics(log, cfg)
    t = log.column("t")
    ss = t >= cfg.duration / 3.0
    tau = np.column_stack([log.column(c) for c in TAU])[ss]
    return m, tau


@pytest.mark.slow
@pytest.mark.parametrize("rate_hz", [10.0, 20.0, 50.0, 100.0])
def test_default_nn_is_stable_and_smooth_at_every_control_rate(rate_hz: float) -> None:
    """realistic-circle, `type: nn` with only the gains given (nn_default): RMS <= 0.010 m,
    tau TV <= 1.2x the SMC's per axis, and no period-2 limit cycle (before the discrete limit,
    10 Hz gave a +-1.8 N m yaw cycle: a second difference of ~7 N m per step)."""
    cfg = dataclasses.replace(
        load_scenario(SCENARIOS / "realistic-circle.yaml"), control_rate_hz=rate_hz
    )
    nn, tau = _run(cfg, "nn_default")
    smc, _ = _run(cfg, "smc")
    assert not nn["diverged"]
    assert nn["rms_error_norm_ss"] <= 0.010
    for axis in range(3):
        assert nn["tau_tv"][axis] <= 1.2 * smc["tau_tv"][axis], axis
    second = np.sqrt(np.mean(np.diff(tau, n=2, axis=0) ** 2, axis=0))
    assert np.all(second < 1e-3), second


@pytest.mark.slow
def test_default_nn_under_rtk_noise_tracks_with_little_effort() -> None:
    """realism-circle-rtk (pose 2 cm, heading 0.5 deg, velocities 2 cm/s, yaw rate 0.2 deg/s):
    true-state RMS <= 0.010 m, tau TV <= 2 N/s in surge and sway and <= 1 N m/s in yaw."""
    cfg = load_scenario(SCENARIOS / "realism-circle-rtk.yaml")
    assert cfg.estimating  # estimator: auto turns the filter on for noisy sensors
    nn, _ = _run(cfg, "nn")
    assert nn["rms_error_norm_ss"] <= 0.010
    assert nn["tau_tv"][0] <= 2.0 and nn["tau_tv"][1] <= 2.0
    assert nn["tau_tv"][2] <= 1.0


@pytest.mark.slow
def test_default_nn_under_rtk_noise_without_the_estimator_reverses_its_thrusters() -> None:
    """The same run with `estimator: none`: the law sees the raw noise (the issue's 225 N/s)."""
    cfg = load_scenario(SCENARIOS / "realism-circle-rtk.yaml")
    cfg = dataclasses.replace(
        cfg, duration=150.0, estimator=dataclasses.replace(cfg.estimator, type="none")
    )
    assert not cfg.estimating
    nn, _ = _run(cfg, "nn")
    assert nn["tau_tv"][0] > 20.0 and nn["tau_tv"][1] > 20.0


@pytest.mark.slow
def test_lawnmower_behind_the_reference_model_closes_the_gap_to_the_smc() -> None:
    """realistic-lawnmower, `reference: auto` (the model: its corners exceed the boat): the
    default NN within 1.5x of the SMC (against the exact corners it was 2.25x, 0.126 m). Its
    sway effort is not within 1.2x (docs/results.md says so): only the error is checked."""
    cfg = load_scenario(SCENARIOS / "realistic-lawnmower.yaml")
    nn, _ = _run(cfg, "nn_default")
    smc, _ = _run(cfg, "smc")
    assert nn["rms_error_norm_ss"] <= 0.02 and smc["rms_error_norm_ss"] <= 0.02
    assert nn["rms_error_norm_ss"] <= 1.5 * smc["rms_error_norm_ss"]
