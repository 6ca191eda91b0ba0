"""Cybership II plant: integration accuracy, physics, limits, divergence detection."""

import dataclasses
import math

import numpy as np
import pytest

from asvpilot.control.base import Saturation
from asvpilot.model import PARAMETER_SETS, DampingTerm, ModelConfig, build_params
from asvpilot_sim.disturbance import CurrentConfig, OceanCurrent
from asvpilot_sim.plant import Cybership2, DivergenceError

P = PARAMETER_SETS["skjetne2004"]


def _final(rate: float) -> np.ndarray:
    plant = Cybership2(P, physics_rate_hz=rate, stiffness_guard=False)
    plant.reset((0.0, 0.0, 0.3), (0.5, 0.1, 0.2))
    for _ in range(100):
        plant.advance((6.0, 1.0, 0.5), 0.01)
    return np.array(plant.eta + plant.nu)


def test_rk4_is_fourth_order() -> None:
    exact = _final(32000.0)
    e1 = np.abs(_final(200.0) - exact).max()
    e2 = np.abs(_final(400.0) - exact).max()
    assert 12.0 < e1 / e2 < 20.0  # 2^4 = 16


def test_steady_surge_speed_balances_damping() -> None:
    """Constant surge force X: u settles where d11(u) u = X (eq. (7), no sway/yaw)."""
    plant = Cybership2(P)
    plant.reset((0.0, 0.0, 0.0))
    for _ in range(6000):
        plant.advance((8.0, 0.0, 0.0), 0.01)
    u = plant.u
    assert P.d11.at(u, 0.0, 0.0) * u == pytest.approx(8.0, rel=1e-6)
    assert 0.9 < u < 1.1  # "holding 1 m/s needs ~8 N" (paper-notes)


def test_disturbance_sign_is_the_papers() -> None:
    """M nu_dot + C nu + D nu = tau - tau_d: a positive surge tau_d slows the vessel."""
    from asvpilot_sim.disturbance import ConstantDisturbanceConfig, build_disturbance

    d = build_disturbance([ConstantDisturbanceConfig(type="constant", tau_d=(2.0, 0.0, 0.0))])
    a, b = Cybership2(P), Cybership2(P, disturbance=d)
    for plant in (a, b):
        plant.reset((0.0, 0.0, 0.0))
        for _ in range(3000):
            plant.advance((8.0, 0.0, 0.0), 0.01)
    assert b.u < a.u
    assert P.d11.at(b.u, 0, 0) * b.u == pytest.approx(6.0, rel=1e-4)


def test_vessel_drifts_with_the_current() -> None:
    """Without thrust, the vessel ends up moving with the water (relative velocity -> 0)."""
    cur = OceanCurrent(CurrentConfig(velocity_ned=(0.2, -0.1)))
    plant = Cybership2(P, current=cur)
    plant.reset((0.0, 0.0, 0.7))
    for _ in range(20000):
        plant.advance((0.0, 0.0, 0.0), 0.01)
    c, s = math.cos(plant.psi), math.sin(plant.psi)
    vn, ve = c * plant.u - s * plant.v, s * plant.u + c * plant.v
    assert vn == pytest.approx(0.2, abs=2e-3) and ve == pytest.approx(-0.1, abs=2e-3)


def test_actuator_limits_applied() -> None:
    plant = Cybership2(P, saturation=Saturation(tau_min=(-4, -4, -2.5), tau_max=(8, 4, 2.5)))
    plant.reset((0.0, 0.0, 0.0))
    step = plant.advance((100.0, -100.0, 7.0), 0.01)
    assert step.tau == (8.0, -4.0, 2.5)


def test_divergence_is_reported_not_nan() -> None:
    plant = Cybership2(P, max_substeps=50)
    plant.reset((0.0, 0.0, 0.0))
    with pytest.raises(DivergenceError, match="diverged at t="):
        for _ in range(1000):
            plant.advance((1e7, 1e7, 1e6), 0.01)
    with pytest.raises(DivergenceError, match="non-finite force"):
        plant.advance((math.nan, 0.0, 0.0), 0.01)


def test_stiffness_guard_adds_substeps_when_needed() -> None:
    guarded = Cybership2(P, physics_rate_hz=100.0)
    plain = Cybership2(P, physics_rate_hz=100.0, stiffness_guard=False, max_speed=1e9)
    for plant in (guarded, plain):
        plant.reset((0.0, 0.0, 0.0), (40.0, 0.0, 0.0))
    step = guarded.advance((0.0, 0.0, 0.0), 0.01)
    assert step.substeps > 1
    assert 0.0 < guarded.u < 40.0  # decelerated smoothly
    with pytest.raises(DivergenceError):  # one RK4 step of 10 ms at 40 m/s is unstable
        for _ in range(5):
            plain.advance((0.0, 0.0, 0.0), 0.01)


def test_model_config_scaling_and_overrides() -> None:
    p = build_params(
        ModelConfig(
            mass_scale=1.3, damping_scale=0.5, overrides={"m33": 4.0, "d11": DampingTerm(1.0, 2.0)}
        )
    )
    assert p.m11 == pytest.approx(25.8 * 1.3) and p.m33 == 4.0
    assert p.d22.c_v == pytest.approx(36.47287 * 0.5)
    assert p.d11 == DampingTerm(1.0, 2.0)


@pytest.mark.parametrize("name", [*sorted(PARAMETER_SETS), "every-term"])
def test_plant_equations_are_the_models(name: str) -> None:
    """The plant's hand-expanded right-hand side equals M^-1 (tau - tau_d - C(nu) nu - D(nu) nu)
    built from asvpilot.model's matrices (written once as matrices, once expanded); also for
    a hull whose every damping coefficient is non-zero (the compiled right-hand side leaves
    zero terms out, so the shipped sets alone would not exercise every term)."""
    from asvpilot_sim.plant import make_derivative

    if name == "every-term":
        base = PARAMETER_SETS["skjetne2004"]
        terms = [DampingTerm(0.5 + k, 0.3 * k, 0.2, 0.7 - 0.1 * k, 0.4) for k in range(5)]
        p = dataclasses.replace(
            base, d11=terms[0], d22=terms[1], d23=terms[2], d32=terms[3], d33=terms[4]
        )
    else:
        p = PARAMETER_SETS[name].scaled(mass=1.1, damping=0.9)
    tau_d = (0.3, -0.2, 0.05)
    f = make_derivative(p, lambda t, u, v, r: tau_d, None)
    rng = np.random.default_rng(5)
    for _ in range(200):
        nu = tuple(float(x) for x in rng.normal(scale=(1.0, 0.5, 0.5)))
        tau = tuple(float(x) for x in rng.normal(scale=(5.0, 3.0, 2.0)))
        psi = float(rng.uniform(-3, 3))
        got = f(0.0, 0.0, 0.0, psi, *nu, *tau)
        want = p.acceleration(nu, tuple(tau[i] - tau_d[i] for i in range(3)))  # type: ignore[arg-type]
        assert np.allclose(got[3:], want, rtol=1e-12, atol=1e-12)
        c, s = math.cos(psi), math.sin(psi)
        assert np.allclose(got[:3], (c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]))
