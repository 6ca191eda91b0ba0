"""Reference trajectories: eta_d, its derivatives, and the desired velocities u_d, r_d.

Every trajectory is a planar curve p(t) = (x_d(t), y_d(t)) in NED with closed-form
derivatives up to third order. The heading and the desired velocities of eq. (3)-(4) are
*derived from the geometry* (paper-notes item 6), never typed in:

- ``psi_d = atan2(y_d', x_d')``
- ``u_d = sqrt(x_d'^2 + y_d'^2)``
- ``r_d = (x_d' y_d'' - y_d' x_d'') / (x_d'^2 + y_d'^2)``

and ``u_d_dot``, ``r_d_dot`` by differentiating those once more (this needs the third
derivative of p). For the paper's ellipse ``x_d = 15 sin(0.1 t)``, ``y_d = 10 cos(0.1 t)`` this
gives ``r_d = -0.15 / (x_d'^2 + y_d'^2)``: the paper prints the opposite sign.

Station keeping has u_d = 0 and a configured heading. Where the speed is (close to) zero on
a path (the start and end of a waypoint path), the heading is held at the direction of the
nearest moving leg.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol

from asvpilot.config import param
from asvpilot.frames import wrap_pi

__all__ = [
    "Ellipse",
    "FigureEight",
    "Reference",
    "StationKeeping",
    "Trajectory",
    "Transformed",
    "WaypointPath",
    "build_trajectory",
    "lawnmower_waypoints",
]

_SPEED_EPS = 1e-9


class Reference(NamedTuple):
    """Desired posture and velocities at one instant (eq. (3)), NED and body frame."""

    x_d: float
    """North position [m]."""
    y_d: float
    """East position [m]."""
    psi_d: float
    """Desired heading [rad], wrapped to (-pi, pi]."""
    x_d_dot: float
    """North velocity [m/s]."""
    y_d_dot: float
    """East velocity [m/s]."""
    u_d: float
    """Desired surge speed [m/s] (eq. (3))."""
    r_d: float
    """Desired yaw rate [rad/s] (eq. (3))."""
    u_d_dot: float
    """Time derivative of u_d [m/s^2]."""
    r_d_dot: float
    """Time derivative of r_d [rad/s^2]."""
    x_d_ddot: float
    """North acceleration [m/s^2] (needed by the SMC baseline)."""
    y_d_ddot: float
    """East acceleration [m/s^2]."""


def reference_from_curve(
    x: float,
    y: float,
    xd: float,
    yd: float,
    xdd: float,
    ydd: float,
    xddd: float,
    yddd: float,
    psi_hold: float,
) -> Reference:
    """Build a :class:`Reference` from a planar curve and its first three derivatives.

    ``psi_hold`` is the heading used where the speed vanishes.
    """
    q = xd * xd + yd * yd
    if q <= _SPEED_EPS * _SPEED_EPS:
        # At rest on the curve: hold the heading; no rotation is asked for.
        return Reference(x, y, wrap_pi(psi_hold), xd, yd, 0.0, 0.0, 0.0, 0.0, xdd, ydd)
    u_d = math.sqrt(q)
    n = xd * ydd - yd * xdd
    r_d = n / q
    dot = xd * xdd + yd * ydd
    u_d_dot = dot / u_d
    n_dot = xd * yddd - yd * xddd
    r_d_dot = (n_dot * q - 2.0 * n * dot) / (q * q)
    return Reference(x, y, math.atan2(yd, xd), xd, yd, u_d, r_d, u_d_dot, r_d_dot, xdd, ydd)


class Trajectory(Protocol):
    """Anything that gives a :class:`Reference` at a time [s]."""

    def reference(self, t: float) -> Reference: ...


@dataclass(frozen=True, slots=True)
class Ellipse:
    """``x_d = x0 + a_n sin(w t + phase)``, ``y_d = y0 + a_e cos(w t + phase)``.

    The paper's ellipse (Section 4.1) is ``a_n = 15, a_e = 10, w = 0.1``; its circle
    (Section 4.2) ``a_n = a_e = 10, w = 0.1``.
    """

    a_n: float
    a_e: float
    omega: float
    x0: float = 0.0
    y0: float = 0.0
    phase: float = 0.0

    def reference(self, t: float) -> Reference:
        w = self.omega
        th = w * t + self.phase
        s = math.sin(th)
        c = math.cos(th)
        an = self.a_n
        ae = self.a_e
        w2 = w * w
        return reference_from_curve(
            self.x0 + an * s,
            self.y0 + ae * c,
            an * w * c,
            -ae * w * s,
            -an * w2 * s,
            -ae * w2 * c,
            -an * w2 * w * c,
            ae * w2 * w * s,
            0.0,
        )


@dataclass(frozen=True, slots=True)
class FigureEight:
    """Lemniscate of Gerono: ``x_d = x0 + a_n sin(w t)``, ``y_d = y0 + a_e sin(2 w t)``.

    Its speed never vanishes (``x'`` and ``y'`` are never zero together), so psi_d is smooth.
    """

    a_n: float
    a_e: float
    omega: float
    x0: float = 0.0
    y0: float = 0.0

    def reference(self, t: float) -> Reference:
        w = self.omega
        s1 = math.sin(w * t)
        c1 = math.cos(w * t)
        s2 = math.sin(2.0 * w * t)
        c2 = math.cos(2.0 * w * t)
        an = self.a_n
        ae = self.a_e
        return reference_from_curve(
            self.x0 + an * s1,
            self.y0 + ae * s2,
            an * w * c1,
            2.0 * ae * w * c2,
            -an * w * w * s1,
            -4.0 * ae * w * w * s2,
            -an * w**3 * c1,
            -8.0 * ae * w**3 * c2,
            0.0,
        )


@dataclass(frozen=True, slots=True)
class StationKeeping:
    """Hold a point and a heading: u_d = r_d = 0 (eq. (13) then is a pure regulator)."""

    x_n: float
    y_e: float
    psi: float

    def reference(self, t: float) -> Reference:
        return Reference(
            self.x_n, self.y_e, wrap_pi(self.psi), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        )


def _smoother(x: float) -> tuple[float, float, float, float]:
    """Integral, value, first and second derivative of the quintic smootherstep on [0, 1]."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if x >= 1.0:
        return x - 0.5, 1.0, 0.0, 0.0
    x2 = x * x
    x3 = x2 * x
    integral = x3 * x * (x2 - 3.0 * x + 2.5)  # x^6 - 3x^5 + 2.5x^4
    value = x3 * (6.0 * x2 - 15.0 * x + 10.0)
    d1 = 30.0 * x2 * (x - 1.0) ** 2
    d2 = 60.0 * x * (2.0 * x2 - 3.0 * x + 1.0)
    return integral, value, d1, d2


class WaypointPath:
    """Straight legs between waypoints at constant speed, corners blended smoothly in time.

    The velocity is ``V_0 + sum_i (V_{i+1} - V_i) S((t - t_i)/T + 1/2)`` where ``V_i`` is the
    velocity on leg i, ``t_i`` the time the polyline reaches waypoint i+1, ``T`` the blend time
    and ``S`` the quintic smootherstep. Position is its closed-form integral, so outside the
    blend windows the path lies exactly on the straight legs, and p, p', p'', p''' are
    continuous (u_d, r_d, u_d_dot, r_d_dot exist everywhere). Speed dips at a corner (to
    ``speed/sqrt(2)`` at a right angle); legs may not reverse direction (a 180 degree turn
    would stop the vessel with an undefined heading).

    With ``from_rest`` / ``to_rest`` the path starts and ends at zero speed with the heading
    of the first / last leg, and then holds the last waypoint.
    """

    def __init__(
        self,
        waypoints: list[tuple[float, float]] | tuple[tuple[float, float], ...],
        *,
        speed: float,
        blend_time: float,
        from_rest: bool = True,
        to_rest: bool = True,
    ) -> None:
        pts = [(float(a), float(b)) for a, b in waypoints]
        if len(pts) < 2:
            raise ValueError("a waypoint path needs at least 2 waypoints")
        if not speed > 0.0 or not blend_time > 0.0:
            raise ValueError("speed and blend_time must be > 0")
        vels: list[tuple[float, float]] = []
        durations: list[float] = []
        for (x0, y0), (x1, y1) in itertools.pairwise(pts):
            d = math.hypot(x1 - x0, y1 - y0)
            if d < 1e-9:
                raise ValueError(f"waypoints {(x0, y0)} and {(x1, y1)} coincide")
            vels.append(((x1 - x0) / d * speed, (y1 - y0) / d * speed))
            durations.append(d / speed)
        for i in range(len(vels) - 1):
            (ax, ay), (bx, by) = vels[i], vels[i + 1]
            if ax * bx + ay * by < -0.999 * speed * speed:
                raise ValueError(
                    f"leg {i + 1} reverses leg {i}: a U-turn needs an intermediate waypoint"
                )
        for i, dur in enumerate(durations):
            # Blends at both ends of a leg must not overlap (an end leg has one unless at rest).
            need = blend_time if 0 < i < len(durations) - 1 else blend_time / 2.0
            if (from_rest and i == 0) or (to_rest and i == len(durations) - 1):
                need = blend_time
            if dur < need - 1e-12:
                raise ValueError(
                    f"leg {i} takes {dur:.3g} s at {speed} m/s, shorter than the blend time "
                    f"{blend_time} s needs: use a shorter blend_time or longer legs"
                )
        self.speed = speed
        self.blend_time = blend_time
        # Corner events: (time t_i, delta V). With from_rest the path starts at rest and the
        # first event (t = T/2, blend from 0 to V_0) makes it start moving at t=0.
        half = blend_time / 2.0
        t_shift = half if from_rest else 0.0
        events: list[tuple[float, float, float]] = []
        v_start = (0.0, 0.0) if from_rest else vels[0]
        if from_rest:
            events.append((half, vels[0][0], vels[0][1]))
        t_acc = t_shift
        for i in range(len(vels) - 1):
            t_acc += durations[i]
            events.append((t_acc, vels[i + 1][0] - vels[i][0], vels[i + 1][1] - vels[i][1]))
        t_acc += durations[-1]
        if to_rest:
            events.append((t_acc, -vels[-1][0], -vels[-1][1]))
        self._v_start = v_start
        # With from_rest the vessel rests at pts[0] until t = 0 and the start blend (window
        # [0, T]) brings it to V_0; otherwise it passes pts[0] at t = 0 already at speed.
        self._p0 = pts[0]
        self._events = events
        self._times = [e[0] for e in events]
        # Prefix sums over finished blends: sum dV and sum dV * t_i.
        sx = sy = stx = sty = 0.0
        self._prefix = [(0.0, 0.0, 0.0, 0.0)]
        for ti, dvx, dvy in events:
            sx += dvx
            sy += dvy
            stx += dvx * ti
            sty += dvy * ti
            self._prefix.append((sx, sy, stx, sty))
        self._headings = [math.atan2(vy, vx) for vx, vy in vels]
        self.duration = t_acc + (half if to_rest else 0.0)

    def reference(self, t: float) -> Reference:
        half = self.blend_time / 2.0
        inv_t = 1.0 / self.blend_time
        # Events entirely finished before t: index of the first event whose window is not over.
        k = bisect.bisect_left(self._times, t - half)
        sx, sy, stx, sty = self._prefix[k]
        vx0, vy0 = self._v_start
        # Finished blends contribute dV (t - t_i) (exact polyline).
        x = self._p0[0] + vx0 * t + sx * t - stx
        y = self._p0[1] + vy0 * t + sy * t - sty
        vx = vx0 + sx
        vy = vy0 + sy
        ax = ay = jx = jy = 0.0
        n = len(self._events)
        i = k
        while i < n and self._times[i] - half < t:
            ti, dvx, dvy = self._events[i]
            s = (t - ti) * inv_t + 0.5
            g, val, d1, d2 = _smoother(s)
            x += dvx * self.blend_time * g
            y += dvy * self.blend_time * g
            vx += dvx * val
            vy += dvy * val
            ax += dvx * d1 * inv_t
            ay += dvy * d1 * inv_t
            jx += dvx * d2 * inv_t * inv_t
            jy += dvy * d2 * inv_t * inv_t
            i += 1
        hold = self._headings[0] if t < self.duration / 2.0 else self._headings[-1]
        return reference_from_curve(x, y, vx, vy, ax, ay, jx, jy, hold)


def lawnmower_waypoints(
    *,
    start_n: float,
    start_e: float,
    leg_length: float,
    spacing: float,
    legs: int,
    heading: float,
) -> list[tuple[float, float]]:
    """Waypoints of a boustrophedon survey: ``legs`` parallel legs ``spacing`` apart.

    The first leg runs along ``heading`` [rad, NED]; successive legs step to starboard.
    """
    c, s = math.cos(heading), math.sin(heading)
    # Along-track unit vector (c, s); starboard unit vector (-s, c) in NED.
    pts: list[tuple[float, float]] = []
    for i in range(legs):
        off = i * spacing
        a0, a1 = (0.0, leg_length) if i % 2 == 0 else (leg_length, 0.0)
        for a in (a0, a1):
            pts.append((start_n + a * c - off * s, start_e + a * s + off * c))
    return pts


@dataclass(frozen=True, slots=True)
class Transformed:
    """A trajectory rotated by ``dpsi``, translated by (dx, dy) and started at ``t0``.

    Used to start a trajectory relative to the vessel's pose when tracking begins.
    """

    inner: Trajectory
    dx: float = 0.0
    dy: float = 0.0
    dpsi: float = 0.0
    t0: float = 0.0

    def reference(self, t: float) -> Reference:
        ref = self.inner.reference(t - self.t0)
        c, s = math.cos(self.dpsi), math.sin(self.dpsi)

        def rot(a: float, b: float) -> tuple[float, float]:
            return c * a - s * b, s * a + c * b

        x, y = rot(ref.x_d, ref.y_d)
        xd, yd = rot(ref.x_d_dot, ref.y_d_dot)
        xdd, ydd = rot(ref.x_d_ddot, ref.y_d_ddot)
        return ref._replace(
            x_d=x + self.dx,
            y_d=y + self.dy,
            psi_d=wrap_pi(ref.psi_d + self.dpsi),
            x_d_dot=xd,
            y_d_dot=yd,
            x_d_ddot=xdd,
            y_d_ddot=ydd,
        )


# ---------------------------------------------------------------------------------------------
# Configuration


@dataclass(frozen=True, kw_only=True)
class EllipseConfig:
    """``x_d = center_n + a_n sin(omega t)``, ``y_d = center_e + a_e cos(omega t)``."""

    type: Literal["ellipse"] = param(doc="trajectory kind")
    a_n: float = param(doc="north semi-axis", unit="m", gt=0.0)
    a_e: float = param(doc="east semi-axis", unit="m", gt=0.0)
    omega: float = param(
        doc="angular rate of the parameter (sign sets the direction)", unit="rad/s"
    )
    center: tuple[float, float] = param((0.0, 0.0), doc="centre (north, east)", unit="m")

    def __post_init__(self) -> None:
        if self.omega == 0.0:
            raise ValueError("omega must be non-zero (use station_keeping to hold a point)")


@dataclass(frozen=True, kw_only=True)
class CircleConfig:
    """The paper's circle: ``x_d = c_n + R sin(omega t)``, ``y_d = c_e + R cos(omega t)``."""

    type: Literal["circle"] = param(doc="trajectory kind")
    radius: float = param(doc="radius", unit="m", gt=0.0)
    omega: float = param(doc="angular rate (speed = radius * |omega|)", unit="rad/s")
    center: tuple[float, float] = param((0.0, 0.0), doc="centre (north, east)", unit="m")

    def __post_init__(self) -> None:
        if self.omega == 0.0:
            raise ValueError("omega must be non-zero (use station_keeping to hold a point)")


@dataclass(frozen=True, kw_only=True)
class FigureEightConfig:
    """Lemniscate ``x_d = c_n + a_n sin(omega t)``, ``y_d = c_e + a_e sin(2 omega t)``."""

    type: Literal["figure_eight"] = param(doc="trajectory kind")
    a_n: float = param(doc="north half-length", unit="m", gt=0.0)
    a_e: float = param(doc="east half-width of each lobe", unit="m", gt=0.0)
    omega: float = param(doc="angular rate", unit="rad/s", gt=0.0)
    center: tuple[float, float] = param((0.0, 0.0), doc="centre (north, east)", unit="m")


@dataclass(frozen=True, kw_only=True)
class StationKeepingConfig:
    """Hold a position and heading."""

    type: Literal["station_keeping"] = param(doc="trajectory kind")
    position: tuple[float, float] = param(doc="point to hold (north, east)", unit="m")
    heading: float = param(0.0, doc="heading to hold (NED, clockwise from north)", unit="rad")


@dataclass(frozen=True, kw_only=True)
class WaypointsConfig:
    """Straight legs through waypoints with smoothly blended corners."""

    type: Literal["waypoints"] = param(doc="trajectory kind")
    points: tuple[tuple[float, float], ...] = param(
        doc="waypoints (north, east), at least 2", unit="m"
    )
    speed: float = param(doc="speed along the legs", unit="m/s", gt=0.0)
    blend_time: float = param(doc="duration of each corner blend", unit="s", gt=0.0)
    from_rest: bool = param(True, doc="start at zero speed at the first waypoint")
    to_rest: bool = param(True, doc="stop at the last waypoint and hold it")

    def __post_init__(self) -> None:
        WaypointPath(
            list(self.points),
            speed=self.speed,
            blend_time=self.blend_time,
            from_rest=self.from_rest,
            to_rest=self.to_rest,
        )


@dataclass(frozen=True, kw_only=True)
class LawnmowerConfig:
    """Boustrophedon survey made of parallel legs, built into a waypoint path."""

    type: Literal["lawnmower"] = param(doc="trajectory kind")
    start: tuple[float, float] = param((0.0, 0.0), doc="first waypoint (north, east)", unit="m")
    leg_length: float = param(doc="length of each survey leg", unit="m", gt=0.0)
    spacing: float = param(doc="distance between legs", unit="m", gt=0.0)
    legs: int = param(doc="number of survey legs", ge=1)
    heading: float = param(0.0, doc="direction of the first leg (NED)", unit="rad")
    speed: float = param(doc="speed along the legs", unit="m/s", gt=0.0)
    blend_time: float = param(doc="duration of each corner blend", unit="s", gt=0.0)

    def __post_init__(self) -> None:
        build_trajectory(self)


TrajectoryConfig = (
    EllipseConfig
    | CircleConfig
    | FigureEightConfig
    | StationKeepingConfig
    | WaypointsConfig
    | LawnmowerConfig
)


def build_trajectory(cfg: TrajectoryConfig) -> Trajectory:
    """Instantiate the trajectory a config describes."""
    if isinstance(cfg, EllipseConfig):
        return Ellipse(cfg.a_n, cfg.a_e, cfg.omega, cfg.center[0], cfg.center[1])
    if isinstance(cfg, CircleConfig):
        return Ellipse(cfg.radius, cfg.radius, cfg.omega, cfg.center[0], cfg.center[1])
    if isinstance(cfg, FigureEightConfig):
        return FigureEight(cfg.a_n, cfg.a_e, cfg.omega, cfg.center[0], cfg.center[1])
    if isinstance(cfg, StationKeepingConfig):
        return StationKeeping(cfg.position[0], cfg.position[1], cfg.heading)
    if isinstance(cfg, WaypointsConfig):
        return WaypointPath(
            list(cfg.points),
            speed=cfg.speed,
            blend_time=cfg.blend_time,
            from_rest=cfg.from_rest,
            to_rest=cfg.to_rest,
        )
    pts = lawnmower_waypoints(
        start_n=cfg.start[0],
        start_e=cfg.start[1],
        leg_length=cfg.leg_length,
        spacing=cfg.spacing,
        legs=cfg.legs,
        heading=cfg.heading,
    )
    if len(pts) < 2:
        raise ValueError("lawnmower needs at least one leg")
    return WaypointPath(pts, speed=cfg.speed, blend_time=cfg.blend_time)
