"""Thruster-level actuator models (sim/asvpilot_sim/actuators.py)."""

from __future__ import annotations

import math

import pytest

from asvpilot_sim.actuators import (
    ChannelDriven,
    Cybership2Actuators,
    OmniBoat,
    Propeller,
    PropellerParams,
    omni_full_scale,
    omnix_layout,
)
from asvpilot_sim.mixer import MixerParams, OmniMixer

P = PropellerParams()


def test_thrust_formula_forward_and_reverse_coefficients() -> None:
    n, u = 20.0, 0.5
    assert P.thrust(n, u) == pytest.approx(3.65034e-3 * n * n - 1.52468e-4 * n * u)
    assert P.thrust(-n, u) == pytest.approx(-5.10256e-3 * n * n - 4.55822e-2 * n * u)
    assert P.thrust(0.0, 1.0) == 0.0


@pytest.mark.parametrize("thrust", [-3.0, -0.5, 0.0, 0.7, 3.5])
@pytest.mark.parametrize("u_a", [-0.3, 0.0, 0.6])
def test_n_for_thrust_inverts_the_thrust_formula(thrust: float, u_a: float) -> None:
    n = P.n_for_thrust(thrust, u_a)
    assert P.thrust(n, u_a) == pytest.approx(thrust, abs=1e-9)


def test_shaft_first_order_lag_rate_and_speed_limits() -> None:
    prop = Propeller(PropellerParams(tau_n_s=0.1, n_dot_max=0.0, n_max=33.0))
    prop.step(20.0, 0.0, 0.1)  # one time constant
    assert prop.n == pytest.approx(20.0 * (1 - math.exp(-1.0)))
    limited = Propeller(PropellerParams(tau_n_s=0.1, n_dot_max=50.0))
    limited.step(30.0, 0.0, 0.1)
    assert limited.n == pytest.approx(5.0)  # 50 rps/s for 0.1 s
    fast = Propeller(PropellerParams(tau_n_s=0.0, n_dot_max=0.0, n_max=33.0))
    fast.step(1e6, 0.0, 0.01)
    assert fast.n == 33.0 and fast.peak_n == 33.0


def test_omnix_layout_signs_match_ardupilot_factors() -> None:
    boat = OmniBoat(omnix_layout(), P)
    factors = OmniMixer(MixerParams(FRAME_TYPE=2)).factors
    for (ft, fs, fl), (x, y, n) in zip(factors, boat.columns(), strict=True):
        assert math.copysign(1, x) == ft
        assert math.copysign(1, y) == fl
        assert math.copysign(1, n) == fs


def test_omni_chain_pure_axes_deliver_pure_forces_at_rest() -> None:
    prop = PropellerParams(n_max=28.0, T_nn_rev=3.65034e-3)  # symmetric: no coupling
    chain = ChannelDriven(
        OmniMixer(MixerParams(MOT_SLEWRATE=0.0, PILOT_STEER_TYPE=3)),
        OmniBoat(omnix_layout(), prop),
    )
    fs = omni_full_scale(omnix_layout(), prop)
    for axis in range(3):
        chain.reset()
        cmd = [0.0, 0.0, 0.0]
        cmd[axis] = 0.5
        for _ in range(200):
            tau = chain.apply((cmd[0], cmd[1], cmd[2]), (0.0, 0.0, 0.0), 0.01)
        # thrust ~ n^2: half command gives a quarter of the full-scale force
        assert tau[axis] == pytest.approx(0.25 * fs[axis], rel=1e-6)
        others = [tau[i] for i in range(3) if i != axis]
        assert max(abs(x) for x in others) < 1e-9


def test_cybership2_layout_forces_and_moments() -> None:
    act = Cybership2Actuators()
    lay = act.cfg
    for _ in range(300):
        tau = act.apply((1.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.01)
    T = act.props[0].p.thrust(lay.n_max, 0.0)
    # port propeller only: surge T, yaw moment +y_main T (port side pushes the bow to starboard)
    assert tau == pytest.approx((T, 0.0, lay.y_main * T), rel=1e-6)
    act.reset()
    for _ in range(300):
        tau = act.apply((1.0, 1.0, 0.0, 0.5, 0.5), (0.0, 0.0, 0.0), 0.01)
    lift = 2 * lay.k_lift * T * 0.5 * lay.delta_max
    assert tau == pytest.approx((2 * T, lift, lay.x_rudder * lift), rel=1e-6)
    act.reset()
    for _ in range(300):
        tau = act.apply((-1.0, -1.0, 0.0, 1.0, 1.0), (0.0, 0.0, 0.0), 0.01)
    assert tau[1] == 0.0  # no slipstream lift in reverse
    assert act.peak_delta <= lay.delta_max
