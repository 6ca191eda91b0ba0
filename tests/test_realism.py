"""Issue 18: the default NN at the rates, sensors and references a boat has (offline).

Each case is one deterministic run of a shipped preset; the figures it checks are in
docs/results.md ("Real rates, real sensors") with the command that reproduces them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from asvpilot.refmodel import ReferenceModel
from asvpilot_sim.scenario import (
    ScenarioConfig,
    load_scenario,
    metrics,
    run_controller,
    scenario_reference,
)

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
def test_default_nn_weights_do_not_drift_under_rtk_noise() -> None:
    """realism-circle-rtk-long (the RTK noise, 2000 s, behind the estimator): the default
    learning law (e-modification, deviations item 28) keeps ||W|| growth below 5 % from 1000
    to 2000 s; the paper's (38) in the same scenario grows by more (measured +5.4 %: W walks
    along the direction in which u_c and the constant bias are collinear on a circle;
    docs/results.md "Does W drift under noise?")."""
    cfg = load_scenario(SCENARIOS / "realism-circle-rtk-long.yaml")
    nn = next(c for c in cfg.controllers if c.name == "nn")
    paper = dataclasses.replace(nn, name="paper38", learning_law="paper38")
    growth = []
    for ctl in (nn, paper):
        log = run_controller(cfg, ctl)
        t, w = log.column("t"), log.column("w_norm")
        w1, w2 = (float(w[np.argmin(abs(t - x))]) for x in (1000.0, 2000.0))
        growth.append((w2 - w1) / w1)
        m = metrics(log, cfg)
        assert not m["diverged"]
        assert m["rms_error_norm_ss"] <= 0.010
    assert growth[0] < 0.05, growth
    assert growth[1] > 0.05, growth


def _reference_within_its_limits(cfg: ScenarioConfig) -> None:
    """The reference the controllers were given is the model's, inside its limits over the
    run (1 % on the yaw rate between internal steps, as tests/unit/test_refmodel.py)."""
    ref = scenario_reference(cfg)
    assert isinstance(ref, ReferenceModel)
    lim = ref.limits
    for k in range(round(cfg.duration / 0.05) + 1):
        r = ref.reference(k * 0.05)
        assert abs(r.r_d) <= 1.01 * lim.r_max
        assert abs(r.u_d) <= 1.001 * lim.u_max


@pytest.mark.slow
@pytest.mark.parametrize(
    ("preset", "nn_name"), [("realistic-lawnmower", "nn_default"), ("realism-square", "nn")]
)
def test_abrupt_references_default_nn_against_both_smcs(preset: str, nn_name: str) -> None:
    """Issue 18, abrupt references (docs/results.md "Abrupt references"): behind the reference
    model, the default NN (with the inertia and damping feed-forwards, deviations items 26,
    27) is within 1.5x of the preset SMC (boundary layer 0.05) and of the SMC with boundary
    layer 0.01, with <= 1.2x the tau TV of each on every axis. Before item 26 the NN's sway
    TV on the lawnmower was 1.81x the SMC's and the square 2.2x the preset SMC's RMS; before
    item 27 the square was 1.61x `smc_bl01`'s RMS."""
    cfg = load_scenario(SCENARIOS / f"{preset}.yaml")
    _reference_within_its_limits(cfg)
    nn, _ = _run(cfg, nn_name)
    for smc_name in ("smc", "smc_bl01"):
        smc, _ = _run(cfg, smc_name)
        assert nn["rms_error_norm_ss"] <= 1.5 * smc["rms_error_norm_ss"], smc_name
        for axis in range(3):
            assert nn["tau_tv"][axis] <= 1.2 * smc["tau_tv"][axis], (smc_name, axis)


@pytest.mark.slow
def test_the_square_needs_the_damping_feedforward_and_survives_a_wrong_nominal() -> None:
    """The cause, as a test: without `damping_feedforward` (W's damping weights learned only
    where the corners excite them) the square misses `smc_bl01` by > 1.5x (measured 1.61x);
    with the nominal damping 30 % low (`damping_nominal: {damping_scale: 0.7}`) it still
    meets 1.5x (measured 0.68x)."""
    cfg = load_scenario(SCENARIOS / "realism-square.yaml")
    base = next(c for c in cfg.controllers if c.name == "nn")
    off = dataclasses.replace(base, name="nn_off", damping_feedforward=False)
    low = dataclasses.replace(
        base,
        name="nn_low",
        damping_nominal=dataclasses.replace(base.damping_nominal, damping_scale=0.7),
    )
    cfg = dataclasses.replace(cfg, controllers=(*cfg.controllers, off, low))
    smc, _ = _run(cfg, "smc_bl01")
    nn_off, _ = _run(cfg, "nn_off")
    nn_low, _ = _run(cfg, "nn_low")
    assert nn_off["rms_error_norm_ss"] > 1.5 * smc["rms_error_norm_ss"]
    assert nn_low["rms_error_norm_ss"] <= 1.5 * smc["rms_error_norm_ss"]


@pytest.mark.slow
def test_without_the_feedforwards_the_lawnmower_costs_sway_effort() -> None:
    """The cause, as a test: `inertia_feedforward: false` and `damping_feedforward: false`
    (W's inertia and damping weights must be learned from straight legs that do not excite
    them) needs > 1.5x the SMC's sway TV in the corners (measured 1.82x) and is > 2x less
    accurate than with them (0.0102 vs 0.00142 m). Either one alone removes most of it
    (inertia only: 0.00361 m, damping only: 0.00271 m, sway TV 0.99x / 1.02x the SMC's)."""
    cfg = load_scenario(SCENARIOS / "realistic-lawnmower.yaml")
    base = next(c for c in cfg.controllers if c.name == "nn_default")
    off = dataclasses.replace(
        base, name="nn_off", inertia_feedforward=False, damping_feedforward=False
    )
    cfg = dataclasses.replace(cfg, controllers=(*cfg.controllers, off))
    nn, _ = _run(cfg, "nn_default")
    nn_off, _ = _run(cfg, "nn_off")
    smc, _ = _run(cfg, "smc")
    assert nn_off["tau_tv"][1] > 1.5 * smc["tau_tv"][1]
    assert nn_off["rms_error_norm_ss"] > 2.0 * nn["rms_error_norm_ss"]
