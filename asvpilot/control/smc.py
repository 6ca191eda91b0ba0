"""Sliding-mode baseline, eq. (40) (Cheng, Yi & Zhao 2007), with a nominal model.

The printed (40) is garbled (``M nu_r`` for ``M nu_r_dot``; paper-notes item 7). Implemented:

    eta_e   = eta - eta_d,             s = eta_e_dot + Lambda eta_e
    eta_r'  = eta_d' - Lambda eta_e,   nu_r = J^-1(psi) eta_r'
    tau     = M nu_r_dot + C(nu) nu_r + D(nu) nu_r + [C_eta + D_eta] s - M_eta [L s + K sgn(s)]

with ``M_eta = M J^-1``, ``C_eta = [C(nu) - M J^-1 J_dot] J^-1``, ``D_eta = D(nu) J^-1`` and
nominal M, C, D. On the nominal model this gives ``s_dot = -L s - K sgn(s)`` exactly. It is
evaluated in the algebraically equal form
``M nu_r_dot + (C + D) nu - M J^T [J_dot (nu - nu_r) + L s + K sgn(s)]``.
``boundary_layer > 0`` replaces sgn(s) by tanh(s / boundary_layer). Defaults are the paper's
L = diag(1, 5, 5), K = diag(0.1, 0.1, 0.1), Lambda = I.
"""

from __future__ import annotations

from typing import Any

from asvpilot.control.base import Limits, Saturation, StepReport
from asvpilot.control.xp import SCALAR, Namespace
from asvpilot.model import VesselParams

Vec3 = tuple[float, float, float]

__all__ = ["SMCController"]


def _tanh_layer(xp: Namespace, z: Any, bl: Any) -> Any:
    return xp.tanh(z / bl)


def _sign(xp: Namespace, z: Any, bl: Any) -> Any:
    return xp.sign(z)


class SMCController:
    """Model-based sliding-mode tracking controller (40) on a nominal :class:`VesselParams`
    (a kernel over ``xp``: floats for one vessel, (N,) arrays for a batch)."""

    __slots__ = ("K", "L", "Lambda", "_switch", "boundary_layer", "name", "nominal",
                 "saturation", "xp")  # fmt: skip

    def __init__(
        self,
        *,
        nominal: VesselParams,
        L: Vec3,
        K: Vec3,
        Lambda: Vec3,
        boundary_layer: float = 0.0,
        saturation: Limits | None = None,
        name: str = "smc",
        xp: Namespace = SCALAR,
    ) -> None:
        self.name = name
        self.nominal = nominal
        self.L, self.K, self.Lambda = L, K, Lambda
        self.boundary_layer = boundary_layer
        self._switch = _tanh_layer if boundary_layer > 0.0 else _sign
        self.saturation: Limits = saturation or Saturation()
        self.xp = xp

    def reset(self) -> None:
        """SMC is static: nothing to reset."""

    def set_learning(self, enabled: bool) -> None:
        """SMC does not adapt."""

    def step(self, eta: Any, nu: Any, ref: Any, dt: float) -> StepReport:
        xp = self.xp
        x, y, psi = eta
        u, v, r = nu
        c, s_ = xp.cos(psi), xp.sin(psi)
        lam = self.Lambda
        ee = (x - ref.x_d, y - ref.y_d, xp.wrap_pi(psi - ref.psi_d))
        eta_dot = (c * u - s_ * v, s_ * u + c * v, r)
        etad_dot = (ref.x_d_dot, ref.y_d_dot, ref.r_d)
        etad_ddot = (ref.x_d_ddot, ref.y_d_ddot, ref.r_d_dot)
        ee_dot = tuple(eta_dot[i] - etad_dot[i] for i in range(3))
        er_dot = tuple(etad_dot[i] - lam[i] * ee[i] for i in range(3))
        er_ddot = tuple(etad_ddot[i] - lam[i] * ee_dot[i] for i in range(3))
        sv = tuple(ee_dot[i] + lam[i] * ee[i] for i in range(3))
        # nu_r = J^T eta_r_dot; nu_r_dot = J^T eta_r_ddot + (d/dt J^T) eta_r_dot.
        nur = (c * er_dot[0] + s_ * er_dot[1], -s_ * er_dot[0] + c * er_dot[1], er_dot[2])
        nur_dot = (
            c * er_ddot[0] + s_ * er_ddot[1] + r * (-s_ * er_dot[0] + c * er_dot[1]),
            -s_ * er_ddot[0] + c * er_ddot[1] + r * (-c * er_dot[0] - s_ * er_dot[1]),
            er_ddot[2],
        )
        p = self.nominal
        M = p.mass_matrix()
        C = p.coriolis(u, v, r)
        D = p.damping(u, v, r)
        # J_dot (nu - nu_r): J_dot = r [[-s, -c, 0], [c, -s, 0], [0, 0, 0]].
        a, b = u - nur[0], v - nur[1]
        jd = (r * (-s_ * a - c * b), r * (c * a - s_ * b), 0.0)
        bl = self.boundary_layer
        sw = self._switch
        sg = (sw(xp, sv[0], bl), sw(xp, sv[1], bl), sw(xp, sv[2], bl))
        q = tuple(jd[i] + self.L[i] * sv[i] + self.K[i] * sg[i] for i in range(3))
        jtq = (c * q[0] + s_ * q[1], -s_ * q[0] + c * q[1], q[2])
        inner = tuple(nur_dot[i] - jtq[i] for i in range(3))
        cmd = tuple(
            sum([M[i][j] * inner[j] + (C[i][j] + D[i][j]) * nu[j] for j in range(3)])
            for i in range(3)
        )
        tau, sat, act = self.saturation.limit(xp, cmd[0], cmd[1], cmd[2], nu)
        return StepReport(cmd, tau, ee, (0.0, 0.0, 0.0), nur, 0.0, (), sat, act)
