"""Body-frame tracking error (5)-(6) and the kinematic (backstepping) law (13).

The law is the paper's (13) **with the corrected sign** of the sway row (paper-notes item 1):

    u_c = -k1 e_x + u_d cos(e_psi)
    v_c = -k2 e_y - u_d sin(e_psi)        (the paper prints + u_d sin)
    r_c = -k3 e_psi + r_d

With the printed sign, V1_dot of (12) keeps a term 2 u_d e_y sin(e_psi) and (14) is false; with
this one, nu = nu_c gives exactly V1_dot = -e^T K1 e.

nu_c_dot, needed in the regressor (17)-(18), is computed *exactly* by the chain rule through
(13), with e_dot from the error dynamics (6) at the measured nu (paper-notes item 5). A
backward difference of nu_c is available as a fallback (``nu_c_dot="numeric"``).

Optionally (off in the paper presets) each axis is bounded,
``nu_c = nu_max tanh(raw / nu_max)``, with the exact derivative ``(1 - tanh^2) raw_dot``: for a
17 m initial error the raw law asks for ~50 m/s, which no thruster can give.
"""

from __future__ import annotations

import math
from typing import Literal

from asvpilot.frames import wrap_pi
from asvpilot.trajectory import Reference

Vec3 = tuple[float, float, float]

__all__ = ["KinematicLaw", "body_error", "error_rate"]


def body_error(x: float, y: float, psi: float, ref: Reference) -> Vec3:
    """e_eta = J(psi)^T (eta - eta_d) of eq. (5), heading error wrapped to (-pi, pi]."""
    c = math.cos(psi)
    s = math.sin(psi)
    xe = x - ref.x_d
    ye = y - ref.y_d
    return c * xe + s * ye, -s * xe + c * ye, wrap_pi(psi - ref.psi_d)


def error_rate(e: Vec3, nu: Vec3, u_d: float, r_d: float) -> Vec3:
    """e_eta_dot of the error dynamics (6) at the measured nu."""
    ex, ey, ep = e
    u, v, r = nu
    return (
        u + r * ey - u_d * math.cos(ep),
        v - r * ex + u_d * math.sin(ep),
        r - r_d,
    )


class KinematicLaw:
    """The velocity command nu_c of eq. (13) (sign-corrected) and its time derivative.

    Parameters
    ----------
    k : (k1, k2, k3)
        Positive gains of (13) [1/s]; K1 = diag(k) in (14).
    nu_max : (u, v, r) or None
        Per-axis bound of the tanh-bounded variant [m/s, m/s, rad/s]; None = unbounded (paper).
    nu_c_dot : "exact" or "numeric"
        Chain rule through (6) and (13), or a backward difference of nu_c over ``dt``.
    """

    __slots__ = ("_prev", "k1", "k2", "k3", "nu_c_dot_mode", "nu_max")

    def __init__(
        self,
        k: Vec3,
        *,
        nu_max: Vec3 | None = None,
        nu_c_dot: Literal["exact", "numeric"] = "exact",
    ) -> None:
        if not all(g > 0 for g in k):
            raise ValueError(f"kinematic gains k must be > 0, got {k}")
        if nu_max is not None and not all(m > 0 for m in nu_max):
            raise ValueError(f"nu_max must be > 0 per axis, got {nu_max}")
        self.k1, self.k2, self.k3 = (float(g) for g in k)
        self.nu_max = nu_max
        self.nu_c_dot_mode = nu_c_dot
        self._prev: Vec3 | None = None

    def reset(self) -> None:
        self._prev = None

    def command(self, e: Vec3, nu: Vec3, ref: Reference, dt: float) -> tuple[Vec3, Vec3]:
        """Return (nu_c, nu_c_dot) for body error ``e``, measured ``nu`` and reference ``ref``."""
        ex, ey, ep = e
        u_d = ref.u_d
        r_d = ref.r_d
        ce = math.cos(ep)
        se = math.sin(ep)
        raw_u = -self.k1 * ex + u_d * ce
        raw_v = -self.k2 * ey - u_d * se
        raw_r = -self.k3 * ep + r_d
        if self.nu_c_dot_mode == "exact":
            u, v, r = nu
            exd = u + r * ey - u_d * ce
            eyd = v - r * ex + u_d * se
            epd = r - r_d
            du = -self.k1 * exd + ref.u_d_dot * ce - u_d * se * epd
            dv = -self.k2 * eyd - ref.u_d_dot * se - u_d * ce * epd
            dr = -self.k3 * epd + ref.r_d_dot
        else:
            du = dv = dr = 0.0
        if self.nu_max is not None:
            mu, mv, mr = self.nu_max
            tu = math.tanh(raw_u / mu)
            tv = math.tanh(raw_v / mv)
            tr = math.tanh(raw_r / mr)
            nu_c = (mu * tu, mv * tv, mr * tr)
            du *= 1.0 - tu * tu
            dv *= 1.0 - tv * tv
            dr *= 1.0 - tr * tr
        else:
            nu_c = (raw_u, raw_v, raw_r)
        if self.nu_c_dot_mode == "numeric":
            prev = self._prev
            if prev is None or dt <= 0.0:
                du = dv = dr = 0.0
            else:
                du = (nu_c[0] - prev[0]) / dt
                dv = (nu_c[1] - prev[1]) / dt
                dr = (nu_c[2] - prev[2]) / dt
            self._prev = nu_c
        return nu_c, (du, dv, dr)
