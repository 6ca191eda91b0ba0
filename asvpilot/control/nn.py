"""The paper's controller: kinematic law (13) + NN (22) + feedback + robust term, law (21).

One step, in order:

1. body-frame error e_eta (5);
2. velocity command nu_c and its derivative (13), see :mod:`.kinematic`;
3. e_c = nu_c - nu (15);
4. tau_nn = Y(xi) W (22) with the corrected regressor (18);
5. tau_cmd = K_c e_c + tau_nn - gamma (21), gamma from (26), plus (``inertia_ff``) the
   nominal inertia's feed-forward ``Y(nu, nu_c, nu_ff_dot) theta_0`` (deviations item 26):
   theta_0 the inertia alone, nu_ff_dot the reference's part of nu_c_dot
   (:func:`~asvpilot.control.kinematic.reference_rate_xp`), so the inertia never multiplies
   the rate of the feedback, which carries the measured velocities' noise; and
   (``damping_ff``) the nominal damping's ``D_0(nu_ff) nu_ff`` at the reference's part of
   nu_c (:func:`~asvpilot.control.kinematic.reference_velocity_xp`; deviations item 27),
   which no measured velocity enters;
6. actuator saturation of tau_cmd;
7. the learning law updates W (explicit Euler over dt), from e_c after the anti-windup and
   the dead zone (if any; :mod:`.learning`).

**Anti-windup** (what the learning law sees while an actuator is clipped):

``freeze``
    an axis whose force was clipped in this step contributes nothing to the update (its
    component of e_c is zeroed in ``Y^T e_c``): conditional integration per axis. It costs
    tracking where most of the learning happens while saturated.
``auxiliary``
    an auxiliary state z driven by the clipped part of the force,
    ``M_hat z_dot = -(K_c + 1) z - (tau - tau_cmd)``, with ``M_hat`` the network's own
    diagonal mass estimates (floored at ``aux_mass_min``); the law learns from
    ``e_c - z``: the part of e_c that saturation caused is not blamed on the weights, the
    rest is still learned.
``off``
    learns from the full e_c, as the paper does (it has no saturation).

There is one step function, the composition of the pieces, written once over an array namespace
(:mod:`asvpilot.control.xp`): bound to floats it is the service's and the offline runner's
controller, bound to (N,) arrays the sweeps' (``asvpilot_sim.batch``). Options pick the
pieces' kernels at construction; nothing in the step compares strings.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import mul
from typing import Any, Literal

from asvpilot.control.base import Limits, Saturation, StepReport
from asvpilot.control.kinematic import (
    KinematicLaw,
    body_error_xp,
    reference_rate_xp,
    reference_velocity_xp,
)
from asvpilot.control.learning import NeuralNetwork
from asvpilot.control.regressor import (
    N_BIAS,
    extra_features_xp,
    regressor_dot,
    regressor_transpose_dot,
)
from asvpilot.control.robust import RobustTerm
from asvpilot.control.xp import SCALAR, Namespace

Vec3 = tuple[float, float, float]
#: One speed-dependent damping coefficient ``c0 + c_u|u| + c_uu u^2 + c_v|v| + c_r|r|`` as
#: ``(c0, c_u, c_uu, c_v, c_r)`` (:class:`asvpilot.model.DampingTerm`).
Coeff5 = tuple[float, float, float, float, float]

__all__ = ["ANTI_WINDUP", "REGRESSOR_BIAS", "NNController"]

AntiWindup = Literal["freeze", "auxiliary", "off"]
#: Every anti-windup mode and bias option :meth:`NNController.step` implements.
ANTI_WINDUP: tuple[AntiWindup, ...] = ("freeze", "auxiliary", "off")
RegressorBias = Literal["none", "body", "earth"]
REGRESSOR_BIAS: tuple[RegressorBias, ...] = ("none", "body", "earth")


class NNController:
    """Kinematic backstepping + single-layer regressor NN + robust term (eq. (21)).

    Parameters
    ----------
    kinematic : KinematicLaw
        Provides nu_c and nu_c_dot (13).
    network : NeuralNetwork
        The weights W and the learning law (22), (38); its extra weights (if any) belong to
        the extra regressor columns chosen by ``damping_terms`` and ``bias``.
    robust : RobustTerm
        gamma of (26).
    K_c : (3,) positive
        Diagonal feedback gain of (21).
    saturation : Saturation
        Actuator limits applied after the law.
    anti_windup : "freeze", "auxiliary" or "off"
        See module docstring.
    damping_terms : bool
        Nonlinear damping columns in the regressor.
    bias : "none", "body" or "earth"
        Bias columns in the regressor.
    aux_mass_min : float
        Floor of the mass estimates used by the auxiliary anti-windup state [kg, kg m^2].
    inertia_ff : (m11, m22, m33) or None
        Nominal inertia of the feed-forward ``Y(nu, nu_c, nu_ff_dot) theta_0`` added to (21),
        theta_0 the inertia alone and nu_ff_dot the reference's part of nu_c_dot (module
        docstring); None: no feed-forward (the paper).
    damping_ff : (d11, d22, d23, d32, d33) or None
        Nominal damping coefficients, each ``(c0, c_u, c_uu, c_v, c_r)``, of the feed-forward
        ``D_0(nu_ff) nu_ff`` added to (21), nu_ff the reference's part of nu_c (module
        docstring); None: none (the paper).
    """

    __slots__ = (
        "K_c",
        "_aux",
        "_aw",
        "_splits",
        "_theta0",
        "anti_windup",
        "aux_mass_min",
        "bias",
        "damping_ff",
        "damping_terms",
        "inertia_ff",
        "kinematic",
        "n_bias",
        "n_extra",
        "name",
        "network",
        "robust",
        "saturation",
        "xp",
    )

    def __init__(
        self,
        *,
        kinematic: KinematicLaw,
        network: NeuralNetwork,
        robust: RobustTerm,
        K_c: Vec3,
        saturation: Limits | None = None,
        anti_windup: AntiWindup = "freeze",
        damping_terms: bool = False,
        bias: RegressorBias = "none",
        aux_mass_min: float = 1.0,
        inertia_ff: Vec3 | None = None,
        damping_ff: tuple[Coeff5, Coeff5, Coeff5, Coeff5, Coeff5] | None = None,
        name: str = "nn",
        xp: Namespace = SCALAR,
    ) -> None:
        if not all(k > 0 for k in K_c):
            raise ValueError(f"K_c must be > 0 per axis, got {K_c}")
        if anti_windup not in ANTI_WINDUP:
            raise ValueError(f"anti_windup must be one of {ANTI_WINDUP}, got {anti_windup!r}")
        if bias not in REGRESSOR_BIAS:
            raise ValueError(f"bias must be one of {REGRESSOR_BIAS}, got {bias!r}")
        if not aux_mass_min > 0:
            raise ValueError("aux_mass_min must be > 0")
        self.n_bias = N_BIAS[bias]
        f1, f2, f3 = extra_features_xp(
            SCALAR, (0.0,) * 3, (0.0,) * 3, 1.0, 0.0, damping=damping_terms, n_bias=self.n_bias
        )
        self.n_extra = len(f1) + len(f2) + len(f3)
        self._splits = (9 + len(f1), 9 + len(f1) + len(f2))
        if network.n != 9 + self.n_extra:
            raise ValueError(f"the network needs {9 + self.n_extra} weights, has {network.n}")
        self.name = name
        self.kinematic = kinematic
        self.network = network
        self.robust = robust
        self.K_c = K_c
        self.saturation: Limits = saturation or Saturation()
        self.anti_windup: AntiWindup = anti_windup
        self._aw = _ANTI_WINDUP[anti_windup]
        self.damping_terms = damping_terms
        self.bias: RegressorBias = bias
        self.aux_mass_min = float(aux_mass_min)
        self._aux: list[Any] = [0.0, 0.0, 0.0]
        if inertia_ff is not None and not all(m > 0 for m in inertia_ff):
            raise ValueError(f"inertia_ff must be > 0 per axis, got {inertia_ff}")
        self.inertia_ff = inertia_ff
        self._theta0: list[float] | None = (
            None
            if inertia_ff is None
            else [inertia_ff[0], inertia_ff[1], 0.0, inertia_ff[2], 0.0, 0.0, 0.0, 0.0, 0.0]
        )
        if damping_ff is not None and len(damping_ff) != 5:
            raise ValueError("damping_ff needs five coefficients (d11, d22, d23, d32, d33)")
        self.damping_ff = damping_ff
        self.xp = xp

    def reset(self) -> None:
        self.kinematic.reset()
        self.network.reset()
        self._aux = [0.0, 0.0, 0.0]

    def set_learning(self, enabled: bool) -> None:
        self.network.learning = enabled

    def step(self, eta: Any, nu: Any, ref: Any, dt: float) -> StepReport:
        """One control step: (5), (13), (15), (22), (21) with (26), saturation, (38).

        A kernel: the components of ``eta``, ``nu`` and ``ref`` are floats (scalar binding)
        or (N,) arrays (batch binding).
        """
        xp = self.xp
        psi = eta[2]
        e = body_error_xp(xp, eta[0], eta[1], psi, ref)
        nu_c, nu_c_dot = self.kinematic.command(e, nu, ref, dt)
        e_c = (nu_c[0] - nu[0], nu_c[1] - nu[1], nu_c[2] - nu[2])
        net = self.network
        w = net.w
        t_nn = regressor_dot(nu, nu_c, nu_c_dot, w[:9])
        g = self.robust.gamma(e_c, e, dt)
        kc = self.K_c
        if self.n_extra:
            f1, f2, f3 = extra_features_xp(
                xp, nu, nu_c, xp.cos(psi), xp.sin(psi),
                damping=self.damping_terms, n_bias=self.n_bias,
            )  # fmt: skip
            n1, n2 = self._splits
            cmd = (
                kc[0] * e_c[0] + t_nn[0] + _dot(f1, w[9:n1]) - g[0],
                kc[1] * e_c[1] + t_nn[1] + _dot(f2, w[n1:n2]) - g[1],
                kc[2] * e_c[2] + t_nn[2] + _dot(f3, w[n2:]) - g[2],
            )
        else:
            f1 = f2 = f3 = []
            cmd = (
                kc[0] * e_c[0] + t_nn[0] - g[0],
                kc[1] * e_c[1] + t_nn[1] - g[1],
                kc[2] * e_c[2] + t_nn[2] - g[2],
            )
        th0 = self._theta0
        if th0 is not None:  # the nominal inertia's part of Y theta, on the reference's rate
            t0 = regressor_dot(nu, nu_c, reference_rate_xp(xp, e, nu, ref), th0)
            cmd = (cmd[0] + t0[0], cmd[1] + t0[1], cmd[2] + t0[2])
        d0 = self.damping_ff
        if d0 is not None:  # the nominal damping at the reference's velocity
            t0 = _damping_at(xp, d0, reference_velocity_xp(xp, e, ref))
            cmd = (cmd[0] + t0[0], cmd[1] + t0[1], cmd[2] + t0[2])
        tau, sat, act = self.saturation.limit(xp, cmd[0], cmd[1], cmd[2], nu)
        e_l = self._aw(self, xp, e_c, sat, tau, cmd, w, dt)
        if net.learning:
            if net.dz_on:
                e_l = net.dead_zone_error(e_l)
            grad: Sequence[Any] = regressor_transpose_dot(nu, nu_c, nu_c_dot, e_l)
            if self.n_extra:
                l1, l2, l3 = e_l
                grad = [*grad, *[a * l1 for a in f1], *[a * l2 for a in f2],
                        *[a * l3 for a in f3]]  # fmt: skip
            y2: Any = 0.0
            if net.normalised:
                f = f1 + f2 + f3
                y2 = _paper_norm2(nu, nu_c, nu_c_dot) + _dot(f, f)
            en: Any = 0.0
            if net.emod_on:
                en = xp.sqrt(e_l[0] * e_l[0] + e_l[1] * e_l[1] + e_l[2] * e_l[2])
            net.update(grad, dt, y2, en)
        wt = tuple(net.w)
        return StepReport(cmd, tau, e, e_c, nu_c, xp.sqrt(_dot(wt, wt)), wt, sat, act)


def _dot(f: Sequence[Any], w: Sequence[Any]) -> Any:
    """``sum(a * b)`` over two equal-length sequences, left to right from 0."""
    return sum(map(mul, f, w))


def _damping_at(
    xp: Namespace, d: tuple[Coeff5, Coeff5, Coeff5, Coeff5, Coeff5], nu: Any
) -> tuple[Any, Any, Any]:
    """``D(nu) nu`` of eq. (7) with the coefficients ``d`` (kernel)."""
    u, v, r = nu
    au, av, ar = xp.abs(u), xp.abs(v), xp.abs(r)
    uu = u * u
    d11, d22, d23, d32, d33 = (c[0] + c[1] * au + c[2] * uu + c[3] * av + c[4] * ar for c in d)
    return d11 * u, d22 * v + d23 * r, d32 * v + d33 * r


def _aw_off(
    ctl: NNController, xp: Namespace, e_c: Any, sat: Any, tau: Any, cmd: Any, w: Any, dt: float
) -> Any:
    """Anti-windup ``off``: learn from the full e_c."""
    return e_c


def _aw_freeze(
    ctl: NNController, xp: Namespace, e_c: Any, sat: Any, tau: Any, cmd: Any, w: Any, dt: float
) -> Any:
    """Anti-windup ``freeze``: a clipped axis contributes nothing to the update."""
    where = xp.where
    return where(sat[0], 0.0, e_c[0]), where(sat[1], 0.0, e_c[1]), where(sat[2], 0.0, e_c[2])


def _aw_auxiliary(
    ctl: NNController, xp: Namespace, e_c: Any, sat: Any, tau: Any, cmd: Any, w: Any, dt: float
) -> Any:
    """Anti-windup ``auxiliary``: learn from e_c - z, ``M_hat z_dot = -(K_c + 1) z - (tau -
    tau_cmd)`` (explicit Euler), M_hat the network's diagonal mass estimates (floored)."""
    z = ctl._aux
    e_l = (e_c[0] - z[0], e_c[1] - z[1], e_c[2] - z[2])
    if dt > 0.0:
        fl = ctl.aux_mass_min
        where = xp.where
        mass = (where(fl > w[0], fl, w[0]), where(fl > w[1], fl, w[1]), where(fl > w[3], fl, w[3]))
        kc = ctl.K_c
        ctl._aux = [
            z[i] + dt * (-(kc[i] + 1.0) * z[i] - (tau[i] - cmd[i])) / mass[i] for i in range(3)
        ]
    return e_l


_ANTI_WINDUP = {"off": _aw_off, "freeze": _aw_freeze, "auxiliary": _aw_auxiliary}


def _paper_norm2(nu: Any, nu_c: Any, nu_c_dot: Any) -> Any:
    """Squared Frobenius norm of the 3x9 regressor (18)."""
    u, v, r = nu
    uc, vc, rc = nu_c
    ucd, vcd, rcd = nu_c_dot
    uv, ur = u * v, u * r
    return (
        ucd * ucd + (v * r) ** 2 + (r * r) ** 2 + uc * uc
        + ur * ur + vcd * vcd + rcd * rcd + vc * vc + rc * rc
        + 2.0 * uv * uv + (vcd + ur) ** 2 + rcd * rcd + vc * vc + rc * rc
    )  # fmt: skip
