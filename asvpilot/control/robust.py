"""The robust term gamma of eq. (26), which compensates the bounded disturbance tau_d.

The control law (21) is ``tau = K_c e_c + tau_nn - gamma``. Forms:

``paper``
    ``gamma = -k_d - e_c + e_eta`` with a constant vector k_d, exactly as printed. It only
    adds a constant force bias; the bound in (30) does not follow from it (paper-notes item 4).
    Kept so the paper's runs can be reproduced.
``sign``
    ``gamma = -K_d sgn(e_c) - e_c + e_eta``: aligned with e_c, so that
    ``e_c^T (tau_d + gamma_d) <= ||e_c|| (delta - K_d)`` as (30) needs; chatters.
``tanh``
    ``gamma = -K_d tanh(e_c / eps) - e_c + e_eta``: the chatter-free boundary-layer version;
    the default.

In every form ``+ e_eta`` cancels the cross term ``-e_c^T e_eta`` of V_dot (28) and ``- e_c``
adds damping.
"""

from __future__ import annotations

import math
from typing import Literal

Vec3 = tuple[float, float, float]

__all__ = ["RobustTerm"]

RobustMode = Literal["paper", "sign", "tanh"]


def _sgn(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


class RobustTerm:
    """gamma of eq. (26) in one of its three forms (see module docstring)."""

    __slots__ = ("eps", "k_d", "mode")

    def __init__(
        self, *, mode: RobustMode = "tanh", k_d: Vec3 = (0.5, 0.5, 0.5), eps: float = 0.05
    ) -> None:
        if mode == "tanh" and not eps > 0:
            raise ValueError("the tanh robust term needs eps > 0")
        if mode != "paper" and any(k < 0 for k in k_d):
            raise ValueError("K_d must be >= 0")
        self.mode: RobustMode = mode
        self.k_d = k_d
        self.eps = float(eps)

    def gamma(self, e_c: Vec3, e_eta: Vec3) -> Vec3:
        """gamma(e_c, e_eta) of (26)."""
        k1, k2, k3 = self.k_d
        c1, c2, c3 = e_c
        if self.mode == "tanh":
            inv = 1.0 / self.eps
            b1 = k1 * math.tanh(c1 * inv)
            b2 = k2 * math.tanh(c2 * inv)
            b3 = k3 * math.tanh(c3 * inv)
        elif self.mode == "sign":
            b1, b2, b3 = k1 * _sgn(c1), k2 * _sgn(c2), k3 * _sgn(c3)
        else:
            b1, b2, b3 = k1, k2, k3
        return (-b1 - c1 + e_eta[0], -b2 - c2 + e_eta[1], -b3 - c3 + e_eta[2])
