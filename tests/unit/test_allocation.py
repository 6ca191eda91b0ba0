"""Service-side allocation (asvpilot/allocation.py) against the SITL's mixer + thrusters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvpilot.allocation import AllocationConfig, ChannelAllocator, ThrusterAllocator
from asvpilot_sim.actuators import (
    ChannelDriven,
    OmniBoat,
    PropellerParams,
    omni_full_scale,
    omnix_layout,
)
from asvpilot_sim.mixer import MixerParams, OmniMixer

PROP = PropellerParams(n_max=28.0, tau_n_s=0.0, n_dot_max=0.0)
TRUE = AllocationConfig(
    force_max=omni_full_scale(omnix_layout(), PROP),
    curve_quadratic=1.0,
    reverse_ratio=PROP.T_nn_rev / PROP.T_nn_fwd,
)


def delivered(u: tuple[float, float, float]) -> tuple[float, float, float]:
    chain = ChannelDriven(
        OmniMixer(MixerParams(MOT_SLEWRATE=0.0, PILOT_STEER_TYPE=3)), OmniBoat(omnix_layout(), PROP)
    )
    return chain.apply(u, (0.0, 0.0, 0.0), 0.01)  # no lag: one step is steady state


def test_linear_config_is_the_plain_encoder() -> None:
    alloc = ChannelAllocator(AllocationConfig(force_max=(8.0, 4.0, 2.5)))
    a = alloc.allocate((4.0, -1.0, 0.5))
    assert a.u == pytest.approx((0.5, -0.25, 0.2))
    assert a.clipped == pytest.approx((0.0, 0.0, 0.0))


@settings(max_examples=60, deadline=None)
@given(st.floats(-3, 3), st.floats(-1.5, 1.5), st.floats(-0.8, 0.8))
def test_feasible_tau_is_delivered_by_the_sitl_chain(X: float, Y: float, N: float) -> None:
    alloc = ChannelAllocator(TRUE)
    a = alloc.allocate((X, Y, N))
    got = delivered(a.u)
    assert np.allclose(got, a.delivered, atol=1e-6)  # model == plant at rest
    if not a.saturated:
        assert np.allclose(got, (X, Y, N), atol=2e-3), (a, got)


def test_infeasible_tau_is_scaled_along_its_direction_and_clip_reported() -> None:
    alloc = ChannelAllocator(TRUE)
    tau = (8.0, 0.0, 2.0)  # full surge leaves nothing for yaw
    a = alloc.allocate(tau)
    assert a.saturated
    d = np.array(a.delivered)
    assert np.allclose(d + np.array(a.clipped), tau)
    assert np.allclose(d / np.linalg.norm(d), np.array(tau) / np.linalg.norm(tau), atol=1e-3)
    assert np.allclose(delivered(a.u), d, atol=1e-6)


def test_linear_assumption_misses_the_quadratic_thrust() -> None:
    """What calibration removes: the plain encoder's tau at half scale is a quarter."""
    lin = ChannelAllocator(AllocationConfig(force_max=TRUE.force_max))
    tau = (2.0, 0.0, 0.0)
    got_lin = delivered(lin.allocate(tau).u)
    got_cal = delivered(ChannelAllocator(TRUE).allocate(tau).u)
    assert got_cal[0] == pytest.approx(2.0, rel=1e-3)
    assert got_lin[0] < 0.6  # (2 / 8.09)^2 * 8.09 = 0.49 N


def test_non_finite_tau_gives_neutral() -> None:
    a = ChannelAllocator(TRUE).allocate((float("nan"), 0.0, 0.0))
    assert a.u == (0.0, 0.0, 0.0)


def test_thruster_allocator_respects_bounds_and_solves_feasible() -> None:
    # Cybership II: T1, T2 (mains at y = -/+0.078), T3 (bow at x = 0.466), L (rudders)
    B = np.array([[1, 1, 0, 0], [0, 0, 1, 1], [0.078, -0.078, 0.466, -0.549]])
    lo, hi = [-4.0, -4.0, -0.8, -2.0], [4.0, 4.0, 0.8, 2.0]
    ta = ThrusterAllocator(B, lo, hi)
    f, got = ta.solve((3.0, 0.5, 0.1))
    assert np.allclose(got, (3.0, 0.5, 0.1), atol=1e-4)
    f, got = ta.solve((20.0, 5.0, 3.0))  # far outside
    assert np.all(f <= np.array(hi) + 1e-12) and np.all(f >= np.array(lo) - 1e-12)
    assert f[0] == pytest.approx(4.0) and f[1] == pytest.approx(4.0)


# ---------------------------------------------------------------- Cybership II thrusters
def _cs2_delivered(cmds: tuple[float, ...], nu: tuple[float, float, float]) -> tuple:
    from asvpilot_sim.actuators import Cybership2Actuators

    act = Cybership2Actuators(tau_n_s=0.0, n_dot_max=0.0, delta_rate=1e6)
    return act.apply(cmds, nu, 0.01)


@pytest.mark.parametrize("nu", [(0.0, 0.0, 0.0), (0.5, 0.05, 0.05), (-0.2, 0.0, 0.0)])
@pytest.mark.parametrize(
    "tau", [(2.0, 0.0, 0.0), (1.5, 0.3, 0.1), (3.0, -1.0, 0.5), (-1.0, 0.2, -0.05)]
)
def test_cybership2_allocation_delivers_feasible_tau(nu: tuple, tau: tuple) -> None:
    from asvpilot.allocation import Cybership2Allocator, Cybership2ThrustersConfig

    alloc = Cybership2Allocator(Cybership2ThrustersConfig())
    a = alloc.allocate(tau, nu)
    assert all(abs(c) <= 1.0 for c in a.commands)
    got = _cs2_delivered(a.commands, nu)
    assert np.allclose(got, a.delivered, atol=1e-9)  # the service's model is the plant's
    assert np.allclose(got, tau, atol=1e-3), (tau, got, a)


def test_cybership2_allocation_reports_what_it_cannot_give() -> None:
    from asvpilot.allocation import Cybership2Allocator, Cybership2ThrustersConfig

    alloc = Cybership2Allocator(Cybership2ThrustersConfig())
    a = alloc.allocate((-2.0, 2.0, 0.0))  # sideways while reversing: no slipstream for lift
    assert a.commands[3] == 0.0 and a.commands[4] == 0.0
    assert np.allclose(np.array(a.delivered) + np.array(a.clipped), (-2.0, 2.0, 0.0))
    assert a.clipped[1] > 1.0  # the bow thruster alone gives < 1 N


def test_encoder_thrusters_mode_sends_thruster_commands() -> None:
    from asvpilot.allocation import Cybership2Allocator, Cybership2ThrustersConfig
    from asvpilot.service.config import EncoderConfig
    from asvpilot.service.encoder import Encoder

    th = Cybership2ThrustersConfig()
    enc = Encoder(
        EncoderConfig(type="actuator_control", thrusters=th),
        target_sysid=1,
        target_compid=1,
        clock_us=lambda: 0,
    )
    tau = (2.0, 0.5, 0.2)
    u = enc.normalised(tau)
    msg = enc.encode_normalised(u)
    want = Cybership2Allocator(th).allocate(tau).commands
    assert list(msg.controls[:5]) == pytest.approx(want)
    assert enc.delivered(u) == pytest.approx(tau, abs=1e-3)
    assert list(enc.neutral().controls) == [0.0] * 8


def test_thrusters_need_actuator_control() -> None:
    from asvpilot.allocation import Cybership2ThrustersConfig
    from asvpilot.service.config import EncoderConfig

    with pytest.raises(ValueError, match="actuator_control"):
        EncoderConfig(type="rc_override", thrusters=Cybership2ThrustersConfig())


@settings(max_examples=80, deadline=None)
@given(
    st.tuples(st.floats(-10, 10), st.floats(-6, 6), st.floats(-4, 4)),
    st.tuples(st.floats(-0.5, 1.0), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
)
def test_cybership2_direction_priority_keeps_direction(tau: tuple, nu: tuple) -> None:
    from asvpilot.allocation import Cybership2Allocator, Cybership2ThrustersConfig

    a = Cybership2Allocator(Cybership2ThrustersConfig()).allocate(tau, nu)
    got = np.array(_cs2_delivered(a.commands, nu))
    assert np.allclose(got, a.delivered, atol=1e-9)
    t = np.array(tau)
    if np.linalg.norm(t) > 1e-3 and np.linalg.norm(got) > 1e-3:
        cos = got @ t / (np.linalg.norm(got) * np.linalg.norm(t))
        assert cos > 0.999, (tau, got)
    assert np.linalg.norm(got) <= np.linalg.norm(t) + 1e-6  # scaled down, never up


def test_delivered_limits_give_the_controller_what_the_actuators_deliver() -> None:
    """The controller clips through the allocation model: inside the feasible set tau passes
    unchanged and unflagged; outside it, the delivered tau comes back with the axes flagged
    where it differs from the command (so anti-windup sees mixer scaling, not only the box)."""
    from asvpilot.allocation import DeliveredLimits
    from asvpilot.control.base import Saturation

    alloc = ChannelAllocator(TRUE)
    box = Saturation(tau_min=(-8.0, -4.0, -2.5), tau_max=(8.0, 4.0, 2.5))
    lim = DeliveredLimits(box, channels=alloc)
    ok = (1.5, -0.6, 0.1)
    tau, flags = lim.apply(*ok)
    assert tau == pytest.approx(ok, abs=1e-6) and flags == (False, False, False)
    big = (7.5, 3.5, 2.0)  # inside the box, outside the omni mixer's polytope
    tau, flags = lim.apply(*big)
    expect = alloc.allocate(big).delivered
    assert tau == pytest.approx(expect, abs=1e-12)
    assert any(flags) and all(
        f == (abs(b - d) > 1e-6) for f, b, d in zip(flags, big, tau, strict=True)
    )
    beyond = (20.0, 0.0, 0.0)  # outside the box: clipped to it first, flagged
    tau, flags = lim.apply(*beyond)
    assert flags[0] and tau[0] <= 8.0 + 1e-9
    with pytest.raises(ValueError):
        DeliveredLimits(box)


def test_offline_run_allocates_once_per_control_tick(monkeypatch: pytest.MonkeyPatch) -> None:
    """The allocation the controller's limits compute is the one the plant is driven with."""
    import dataclasses

    from asvpilot.allocation import ChannelAllocator
    from asvpilot_sim.scenario import load_scenario, run_controller

    from ..conftest import SCENARIOS

    calls = []
    inner = ChannelAllocator.allocate

    def counting(self: ChannelAllocator, tau: tuple[float, float, float]) -> object:
        calls.append(tau)
        return inner(self, tau)

    monkeypatch.setattr(ChannelAllocator, "allocate", counting)
    monkeypatch.setattr(ChannelAllocator, "forward", lambda *a: pytest.fail("forward model"))
    cfg = load_scenario(SCENARIOS / "realistic-circle-thrusters.yaml")
    cfg = dataclasses.replace(cfg, duration=1.0)
    ctl = next(c for c in cfg.controllers if c.name == "nn_antiwindup")
    log = run_controller(cfg, ctl)
    assert len(calls) == log.data.shape[0]
