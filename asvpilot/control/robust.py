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

from typing import Any, Literal

import numpy as np

from asvpilot.control.xp import SCALAR, Namespace

Vec3 = tuple[float, float, float]

__all__ = ["RobustTerm"]

RobustMode = Literal["paper", "sign", "tanh"]


def _b_tanh(xp: Namespace, rt: RobustTerm, c1: Any, c2: Any, c3: Any) -> tuple[Any, Any, Any]:
    k1, k2, k3 = rt.k_d
    inv = rt.inv_eps
    return k1 * xp.tanh(c1 * inv), k2 * xp.tanh(c2 * inv), k3 * xp.tanh(c3 * inv)


def _b_sign(xp: Namespace, rt: RobustTerm, c1: Any, c2: Any, c3: Any) -> tuple[Any, Any, Any]:
    k1, k2, k3 = rt.k_d
    return k1 * xp.sign(c1), k2 * xp.sign(c2), k3 * xp.sign(c3)


def _b_paper(xp: Namespace, rt: RobustTerm, c1: Any, c2: Any, c3: Any) -> tuple[Any, Any, Any]:
    return rt.k_d


_FORMS = {"tanh": _b_tanh, "sign": _b_sign, "paper": _b_paper}


class RobustTerm:
    """gamma of eq. (26) in one of its three forms (see module docstring); the form's kernel
    is picked at construction, ``xp`` binds it to floats or (N,) arrays."""

    __slots__ = ("_b", "eps", "inv_eps", "k_d", "mode", "xp")

    def __init__(
        self,
        *,
        mode: RobustMode = "tanh",
        k_d: Vec3 = (0.5, 0.5, 0.5),
        eps: float = 0.05,
        xp: Namespace = SCALAR,
    ) -> None:
        if mode not in _FORMS:
            raise ValueError(f"unknown robust form {mode!r}")
        if mode == "tanh" and not bool(np.all(np.asarray(eps) > 0)):
            raise ValueError("the tanh robust term needs eps > 0")
        if mode != "paper" and bool(np.any(np.asarray(k_d, dtype=float) < 0)):
            raise ValueError("K_d must be >= 0")
        self.mode: RobustMode = mode
        self.k_d = k_d
        self.eps = eps if isinstance(eps, np.ndarray) else float(eps)
        self.inv_eps = 1.0 / self.eps if mode == "tanh" else 0.0
        self._b = _FORMS[mode]
        self.xp = xp

    def gamma(self, e_c: Any, e_eta: Any) -> tuple[Any, Any, Any]:
        """gamma(e_c, e_eta) of (26) (kernel)."""
        c1, c2, c3 = e_c
        b1, b2, b3 = self._b(self.xp, self, c1, c2, c3)
        return (-b1 - c1 + e_eta[0], -b2 - c2 + e_eta[1], -b3 - c3 + e_eta[2])
