"""The regressor Y(xi) of eq. (17)-(18), **corrected** (paper-notes item 2).

``Y(xi) theta = M nu_c_dot + C(nu) nu + D nu_c`` with theta = [m11, m22, m23, m33, d11, d22,
d23, d32, d33] (m32 = m23) and xi = [nu, nu_c, nu_c_dot] (19). Derived from the paper's own
M, C, D, the rows are

    row 1: [ u_c_dot,  -v r,    -r r,             0,        u_c, 0,   0,   0,   0  ]
    row 2: [ u r,      v_c_dot, r_c_dot,          0,        0,   v_c, r_c, 0,   0  ]
    row 3: [ -u v,     u v,     v_c_dot + u r,    r_c_dot,  0,   0,   0,   v_c, r_c]

The paper prints ``u v`` for ``u r`` in row 2 and omits the ``-r r`` and ``u r`` terms of m23.
Y has 15 non-zeros; the products below use that structure (the controller's hot path). They
are kernels: the components may be floats or (N,) arrays (see :mod:`asvpilot.control.xp`).
"""

from __future__ import annotations

import math
from typing import Any

from asvpilot.control.xp import SCALAR, Namespace

Vec3 = tuple[float, float, float]
Row9 = tuple[float, float, float, float, float, float, float, float, float]

__all__ = [
    "BIAS_FEATURES",
    "DAMPING_FEATURES",
    "N_BIAS",
    "extra_features",
    "extra_features_xp",
    "regressor",
    "regressor_dot",
    "regressor_transpose_dot",
]


def regressor(nu: Vec3, nu_c: Vec3, nu_c_dot: Vec3) -> tuple[Row9, Row9, Row9]:
    """Y(xi) of (18), corrected, as three rows of nine."""
    u, v, r = nu
    uc, vc, rc = nu_c
    ucd, vcd, rcd = nu_c_dot
    return (
        (ucd, -v * r, -r * r, 0.0, uc, 0.0, 0.0, 0.0, 0.0),
        (u * r, vcd, rcd, 0.0, 0.0, vc, rc, 0.0, 0.0),
        (-u * v, u * v, vcd + u * r, rcd, 0.0, 0.0, 0.0, vc, rc),
    )


def regressor_dot(nu: Vec3, nu_c: Vec3, nu_c_dot: Vec3, w: list[float]) -> Vec3:
    """``Y(xi) @ w``: the NN output tau_nn of eq. (22) when w = W."""
    u, v, r = nu
    uc, vc, rc = nu_c
    ucd, vcd, rcd = nu_c_dot
    w0, w1, w2, w3, w4, w5, w6, w7, w8 = w
    uv = u * v
    ur = u * r
    return (
        ucd * w0 - v * r * w1 - r * r * w2 + uc * w4,
        ur * w0 + vcd * w1 + rcd * w2 + vc * w5 + rc * w6,
        uv * (w1 - w0) + (vcd + ur) * w2 + rcd * w3 + vc * w7 + rc * w8,
    )


def regressor_transpose_dot(nu: Vec3, nu_c: Vec3, nu_c_dot: Vec3, e: Vec3) -> Row9:
    """``Y(xi)^T @ e``: the gradient direction of the learning law (38) when e = e_c."""
    u, v, r = nu
    uc, vc, rc = nu_c
    ucd, vcd, rcd = nu_c_dot
    e1, e2, e3 = e
    uv = u * v
    ur = u * r
    return (
        ucd * e1 + ur * e2 - uv * e3,
        -v * r * e1 + vcd * e2 + uv * e3,
        -r * r * e1 + rcd * e2 + (vcd + ur) * e3,
        rcd * e3,
        uc * e1,
        vc * e2,
        rc * e2,
        vc * e3,
        rc * e3,
    )


#: Names of the row-local extra columns, per option (see :func:`extra_features`).
DAMPING_FEATURES = (
    ("|u| u_c", "u^2 u_c"),
    ("|v| v_c", "|r| v_c", "|v| r_c", "|r| r_c"),
    ("|v| v_c", "|r| v_c", "|v| r_c", "|r| r_c"),
)
BIAS_FEATURES = {
    "none": ((), (), ()),
    "body": (("1",), ("1",), ("1",)),
    "earth": (("1", "cos psi", "sin psi"),) * 3,
}


def extra_features(
    nu: Vec3, nu_c: Vec3, psi: float, *, damping: bool, bias: str
) -> tuple[list[float], list[float], list[float]]:
    """Extra regressor columns beyond (18), one list per row (each column acts on one row).

    ``damping``: the speed-dependent parts of D(nu) nu_c of the Skjetne model, in the paper's
    ``D nu_c`` form (surge ``|u| u_c, u^2 u_c``; sway and yaw ``|v| v_c, |r| v_c, |v| r_c,
    |r| r_c``), so W need not absorb the damping's speed dependence (with them, theta is
    constant for the Skjetne plant). ``bias``: ``body`` adds a constant body-frame force per
    axis; ``earth`` adds, per axis, ``cos psi`` and ``sin psi`` too, which spans any force that
    is fixed in the earth frame (e.g. the drag of a steady current) seen in the body frame.
    """
    if bias not in BIAS_FEATURES:
        raise ValueError(f"unknown regressor bias {bias!r}")
    return extra_features_xp(
        SCALAR, nu, nu_c, math.cos(psi), math.sin(psi), damping=damping, n_bias=N_BIAS[bias]
    )


#: Bias columns per row, per ``bias`` option.
N_BIAS = {"none": 0, "body": 1, "earth": 3}


def extra_features_xp(
    xp: Namespace, nu: Any, nu_c: Any, c: Any, s: Any, *, damping: bool, n_bias: int
) -> tuple[list[Any], list[Any], list[Any]]:
    """:func:`extra_features` over ``xp`` (kernel): ``c, s = cos psi, sin psi``; ``n_bias``
    is 0 (none), 1 (body) or 3 (earth)."""
    u, v, r = nu
    uc, vc, rc = nu_c
    f1: list[Any] = []
    f2: list[Any] = []
    f3: list[Any] = []
    if damping:
        au, av, ar = xp.abs(u), xp.abs(v), xp.abs(r)
        f1 += (au * uc, u * u * uc)
        row = [av * vc, ar * vc, av * rc, ar * rc]
        f2 += row
        f3 += row
    if n_bias == 1:
        f1.append(1.0)
        f2.append(1.0)
        f3.append(1.0)
    elif n_bias == 3:
        f1 += (1.0, c, s)
        f2 += (1.0, c, s)
        f3 += (1.0, c, s)
    return f1, f2, f3
