"""3-DOF surface-vessel model structure and the Cybership II parameter sets.

The structure is the paper's eq. (7): ``M nu_dot + C(nu) nu + D(nu) nu + tau_d = tau`` with

- ``M = [[m11, 0, 0], [0, m22, m23], [0, m23, m33]]`` (m32 = m23),
- ``C(nu) = [[0, 0, c13], [0, 0, c23], [-c13, -c23, 0]]``, ``c13 = -m22 v - m23 r``,
  ``c23 = m11 u`` (skew-symmetric, Property 2),
- ``D(nu) = [[d11, 0, 0], [0, d22, d23], [0, d32, d33]]`` where each ``d_ij`` is
  ``c0 + c_u |u| + c_uu u^2 + c_v |v| + c_r |r|``.

It lives here, not in the simulator, because the SMC baseline (eq. (40)) needs the same
structure with *nominal* parameters while the plant uses the *true* ones.

Parameter sets (see ``docs/deviations.md`` for provenance; none is checked here against the
original PDFs):

``skjetne2004``
    Skjetne, Smogeli & Fossen (2004), the usual Cybership II default.
``tee_ge2006``
    The Tee & Ge (2006) lineage: m23 = 1.0115 and d32 = +0.0313 + 3.96|v| + 0.13|r|.
``fbs2003_linear``
    A linear set, D = [[2, 0, 0], [0, 7, 0.1], [0, 0.1, 0.5]], with the Skjetne mass matrix.
``otter``
    The Otter USV (twin-hull catamaran, L = 2 m, 55 kg + 25 kg payload) of Fossen's MSS Python
    vehicle ``otter`` (Fossen 2021, *Handbook of Marine Craft Hydrodynamics and Motion
    Control*, 2nd ed.), reduced to surge, sway, yaw (see ``docs/underactuated.md``; the
    reduction is recomputed from the published data in ``tests/unit/test_hulls.py``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from asvpilot.config import Ctx, param

__all__ = [
    "PARAMETER_SETS",
    "DampingTerm",
    "ModelConfig",
    "VesselParams",
    "build_params",
]

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

DAMPING_NAMES = ("d11", "d22", "d23", "d32", "d33")
MASS_NAMES = ("m11", "m22", "m23", "m33")
#: Order of the paper's parameter vector theta (Section 3.2, before eq. (17)).
THETA_NAMES = ("m11", "m22", "m23", "m33", "d11", "d22", "d23", "d32", "d33")


@dataclass(frozen=True, slots=True)
class DampingTerm:
    """One speed-dependent damping coefficient ``c0 + c_u|u| + c_uu u^2 + c_v|v| + c_r|r|``."""

    c0: float
    c_u: float = 0.0
    c_uu: float = 0.0
    c_v: float = 0.0
    c_r: float = 0.0

    def at(self, u: float, v: float, r: float) -> float:
        """The coefficient's value at body velocities (u, v, r)."""
        return (
            self.c0 + self.c_u * abs(u) + self.c_uu * u * u + self.c_v * abs(v) + self.c_r * abs(r)
        )

    def scaled(self, k: float) -> DampingTerm:
        return DampingTerm(self.c0 * k, self.c_u * k, self.c_uu * k, self.c_v * k, self.c_r * k)


@dataclass(frozen=True, slots=True)
class VesselParams:
    """Inertia (rigid body + added mass) and damping of a 3-DOF vessel model (eq. (7))."""

    name: str
    m11: float
    m22: float
    m23: float
    m33: float
    d11: DampingTerm
    d22: DampingTerm
    d23: DampingTerm
    d32: DampingTerm
    d33: DampingTerm

    def mass_matrix(self) -> Mat3:
        """M of eq. (7), symmetric (m32 = m23)."""
        return ((self.m11, 0.0, 0.0), (0.0, self.m22, self.m23), (0.0, self.m23, self.m33))

    def coriolis(self, u: float, v: float, r: float) -> Mat3:
        """C(nu) of eq. (7), skew-symmetric."""
        c13 = -self.m22 * v - self.m23 * r
        c23 = self.m11 * u
        return ((0.0, 0.0, c13), (0.0, 0.0, c23), (-c13, -c23, 0.0))

    def damping(self, u: float, v: float, r: float) -> Mat3:
        """D(nu) of eq. (7), evaluated at (u, v, r)."""
        return (
            (self.d11.at(u, v, r), 0.0, 0.0),
            (0.0, self.d22.at(u, v, r), self.d23.at(u, v, r)),
            (0.0, self.d32.at(u, v, r), self.d33.at(u, v, r)),
        )

    def acceleration(self, nu: Vec3, tau: Vec3) -> Vec3:
        """nu_dot = M^-1 (tau - C(nu) nu - D(nu) nu) of eq. (7) (tau_d folded into tau)."""
        u, v, r = nu
        M, C, D = self.mass_matrix(), self.coriolis(u, v, r), self.damping(u, v, r)
        f = [tau[i] - sum((C[i][j] + D[i][j]) * nu[j] for j in range(3)) for i in range(3)]
        det = M[1][1] * M[2][2] - M[1][2] * M[2][1]
        return (
            f[0] / M[0][0],
            (M[2][2] * f[1] - M[1][2] * f[2]) / det,
            (M[1][1] * f[2] - M[2][1] * f[1]) / det,
        )

    def theta(self, u: float = 0.0, v: float = 0.0, r: float = 0.0) -> tuple[float, ...]:
        """The paper's theta (before eq. (17)) with the damping evaluated at (u, v, r)."""
        return (
            self.m11,
            self.m22,
            self.m23,
            self.m33,
            self.d11.at(u, v, r),
            self.d22.at(u, v, r),
            self.d23.at(u, v, r),
            self.d32.at(u, v, r),
            self.d33.at(u, v, r),
        )

    def scaled(self, *, mass: float = 1.0, damping: float = 1.0) -> VesselParams:
        """All inertia terms times ``mass``, all damping coefficients times ``damping``."""
        return dataclasses.replace(
            self,
            m11=self.m11 * mass,
            m22=self.m22 * mass,
            m23=self.m23 * mass,
            m33=self.m33 * mass,
            **{n: getattr(self, n).scaled(damping) for n in DAMPING_NAMES},
        )


_SKJETNE = VesselParams(
    name="skjetne2004",
    m11=25.8,
    m22=33.8,
    m23=1.0948,
    m33=2.76,
    d11=DampingTerm(0.72253, c_u=1.32742, c_uu=5.86643),
    d22=DampingTerm(0.88965, c_v=36.47287, c_r=0.805),
    d23=DampingTerm(7.250, c_v=0.845, c_r=3.450),
    d32=DampingTerm(-0.03130, c_v=-3.95645, c_r=-0.130),
    d33=DampingTerm(1.900, c_v=-0.080, c_r=0.750),
)

# Otter USV, 3-DOF: the (u, v, r) block of MSS otter's 6-DOF M = M_RB + M_A (CG and payload
# offsets included: m23 = m x_g); linear damping X_u = 24.4 g / U_max, Y_v = m22 / T_sway,
# N_r = m33 / T_yaw (T = 1 s), otter's nonlinear yaw damping 10 N_r |r| r, and its strip-theory
# cross-flow drag (Hoerner C_d(B/2T) = 1.004) as |v| v and |r| r terms (cross terms dropped).
_OTTER = VesselParams(
    name="otter",
    m11=85.5,
    m22=162.5,
    m23=12.25,
    m33=42.65145,
    d11=DampingTerm(77.55443),
    d22=DampingTerm(162.5, c_v=201.04),
    d23=DampingTerm(0.0),
    d32=DampingTerm(0.0),
    d33=DampingTerm(42.65145, c_r=476.77),
)

PARAMETER_SETS: dict[str, VesselParams] = {
    "otter": _OTTER,
    "skjetne2004": _SKJETNE,
    "tee_ge2006": dataclasses.replace(
        _SKJETNE,
        name="tee_ge2006",
        m23=1.0115,
        d32=DampingTerm(0.0313, c_v=3.96, c_r=0.13),
    ),
    "fbs2003_linear": dataclasses.replace(
        _SKJETNE,
        name="fbs2003_linear",
        d11=DampingTerm(2.0),
        d22=DampingTerm(7.0),
        d23=DampingTerm(0.1),
        d32=DampingTerm(0.1),
        d33=DampingTerm(0.5),
    ),
}


def _parse_overrides(value: Any, ctx: Ctx) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        ctx.fail("a mapping of parameter name to value", value)
    out: dict[str, Any] = {}
    for key, v in value.items():
        sub = ctx.child(str(key))
        if key in MASS_NAMES:
            if isinstance(v, bool) or not isinstance(v, int | float):
                sub.fail("a number", v)
            if key != "m23" and not v > 0:
                sub.fail("a number > 0", v)
            out[key] = float(v)
        elif key in DAMPING_NAMES:
            if isinstance(v, int | float) and not isinstance(v, bool):
                out[key] = DampingTerm(float(v))
            elif (
                isinstance(v, list)
                and 1 <= len(v) <= 5
                and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
            ):
                out[key] = DampingTerm(*[float(x) for x in v])
            else:
                sub.fail("a number or a list [c0, c_u, c_uu, c_v, c_r] of up to 5 numbers", v)
        else:
            sub.fail(
                "a known parameter (unknown parameter; allowed: "
                + ", ".join(MASS_NAMES + DAMPING_NAMES)
                + ")"
            )
    return out


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """Which vessel model to use, and how to perturb it."""

    parameters: Literal["skjetne2004", "tee_ge2006", "fbs2003_linear", "otter"] = param(
        "skjetne2004",
        doc="named parameter set (see asvpilot.model): Cybership II's three, or the Otter USV",
    )
    mass_scale: float = param(
        1.0, gt=0.0, doc="multiplies m11, m22, m23, m33 (1.3 = all masses +30 %)"
    )
    damping_scale: float = param(1.0, ge=0.0, doc="multiplies every damping coefficient")
    overrides: dict[str, Any] = param(
        default_factory=dict,
        parse=_parse_overrides,
        type_doc="mapping of parameter name to number or list",
        doc="per-parameter values applied after scaling: m11..m33 as numbers, "
        "d11..d33 as a number or [c0, c_u, c_uu, c_v, c_r]",
    )


def build_params(cfg: ModelConfig) -> VesselParams:
    """Resolve a :class:`ModelConfig` into concrete :class:`VesselParams`."""
    p = PARAMETER_SETS[cfg.parameters].scaled(mass=cfg.mass_scale, damping=cfg.damping_scale)
    if cfg.overrides:
        p = dataclasses.replace(p, **cfg.overrides)
    return p
