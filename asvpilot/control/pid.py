"""PID baseline, eq. (39), in the earth frame with the force rotated into the body frame.

    tau_earth = -K_P eta_e - K_D eta_e_dot - K_I int eta_e        (39)
    tau       = J(psi)^T tau_earth                                 (paper-notes item 7)

eta_e = eta - eta_d (heading wrapped); eta_e_dot = J(psi) nu - eta_d_dot uses the measured
velocities rather than a differentiated error. The integral is forward Euler over dt and is
not updated in a step where any axis saturated (conditional integration, anti-windup).
Gains default to the paper's K_P = diag(1, 1, 0.5), K_D = diag(6, 6, 1),
K_I = diag(0.05, 0.04, 0.05).

:func:`pole_placement_gains` tunes the same law on a nominal model instead: per axis the
plant is taken as ``m x'' + d x' = F`` (x, y: the mean of surge and sway mass and zero-speed
damping; yaw: m33, d33(0)), and the three closed-loop poles are placed at ``-omega``:
``m s^3 + (d + K_D) s^2 + K_P s + K_I = m (s + omega)^3``.
"""

from __future__ import annotations

from typing import Any

from asvpilot.control.base import Limits, Saturation, StepReport
from asvpilot.control.xp import SCALAR, Namespace
from asvpilot.model import VesselParams

Vec3 = tuple[float, float, float]

__all__ = ["PIDController", "pole_placement_gains"]


def pole_placement_gains(p: VesselParams, omega: Vec3) -> tuple[Vec3, Vec3, Vec3]:
    """(K_P, K_D, K_I) placing the triple pole of each axis at ``-omega`` [rad/s]."""
    d0 = p.damping(0.0, 0.0, 0.0)
    m_xy = 0.5 * (p.m11 + p.m22)
    d_xy = 0.5 * (d0[0][0] + d0[1][1])
    axes = ((m_xy, d_xy), (m_xy, d_xy), (p.m33, d0[2][2]))
    kp, kd, ki = [], [], []
    for (m, d), w in zip(axes, omega, strict=True):
        kp.append(3.0 * m * w * w)
        kd.append(max(0.0, 3.0 * m * w - d))
        ki.append(m * w**3)
    return (kp[0], kp[1], kp[2]), (kd[0], kd[1], kd[2]), (ki[0], ki[1], ki[2])


class PIDController:
    """Earth-frame PID (39) whose output is rotated into the body frame (a kernel over ``xp``:
    floats for one vessel, (N,) arrays for a batch)."""

    __slots__ = (
        "K_D",
        "K_I",
        "K_P",
        "_integral",
        "anti_windup",
        "learning",
        "name",
        "saturation",
        "xp",
    )

    def __init__(
        self,
        *,
        K_P: Vec3,
        K_D: Vec3,
        K_I: Vec3,
        saturation: Limits | None = None,
        anti_windup: bool = True,
        name: str = "pid",
        xp: Namespace = SCALAR,
    ) -> None:
        self.name = name
        self.K_P, self.K_D, self.K_I = K_P, K_D, K_I
        self.saturation: Limits = saturation or Saturation()
        self.anti_windup = anti_windup
        self._integral: list[Any] = [0.0, 0.0, 0.0]
        self.learning = True
        self.xp = xp

    def reset(self) -> None:
        self._integral = [0.0, 0.0, 0.0]

    def set_learning(self, enabled: bool) -> None:
        """PID has no learning; freezing it freezes the integrator."""
        self.learning = enabled

    def step(self, eta: Any, nu: Any, ref: Any, dt: float) -> StepReport:
        xp = self.xp
        x, y, psi = eta
        u, v, r = nu
        c, s = xp.cos(psi), xp.sin(psi)
        ex, ey, ep = x - ref.x_d, y - ref.y_d, xp.wrap_pi(psi - ref.psi_d)
        exd = c * u - s * v - ref.x_d_dot
        eyd = s * u + c * v - ref.y_d_dot
        epd = r - ref.r_d
        kp, kd, ki = self.K_P, self.K_D, self.K_I
        ig = self._integral
        fx = -kp[0] * ex - kd[0] * exd - ki[0] * ig[0]
        fy = -kp[1] * ey - kd[1] * eyd - ki[1] * ig[1]
        fn = -kp[2] * ep - kd[2] * epd - ki[2] * ig[2]
        cmd = (c * fx + s * fy, -s * fx + c * fy, fn)
        tau, sat, act = self.saturation.limit(xp, cmd[0], cmd[1], cmd[2], nu)
        if self.learning and dt > 0.0:
            new = (ig[0] + dt * ex, ig[1] + dt * ey, ig[2] + dt * ep)
            if self.anti_windup:  # conditional integration: hold while any axis is clipped
                hold = xp.any3(sat[0], sat[1], sat[2])
                new = (xp.where(hold, ig[0], new[0]), xp.where(hold, ig[1], new[1]),
                       xp.where(hold, ig[2], new[2]))  # fmt: skip
            self._integral = list(new)
        zero = (0.0, 0.0, 0.0)
        return StepReport(cmd, tau, (ex, ey, ep), zero, zero, 0.0, (), sat, act)
