"""Trajectories: derivatives checked numerically, headings derived from the geometry."""

import math

import numpy as np
import pytest

from asvpilot.frames import wrap_pi
from asvpilot.trajectory import (
    Ellipse,
    FigureEight,
    StationKeeping,
    Transformed,
    WaypointPath,
    lawnmower_waypoints,
)

LAWNMOWER = WaypointPath(
    lawnmower_waypoints(start_n=0, start_e=0, leg_length=30, spacing=8, legs=4, heading=0.3),
    speed=0.4,
    blend_time=10.0,
)
TRAJECTORIES = {
    "paper_ellipse": Ellipse(15.0, 10.0, 0.1),
    "paper_circle": Ellipse(10.0, 10.0, 0.1),
    "ccw_circle": Ellipse(5.0, 5.0, -0.08, 2.0, -1.0),
    "figure_eight": FigureEight(12.0, 6.0, 0.03),
    "lawnmower": LAWNMOWER,
    "waypoints_at_speed": WaypointPath(
        [(0, 0), (20, 0), (20, 15), (40, 30)],
        speed=0.5,
        blend_time=8.0,
        from_rest=False,
        to_rest=False,
    ),
    "transformed": Transformed(Ellipse(10.0, 10.0, 0.05), dx=3.0, dy=-2.0, dpsi=0.7, t0=5.0),
}


def _times(name: str) -> np.ndarray:
    end = LAWNMOWER.duration if name == "lawnmower" else 200.0
    return np.linspace(0.37, end - 0.37, 157)


@pytest.mark.parametrize("name", list(TRAJECTORIES))
def test_derivatives_match_finite_differences(name: str) -> None:
    traj = TRAJECTORIES[name]
    h = 1e-4
    for t in _times(name):
        a, b, c = traj.reference(t - h), traj.reference(t), traj.reference(t + h)
        assert (c.x_d - a.x_d) / (2 * h) == pytest.approx(b.x_d_dot, abs=1e-6)
        assert (c.y_d - a.y_d) / (2 * h) == pytest.approx(b.y_d_dot, abs=1e-6)
        assert (c.x_d_dot - a.x_d_dot) / (2 * h) == pytest.approx(b.x_d_ddot, abs=1e-6)
        assert (c.y_d_dot - a.y_d_dot) / (2 * h) == pytest.approx(b.y_d_ddot, abs=1e-6)
        if b.u_d > 1e-3:
            assert wrap_pi(c.psi_d - a.psi_d) / (2 * h) == pytest.approx(b.r_d, abs=1e-5)
            assert (c.u_d - a.u_d) / (2 * h) == pytest.approx(b.u_d_dot, abs=1e-5)
            assert (c.r_d - a.r_d) / (2 * h) == pytest.approx(b.r_d_dot, abs=1e-4)
            # eq. (3): eta_d_dot = [u_d cos psi_d, u_d sin psi_d, r_d]
            assert b.x_d_dot == pytest.approx(b.u_d * math.cos(b.psi_d), abs=1e-12)
            assert b.y_d_dot == pytest.approx(b.u_d * math.sin(b.psi_d), abs=1e-12)


def test_paper_ellipse_yaw_rate_sign() -> None:
    """r_d = -0.15 / (x_d'^2 + y_d'^2) in NED (the paper prints +0.15)."""
    traj = Ellipse(15.0, 10.0, 0.1)
    for t in (0.0, 7.0, 31.0):
        ref = traj.reference(t)
        assert ref.r_d == pytest.approx(-0.15 / (ref.x_d_dot**2 + ref.y_d_dot**2), rel=1e-12)
        assert ref.u_d == pytest.approx(math.hypot(1.5 * math.cos(0.1 * t), math.sin(0.1 * t)))


def test_paper_circle_constant_speed_and_rate() -> None:
    ref = Ellipse(10.0, 10.0, 0.1).reference(12.3)
    assert ref.u_d == pytest.approx(1.0) and ref.r_d == pytest.approx(-0.1)
    assert ref.u_d_dot == pytest.approx(0.0, abs=1e-12)
    assert ref.r_d_dot == pytest.approx(0.0, abs=1e-12)


def test_station_keeping() -> None:
    ref = StationKeeping(3.0, -4.0, 4.0).reference(99.0)
    assert (ref.x_d, ref.y_d, ref.u_d, ref.r_d) == (3.0, -4.0, 0.0, 0.0)
    assert ref.psi_d == pytest.approx(wrap_pi(4.0))


def test_waypoint_path_follows_legs_and_rests_at_ends() -> None:
    pts = [(0.0, 0.0), (20.0, 0.0), (20.0, 10.0)]
    path = WaypointPath(pts, speed=0.5, blend_time=4.0)
    start = path.reference(-1.0)
    assert (start.x_d, start.y_d, start.u_d) == (0.0, 0.0, 0.0)
    assert path.reference(0.0).psi_d == pytest.approx(0.0)
    # mid first leg: exactly on the line y = 0, at speed, heading north
    mid = path.reference(20.0)
    assert mid.y_d == pytest.approx(0.0, abs=1e-12) and mid.u_d == pytest.approx(0.5)
    assert mid.psi_d == pytest.approx(0.0, abs=1e-12)
    # mid second leg: on x = 20, heading east
    mid2 = path.reference(2.0 + 40.0 + 10.0)
    assert mid2.x_d == pytest.approx(20.0, abs=1e-9) and mid2.psi_d == pytest.approx(math.pi / 2)
    end = path.reference(path.duration + 5.0)
    assert end.x_d == pytest.approx(20.0) and end.y_d == pytest.approx(10.0)
    assert end.u_d == 0.0 and end.psi_d == pytest.approx(math.pi / 2)


def test_waypoint_path_is_smooth_across_blend_edges() -> None:
    path = WaypointPath([(0.0, 0.0), (20.0, 0.0), (20.0, 10.0)], speed=0.5, blend_time=4.0)
    corner = 2.0 + 40.0  # start blend centre + first leg
    for edge in (corner - 2.0, corner + 2.0, 0.0, 4.0):
        a, b = path.reference(edge - 1e-7), path.reference(edge + 1e-7)
        for fa, fb in zip(a, b, strict=True):
            assert fa == pytest.approx(fb, abs=1e-5)


def test_lawnmower_speed_stays_positive_between_rest_ends() -> None:
    speeds = [LAWNMOWER.reference(t).u_d for t in np.linspace(10.0, LAWNMOWER.duration - 10.0, 999)]
    assert min(speeds) > 0.4 / math.sqrt(2) - 1e-3
    assert max(speeds) == pytest.approx(0.4, rel=1e-9)


@pytest.mark.parametrize(
    ("pts", "kwargs", "msg"),
    [
        ([(0, 0), (10, 0), (0, 0)], {}, "reverses"),
        ([(0, 0), (1, 0), (1, 5)], {}, "shorter than the blend"),
        ([(0, 0), (0, 0)], {}, "coincide"),
        ([(0, 0)], {}, "at least 2"),
    ],
)
def test_waypoint_path_rejects_bad_geometry(pts, kwargs, msg) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=msg):
        WaypointPath(pts, speed=0.5, blend_time=4.0, **kwargs)
