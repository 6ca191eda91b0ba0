"""The reference model (asvpilot/refmodel.py)."""

from __future__ import annotations

import itertools
import math

import pytest

from asvpilot.frames import wrap_pi
from asvpilot.model import ModelConfig, build_params
from asvpilot.refmodel import ReferenceLimits, ReferenceModel, limits_from_model
from asvpilot.trajectory import Ellipse, WaypointPath, lawnmower_waypoints
from asvpilot_sim.scenario import load_scenario, scenario_reference

from ..conftest import SCENARIOS

WIDE = ReferenceLimits(u_max=10.0, a_max=10.0, r_max=10.0, j_max=100.0)


def test_unlimited_model_is_the_trajectory() -> None:
    """Started on the trajectory and never limited, the model reproduces it."""
    exact = Ellipse(10.0, 10.0, 0.05, 0.0, 0.0)
    ref = ReferenceModel(exact, WIDE)
    for t in (0.0, 3.3, 50.0, 120.7):
        a, b = ref.reference(t), exact.reference(t)
        assert a.x_d == pytest.approx(b.x_d, abs=1e-5)
        assert a.y_d == pytest.approx(b.y_d, abs=1e-5)
        assert wrap_pi(a.psi_d - b.psi_d) == pytest.approx(0.0, abs=1e-5)
        assert a.r_d == pytest.approx(b.r_d, abs=1e-5)


def test_lawnmower_reference_respects_the_limits_and_stops_facing_along_the_path() -> None:
    pts = lawnmower_waypoints(
        start_n=0.0, start_e=0.0, leg_length=30.0, spacing=8.0, legs=4, heading=0.0
    )
    exact = WaypointPath(pts, speed=0.4, blend_time=10.0)
    lim = limits_from_model(build_params(ModelConfig()), (4.0, 4.0, 2.5), 0.7, 0.4)
    # the exact corners ask for more yaw rate than the limit
    assert max(abs(exact.reference(k * 0.1).r_d) for k in range(4000)) > 2.0 * lim.r_max
    ref = ReferenceModel(exact, lim)
    for k in range(40000):
        r = ref.reference(k * 0.01)
        assert abs(r.r_d) <= 1.01 * lim.r_max  # enforced per internal step, 1 % between
        assert r.u_d <= 1.001 * lim.u_max
        assert abs(r.u_d_dot) <= 1.001 * max(lim.a_max, lim.j_max * 0.01) or r.u_d < 0.02
    end, last = ref.reference(400.0), exact.reference(400.0)
    assert math.hypot(end.x_d - last.x_d, end.y_d - last.y_d) < 0.01
    assert abs(wrap_pi(end.psi_d - last.psi_d)) < 1e-6  # not turned around after braking


def test_limits_from_model_by_hand() -> None:
    """Cybership II, 4 N of sway at 0.4 m/s with 70 %: r_max = 2.8 / (25.8 * 0.4 + d23(0.4))."""
    p = build_params(ModelConfig())
    lim = limits_from_model(p, (8.0, 4.0, 2.5), 0.7, 0.4)
    assert lim.r_max == pytest.approx(2.8 / (25.8 * 0.4 + p.d23.at(0.4, 0.0, 0.0)))
    assert p.d11.at(lim.u_max, 0.0, 0.0) * lim.u_max == pytest.approx(5.6, rel=1e-9)


def test_auto_picks_the_model_only_where_the_trajectory_exceeds_the_boat() -> None:
    circle = scenario_reference(load_scenario(SCENARIOS / "realistic-circle.yaml"))
    mower = scenario_reference(load_scenario(SCENARIOS / "realistic-lawnmower.yaml"))
    paper = scenario_reference(load_scenario(SCENARIOS / "paper-circle.yaml"))
    assert not isinstance(circle, ReferenceModel)
    assert not isinstance(paper, ReferenceModel)  # no actuator limits: nothing to respect
    assert isinstance(mower, ReferenceModel)


def test_surge_speed_and_acceleration_are_continuous_through_rest() -> None:
    """realism-square's model overshoots the final corner and backs up: it passes through rest
    (|v| <= 1 cm/s) twice. There u_d and u_d_dot are the model's velocity and acceleration
    along the held heading; zeroing them stepped the NN's feed-forward m11 u_d_dot by ~1.8 N
    (u_d_dot from -0.07 to 0 m/s^2) on entry and exit (found as 2x the SMC's surge effort)."""
    ref = scenario_reference(load_scenario(SCENARIOS / "realism-square.yaml"))
    assert isinstance(ref, ReferenceModel)
    h = 0.005
    samples = [ref.reference(195.0 + k * h) for k in range(int(45.0 / h))]
    speeds = [math.hypot(r.x_d_dot, r.y_d_dot) for r in samples]
    assert min(speeds) < 0.01 and max(speeds) > 0.3  # it does pass through rest here
    assert min(r.u_d for r in samples) < -0.05  # backing up
    for a, b in itertools.pairwise(samples):
        assert abs(b.u_d - a.u_d) <= 0.3 * h  # no step in u_d
        assert abs(b.u_d_dot - a.u_d_dot) < 0.01
    for a, b, c in zip(samples, samples[1:], samples[2:], strict=False):
        assert (c.u_d - a.u_d) / (2 * h) == pytest.approx(b.u_d_dot, abs=2e-3)


def test_the_model_keeps_a_bounded_window_and_gives_the_same_numbers() -> None:
    """Memory stays flat over a long run (a service tracks for days), and neither the window
    nor a rewind before it (the trajectory clock restarting) changes a single number."""
    pts = lawnmower_waypoints(
        start_n=0.0, start_e=0.0, leg_length=30.0, spacing=8.0, legs=4, heading=0.0
    )
    exact = WaypointPath(pts, speed=0.4, blend_time=10.0)
    lim = limits_from_model(build_params(ModelConfig()), (4.0, 4.0, 2.5), 0.7, 0.4)
    kept = ReferenceModel(exact, lim)
    kept.window = 10**9  # everything kept: the reference numbers
    small = ReferenceModel(exact, lim)
    small.window = 200
    times = [k * 0.02 + 0.003 for k in range(15000)]  # 300 s, 30,000 internal steps
    for t in times:
        assert small.reference(t) == kept.reference(t)
        assert len(small.states) <= 2 * small.window + 2
    assert len(kept.states) > 29000
    # back before the window: recomputed from t = 0, the same numbers
    for t in (0.0, 1.234, 150.0, 299.9):
        assert small.reference(t) == kept.reference(t)
