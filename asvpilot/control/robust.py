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

**The discrete stability limit** (``tanh`` form, when built with ``inertia``). Inside its layer
the tanh term is a gain ``K_d / eps`` on e_c, beside ``K_c + 1`` from (21) and (26) and the
``M k_i`` that the exact nu_c_dot feeds back through the learned inertia. Sampled at dt, the
velocity loop of axis i is ``e_{k+1} ~ (1 - rho_i) e_k`` with
``rho_i = (K_c,i + 1 + K_d,i / eps) dt / m_i + k_i dt``: unstable for rho_i > 2, a limit
cycle long before (issue 18: realistic-circle at 10 Hz, +-1.8 N m in yaw). With a lower bound
m_i of the inertia, the in-layer slope is capped per step at
``(rho (m_i / dt) - m_i k_i - K_c,i - 1)`` (>= 0), so that rho_i <= ``rho`` (default 1: the
deadbeat boundary, beyond which the sampled loop alternates sign, the seed of the period-2
cycle); ``eps`` is then the *smallest* boundary
layer, reached where the rate allows it.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from asvpilot.control.xp import SCALAR, Namespace

Vec3 = tuple[float, float, float]

__all__ = ["RobustTerm"]

RobustMode = Literal["paper", "sign", "tanh"]


def _inv(x: Any) -> Any:
    """1 / x, 0 where x is 0 (a zero gain needs no slope)."""
    if isinstance(x, np.ndarray):
        return np.where(x > 0.0, 1.0 / np.where(x > 0.0, x, 1.0), 0.0)
    return 1.0 / x if x > 0.0 else 0.0


def _b_tanh(
    xp: Namespace, rt: RobustTerm, c1: Any, c2: Any, c3: Any, dt: float
) -> tuple[Any, Any, Any]:
    k1, k2, k3 = rt.k_d
    if rt._cap is None:
        inv = rt.inv_eps
        return k1 * xp.tanh(c1 * inv), k2 * xp.tanh(c2 * inv), k3 * xp.tanh(c3 * inv)
    i1, i2, i3 = rt.slopes(dt)
    return k1 * xp.tanh(c1 * i1), k2 * xp.tanh(c2 * i2), k3 * xp.tanh(c3 * i3)


def _b_sign(
    xp: Namespace, rt: RobustTerm, c1: Any, c2: Any, c3: Any, dt: float
) -> tuple[Any, Any, Any]:
    k1, k2, k3 = rt.k_d
    return k1 * xp.sign(c1), k2 * xp.sign(c2), k3 * xp.sign(c3)


def _b_paper(
    xp: Namespace, rt: RobustTerm, c1: Any, c2: Any, c3: Any, dt: float
) -> tuple[Any, Any, Any]:
    return rt.k_d


_FORMS = {"tanh": _b_tanh, "sign": _b_sign, "paper": _b_paper}


class RobustTerm:
    """gamma of eq. (26) in one of its three forms (see module docstring); the form's kernel
    is picked at construction, ``xp`` binds it to floats or (N,) arrays."""

    __slots__ = ("_b", "_cap", "eps", "inv_eps", "k_d", "mode", "xp")

    def __init__(
        self,
        *,
        mode: RobustMode = "tanh",
        k_d: Vec3 = (0.5, 0.5, 0.5),
        eps: float = 0.05,
        inertia: Vec3 | None = None,
        rho: float = 1.0,
        k: Vec3 = (0.0, 0.0, 0.0),
        K_c: Vec3 = (0.0, 0.0, 0.0),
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
        # per axis (rho m_i, m_i k_i + K_c,i + 1, 1 / K_d,i) of the discrete limit, or None
        self._cap: Any = None
        if inertia is not None and mode == "tanh":
            if not rho > 0 or any(not m > 0 for m in inertia):
                raise ValueError("the discrete limit needs rho > 0 and inertia > 0 per axis")
            self._cap = tuple(
                (rho * inertia[i], inertia[i] * k[i] + K_c[i] + 1.0, _inv(k_d[i])) for i in range(3)
            )

    def slopes(self, dt: float) -> tuple[Any, Any, Any]:
        """1 / eps per axis at the period ``dt``: ``1 / eps``, capped by the discrete limit."""
        inv = self.inv_eps
        cap = self._cap
        if cap is None or dt <= 0.0:
            return inv, inv, inv
        xp = self.xp
        out = [xp.clip((a / dt - b) * c, 0.0, inv) for a, b, c in cap]
        return out[0], out[1], out[2]

    def gamma(self, e_c: Any, e_eta: Any, dt: float = 0.0) -> tuple[Any, Any, Any]:
        """gamma(e_c, e_eta) of (26) (kernel); ``dt`` is the period the discrete limit uses."""
        c1, c2, c3 = e_c
        b1, b2, b3 = self._b(self.xp, self, c1, c2, c3, dt)
        return (-b1 - c1 + e_eta[0], -b2 - c2 + e_eta[1], -b3 - c3 + e_eta[2])
