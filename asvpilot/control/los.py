"""Baseline for underactuated hulls: LOS guidance + PID speed and yaw-rate loops.

What ArduPilot Rover runs on a boat in AUTO/GUIDED, reduced to its structure: a guidance law
turns the cross-track error into a desired course (ArduPilot: L1 with an optional cross-track
integrator, ``NAVL1_XTRACK_I``; here the line-of-sight law of Fossen 2021, *Handbook*, ch. 12,
with the same integrator: an integral LOS as in Borhaug, Pavlov & Pettersen 2008), a heading
loop turns the heading error into a desired yaw rate (ArduPilot ``ATC_STR_ANG_P``, limited by
``ATC_STR_RAT_MAX``), and two PIDs with feed-forward drive the yaw moment from the yaw-rate
error (``ATC_STR_RAT_FF/P/I/D``) and the surge force from the speed error (``ATC_SPEED_FF``
(as a force per speed) ``/P/I``). Both integrators hold while their axis is clipped (ArduPilot
``limit`` flags).

The path is the reference trajectory's tangent line at the reference point ``p_d(t)``
(chi_p = atan2(y_d_dot, x_d_dot)): cross-track ``e = -(x - x_d) sin chi_p + (y - y_d) cos
chi_p``, along-track ``s = (x - x_d) cos chi_p + (y - y_d) sin chi_p``. The desired course is
``chi_d = chi_p - atan((e + k_i z) / Delta)``, ``z_dot = Delta e / (Delta^2 + (e + k_i z)^2)``
(ILOS), the desired speed ``U_d = max(0, U_p - k_s s)`` (U_p the reference's speed: the
along-track feedback that makes it a trajectory tracker, which ArduPilot's waypoint mode
lacks), the desired yaw rate ``r_d = clip(r_ff + K_psi wrap(chi_d - psi), +/- r_max)``, r_ff
the reference's r_d. Heading is steered to the course; the integrator removes the crab.
"""

from __future__ import annotations

from typing import Any

from asvpilot.control.base import Limits, Saturation, StepReport
from asvpilot.control.kinematic import body_error_xp
from asvpilot.control.xp import SCALAR, Namespace

__all__ = ["LOSPIDController"]


class LOSPIDController:
    """LOS guidance + PID speed / yaw-rate loops (see module docstring); tau = (X, 0, N)."""

    __slots__ = (
        "_first",
        "_ir",
        "_iu",
        "_r_prev",
        "_z",
        "delta",
        "ff_r",
        "ff_u",
        "k_i",
        "k_psi",
        "k_s",
        "kd_r",
        "ki_r",
        "ki_u",
        "kp_r",
        "kp_u",
        "name",
        "r_max",
        "saturation",
        "xp",
    )

    def __init__(
        self,
        *,
        delta: float,
        k_i: float,
        k_s: float,
        k_psi: float,
        r_max: float,
        ff_u: float,
        kp_u: float,
        ki_u: float,
        ff_r: float,
        kp_r: float,
        ki_r: float,
        kd_r: float,
        saturation: Limits | None = None,
        name: str = "los_pid",
        xp: Namespace = SCALAR,
    ) -> None:
        if not (delta > 0 and r_max > 0):
            raise ValueError("LOS needs delta > 0 and r_max > 0")
        gains = (k_i, k_s, k_psi, ff_u, kp_u, ki_u, ff_r, kp_r, ki_r, kd_r)
        if not all(g >= 0 for g in gains):
            raise ValueError("LOS/PID gains must be >= 0")
        self.delta = float(delta)
        self.k_i = float(k_i)
        self.k_s = float(k_s)
        self.k_psi = float(k_psi)
        self.r_max = float(r_max)
        self.ff_u, self.kp_u, self.ki_u = float(ff_u), float(kp_u), float(ki_u)
        self.ff_r, self.kp_r, self.ki_r, self.kd_r = float(ff_r), float(kp_r), float(ki_r), kd_r
        self.saturation: Limits = saturation or Saturation()
        self.name = name
        self.xp = xp
        self.reset()

    def reset(self) -> None:
        self._z: Any = 0.0
        self._iu: Any = 0.0
        self._ir: Any = 0.0
        self._r_prev: Any = 0.0
        self._first = True

    def set_learning(self, enabled: bool) -> None:
        """No adaptation to switch."""

    def step(self, eta: Any, nu: Any, ref: Any, dt: float) -> StepReport:
        """One control step (kernel)."""
        xp = self.xp
        x, y, psi = eta
        u, v, r = nu
        if self._first:
            self._r_prev = r
            self._first = False
        chi_p = xp.atan2(ref.y_d_dot, ref.x_d_dot)
        cp = xp.cos(chi_p)
        sp = xp.sin(chi_p)
        dx = x - ref.x_d
        dy = y - ref.y_d
        e = -dx * sp + dy * cp
        s_al = dx * cp + dy * sp
        dl = self.delta
        ez = e + self.k_i * self._z
        chi_d = chi_p - xp.atan2(ez, dl)
        u_p = xp.sqrt(ref.x_d_dot * ref.x_d_dot + ref.y_d_dot * ref.y_d_dot)
        u_d = u_p - self.k_s * s_al
        u_d = xp.where(u_d > 0.0, u_d, 0.0)
        r_d = xp.clip(ref.r_d + self.k_psi * xp.wrap_pi(chi_d - psi), -self.r_max, self.r_max)
        e_u = u_d - u
        e_r = r_d - r
        r_dot = (r - self._r_prev) / dt if dt > 0.0 else 0.0 * r
        self._r_prev = r
        cmd_u = self.ff_u * u_d + self.kp_u * e_u + self.ki_u * self._iu
        cmd_r = self.ff_r * r_d + self.kp_r * e_r + self.ki_r * self._ir - self.kd_r * r_dot
        tau, sat, act = self.saturation.limit(xp, cmd_u, 0.0 * cmd_u, cmd_r, nu)
        if dt > 0.0:
            self._iu = self._iu + xp.where(sat[0], 0.0, dt * e_u)
            self._ir = self._ir + xp.where(sat[2], 0.0, dt * e_r)
            self._z = self._z + dt * dl * e / (dl * dl + ez * ez)
        e_cg = body_error_xp(xp, x, y, psi, ref)
        zero = 0.0 * u
        return StepReport(
            (cmd_u, zero, cmd_r),
            tau,
            e_cg,
            (e_u, zero, e_r),
            (u_d, v, r_d),
            zero,
            (),
            sat,
            act,
        )
