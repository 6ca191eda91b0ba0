"""A reference model: the trajectory the boat can fly, in front of the controllers.

A trajectory is geometry and timing; nothing makes it feasible. The lawnmower's 10 s corner
blends at 0.4 m/s ask for r_d = 0.38 rad/s, and holding v ~ 0 in such a turn needs
``(m11 u + d23) r`` ~ 6.7 N of sway against Cybership II's 4 N (issue 18): every controller
saturates in every corner, and the ranking of the controllers there says more about their
saturation behaviour than about tracking.

:class:`ReferenceModel` filters the exact trajectory through a third-order model in the earth
plane (Fossen 2011, *Handbook of Marine Craft Hydrodynamics and Motion Control*, Section 12.1:
a cascade of a first-order filter and a mass-spring-damper, with velocity and acceleration
saturation), here with the exact trajectory as a moving target and its derivatives as feed
forward:

    j = j_t + w^3 (p_t - p) + (2 zeta + 1) w^2 (v_t - v) + (2 zeta + 1) w (a_t - a)

with p, v, a the model's position, velocity and acceleration (2-vectors) and ``_t`` the
exact trajectory's. Started on the trajectory and never limited, the model *is* the
trajectory. The limits are those of the boat, in path coordinates: speed ``u_max``, along-path
acceleration ``a_max``, yaw rate ``r_max`` (the normal acceleration is at most
``r_max |v|``) and jerk ``j_max``; :func:`limits_from_model` derives them from a nominal
model and the actuator limits with a margin left for the feedback. The model is integrated
exactly with piecewise-constant jerk on a fixed internal step, so the reference and its
derivatives up to jerk (u_d_dot and r_d_dot) are continuous and exact at any time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from asvpilot.config import param
from asvpilot.frames import wrap_pi
from asvpilot.model import ModelConfig, VesselParams, build_params
from asvpilot.trajectory import Reference, Trajectory, reference_from_curve

#: Below this speed the model counts as at rest: its heading is held (a slow overshoot
#: while it stops must not turn the reference around) [m/s].
_REST = 0.01

__all__ = [
    "ReferenceConfig",
    "ReferenceLimits",
    "ReferenceModel",
    "build_reference",
    "exceeds",
    "limits_from_model",
]


@dataclass(frozen=True, kw_only=True)
class ReferenceConfig:
    """How the controllers' reference is made from the trajectory (``asvpilot.refmodel``)."""

    type: Literal["auto", "exact", "model"] = param(
        "auto",
        doc="exact: the trajectory as given; model: through the reference model; auto: the "
        "model when the trajectory exceeds its limits anywhere in the run, else exact",
    )
    omega: float = param(0.5, gt=0.0, doc="natural frequency of the model", unit="rad/s")
    zeta: float = param(1.0, gt=0.0, doc="relative damping of the model")
    margin: float = param(
        0.7,
        gt=0.0,
        le=1.0,
        doc="fraction of the actuator limits the reference may use (the rest is the feedback's)",
    )
    model: ModelConfig = param(
        default_factory=ModelConfig, doc="nominal model the limits are derived from"
    )
    u_max: float | None = param(None, gt=0.0, doc="speed limit (null: from the model)", unit="m/s")
    a_max: float | None = param(
        None, gt=0.0, doc="along-path acceleration limit (null: from the model)", unit="m/s^2"
    )
    r_max: float | None = param(
        None, gt=0.0, doc="yaw-rate limit (null: from the model)", unit="rad/s"
    )
    j_max: float | None = param(None, gt=0.0, doc="jerk limit (null: from the model)", unit="m/s^3")
    step: float = param(0.01, gt=0.0, le=0.1, doc="internal integration step", unit="s")


@dataclass(frozen=True, slots=True)
class ReferenceLimits:
    """What the reference may ask for."""

    u_max: float
    a_max: float
    r_max: float
    j_max: float


def limits_from_model(
    params: VesselParams, tau_max: tuple[float, float, float], margin: float, speed: float
) -> ReferenceLimits:
    """Limits a boat with ``params`` and force limits ``tau_max`` can fly with ``margin`` of
    them, around the cruise ``speed``:

    * ``u_max``: the speed at which surge damping ``d11(u) u`` takes ``margin tau_u``;
    * ``a_max``: what is left of ``margin tau_u`` at the cruise speed, over m11;
    * ``r_max``: the yaw rate whose sway coupling ``(m11 u + d23(u, 0, 0)) r`` at the cruise
      speed takes ``margin tau_v``, and whose yaw damping ``d33 r`` takes ``margin tau_r``;
    * ``j_max``: the yaw acceleration ``margin tau_r / m33`` at the cruise speed (the normal
      jerk of a turn that builds up its yaw rate), and ``a_max`` per second along the path.
    """
    fu, fv, fr = (margin * abs(t) for t in tau_max)
    lo, hi = 0.0, 50.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if params.d11.at(mid, 0.0, 0.0) * mid < fu else (lo, mid)
    u_max = lo
    u = min(speed, u_max) if speed > 0 else 0.5 * u_max
    a_max = max(fu - params.d11.at(u, 0.0, 0.0) * u, 0.1 * fu) / params.m11
    r_sway = fv / (params.m11 * u + params.d23.at(u, 0.0, 0.0))
    r_yaw = fr / params.d33.at(u, 0.0, 0.0)
    r_max = min(r_sway, r_yaw)
    j_max = max(fr / params.m33 * max(u, 0.05), a_max)
    return ReferenceLimits(u_max, a_max, r_max, j_max)


def exceeds(traj: Trajectory, limits: ReferenceLimits, duration: float, dt: float) -> bool:
    """Whether the exact trajectory asks for more than ``limits`` anywhere in [0, duration]
    (sampled at ``dt``; 1 % tolerance)."""
    n = round(duration / dt)
    for k in range(n + 1):
        ref = traj.reference(k * dt)
        if abs(ref.u_d) > 1.01 * limits.u_max or abs(ref.r_d) > 1.01 * limits.r_max:
            return True
        if abs(ref.u_d_dot) > 1.01 * limits.a_max:
            return True
    return False


def _target(traj: Trajectory, t: float, h: float) -> tuple[float, ...]:
    """Position, velocity, acceleration and jerk (x, y each) of the exact trajectory at t;
    the jerk by a central difference of the acceleration."""
    r = traj.reference(t)
    ra = traj.reference(t + 0.5 * h)
    rb = traj.reference(max(t - 0.5 * h, 0.0))
    span = (t + 0.5 * h) - max(t - 0.5 * h, 0.0)
    jx = (ra.x_d_ddot - rb.x_d_ddot) / span
    jy = (ra.y_d_ddot - rb.y_d_ddot) / span
    return r.x_d, r.y_d, r.x_d_dot, r.y_d_dot, r.x_d_ddot, r.y_d_ddot, jx, jy


class ReferenceModel:
    """The exact trajectory through the reference model (module docstring); a
    :class:`~asvpilot.trajectory.Trajectory` whose samples are computed in time order.

    The model is a recursion from t = 0, so a sample needs every step before it. The steps
    are kept in a window of at most ``2 * window`` internal steps behind the latest one
    asked for (60 s at the default step): a service left tracking for days holds a bounded
    amount, not one state per 10 ms since it started. A time earlier than the window (a
    restart of the trajectory clock) is recomputed from t = 0: the same arithmetic in the
    same order, so the same numbers.
    """

    #: Internal steps kept behind the latest one asked for (before the window is halved).
    window = 6000

    def __init__(
        self,
        exact: Trajectory,
        limits: ReferenceLimits,
        *,
        omega: float = 0.5,
        zeta: float = 1.0,
        step: float = 0.01,
    ) -> None:
        self.exact = exact
        self.limits = limits
        self.w = omega
        self.c2 = (2.0 * zeta + 1.0) * omega * omega
        self.c1 = (2.0 * zeta + 1.0) * omega
        self.h = step
        self.psi0 = exact.reference(0.0).psi_d
        self._restart()

    def _restart(self) -> None:
        """Back to t = 0 (the window emptied)."""
        x, y, vx, vy, ax, ay, _, _ = _target(self.exact, 0.0, self.h)
        # per internal step base + i: state at (base + i) h and the jerk held over that step
        self.base = 0
        self.states: list[tuple[float, float, float, float, float, float]] = [
            (x, y, vx, vy, ax, ay)
        ]
        self.jerks: list[tuple[float, float]] = []
        # the heading held where the model is at rest, per internal step
        self.psi_hold: list[float] = [self.psi0]

    def _jerk(self, k: int) -> tuple[float, float]:
        """The limited jerk of step k (from the state at k h and the target there)."""
        h, lim = self.h, self.limits
        x, y, vx, vy, ax, ay = self.states[k - self.base]
        tx, ty, tvx, tvy, tax, tay, tjx, tjy = _target(self.exact, k * h, h)
        w3 = self.w**3
        jx = tjx + w3 * (tx - x) + self.c2 * (tvx - vx) + self.c1 * (tax - ax)
        jy = tjy + w3 * (ty - y) + self.c2 * (tvy - vy) + self.c1 * (tay - ay)
        # the acceleration that jerk would reach, limited in path coordinates
        nx, ny = ax + h * jx, ay + h * jy
        speed = math.hypot(vx, vy)
        if speed > 1e-6:
            ex, ey = vx / speed, vy / speed
        else:  # at rest: the direction the target pulls in
            d = math.hypot(nx, ny)
            ex, ey = (nx / d, ny / d) if d > 1e-12 else (1.0, 0.0)
        at = nx * ex + ny * ey
        an = -nx * ey + ny * ex
        hi = min(lim.a_max, (lim.u_max - speed) / h)
        at = min(max(at, -lim.a_max), hi)
        an_max = lim.r_max * speed
        an = min(max(an, -an_max), an_max)
        nx, ny = at * ex - an * ey, at * ey + an * ex
        jx, jy = (nx - ax) / h, (ny - ay) / h
        j = math.hypot(jx, jy)
        if j > lim.j_max:
            jx, jy = jx * lim.j_max / j, jy * lim.j_max / j
        return jx, jy

    def _advance_to(self, k: int) -> int:
        """Steps up to k + 1 computed and inside the window; k's index in the window."""
        h = self.h
        if k < self.base:
            self._restart()
        while self.base + len(self.states) <= k + 1:
            n = len(self.states) - 1
            i = self.base + n
            jx, jy = self._jerk(i)
            self.jerks.append((jx, jy))
            st = _propagate(self.states[n], jx, jy, h)
            self.states.append(st)
            if math.hypot(st[2], st[3]) > _REST:
                psi = math.atan2(st[3], st[2])
                if math.cos(psi - self.exact.reference((i + 1) * h).psi_d) < 0.0:
                    psi = wrap_pi(psi + math.pi)  # backing up (see reference)
                self.psi_hold.append(psi)
            else:
                self.psi_hold.append(self.psi_hold[n])
        drop = k - self.base - self.window
        if drop > self.window:  # halve rarely rather than pop every step
            del self.states[:drop], self.jerks[:drop], self.psi_hold[:drop]
            self.base += drop
        return k - self.base

    def reference(self, t: float) -> Reference:
        """The model's reference at ``t`` >= 0 (exact between internal steps)."""
        k = max(0, math.floor(t / self.h + 1e-9))
        i = self._advance_to(k)
        jx, jy = self.jerks[i]
        x, y, vx, vy, ax, ay = _propagate(self.states[i], jx, jy, t - k * self.h)
        if math.hypot(vx, vy) <= _REST:
            # at rest: hold the heading, ask for no rotation; surge speed and acceleration
            # are the model's along the held heading (continuous with the branches below,
            # where |v| and its rate are these projections: zeroing them would step the
            # controllers' feed-forward by m11 a each time the model passes through rest)
            psi = self.psi_hold[i]
            c, s = math.cos(psi), math.sin(psi)
            return Reference(x, y, psi, vx, vy, c * vx + s * vy, 0.0, c * ax + s * ay, 0.0, ax, ay)
        ref = reference_from_curve(x, y, vx, vy, ax, ay, jx, jy, self.psi_hold[i])
        if math.cos(ref.psi_d - self.exact.reference(t).psi_d) < 0.0:
            # the model overshot (it brakes less hard than the trajectory): back up along the
            # path rather than turn around; the reversed heading turns at the same rate
            return ref._replace(
                psi_d=wrap_pi(ref.psi_d + math.pi), u_d=-ref.u_d, u_d_dot=-ref.u_d_dot
            )
        return ref


def _propagate(
    s: tuple[float, float, float, float, float, float], jx: float, jy: float, tau: float
) -> tuple[float, float, float, float, float, float]:
    """The state ``tau`` after ``s`` under constant jerk (exact)."""
    x, y, vx, vy, ax, ay = s
    t2, t3 = tau * tau / 2.0, tau * tau * tau / 6.0
    return (
        x + vx * tau + ax * t2 + jx * t3,
        y + vy * tau + ay * t2 + jy * t3,
        vx + ax * tau + jx * t2,
        vy + ay * tau + jy * t2,
        ax + jx * tau,
        ay + jy * tau,
    )


def build_reference(
    cfg: ReferenceConfig,
    exact: Trajectory,
    *,
    tau_min: tuple[float, float, float],
    tau_max: tuple[float, float, float],
    speed: float,
    duration: float,
    dt: float,
) -> Trajectory:
    """The reference the controllers track: ``exact``, or ``exact`` through the model with
    the limits ``cfg`` gives or :func:`limits_from_model` derives (no model without finite
    actuator limits: there is nothing to respect)."""
    if cfg.type == "exact":
        return exact
    auth = tuple(min(abs(lo), abs(hi)) for lo, hi in zip(tau_min, tau_max, strict=True))
    if not all(math.isfinite(a) for a in auth):
        if cfg.type == "model" and None in (cfg.u_max, cfg.a_max, cfg.r_max, cfg.j_max):
            raise ValueError("reference: model without actuator limits needs every limit")
        if cfg.type == "auto":
            return exact
        auth = (1.0, 1.0, 1.0)
    derived = limits_from_model(
        build_params(cfg.model), (auth[0], auth[1], auth[2]), cfg.margin, speed
    )
    limits = ReferenceLimits(
        cfg.u_max or derived.u_max,
        cfg.a_max or derived.a_max,
        cfg.r_max or derived.r_max,
        cfg.j_max or derived.j_max,
    )
    if cfg.type == "auto" and not exceeds(exact, limits, duration, dt):
        return exact
    return ReferenceModel(exact, limits, omega=cfg.omega, zeta=cfg.zeta, step=cfg.step)
