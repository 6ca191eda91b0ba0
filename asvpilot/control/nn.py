"""The paper's controller: kinematic law (13) + NN (22) + feedback + robust term, law (21).

One step, in order:

1. body-frame error e_eta (5);
2. velocity command nu_c and its derivative (13), see :mod:`.kinematic`;
3. e_c = nu_c - nu (15);
4. tau_nn = Y(xi) W (22) with the corrected regressor (18);
5. tau_cmd = K_c e_c + tau_nn - gamma (21), gamma from (26);
6. actuator saturation of tau_cmd;
7. the learning law updates W (explicit Euler over dt).

**Anti-windup** (``anti_windup="freeze"``, the default): an axis whose force was clipped in
this step contributes nothing to the update (its component of e_c is zeroed in
``Y^T e_c``), so the weights do not integrate an error the actuators cannot remove. This is
conditional integration per axis; the other axes keep learning. Projecting the update so
that it never pushes a saturated axis further was tried too and gave the same trajectories
to 4 digits on ``realistic-circle`` (with Gamma = I the saturated axis dominates its own
row), so the simpler rule is kept. ``anti_windup="off"`` learns from the full e_c, as the
paper does (it has no saturation).
"""

from __future__ import annotations

import math
from typing import Literal

from asvpilot.control.base import Saturation, StepReport
from asvpilot.control.kinematic import KinematicLaw, body_error
from asvpilot.control.learning import NeuralNetwork
from asvpilot.control.regressor import regressor_dot, regressor_transpose_dot
from asvpilot.control.robust import RobustTerm
from asvpilot.frames import wrap_pi
from asvpilot.trajectory import Reference

Vec3 = tuple[float, float, float]

__all__ = ["NNController"]

_cos = math.cos
_sin = math.sin
_tanh = math.tanh
_sqrt = math.sqrt
_PI = math.pi
_new_report = tuple.__new__
# k1, k2, k3, nu_max, robust mode, 1/eps, K_d (3), K_c + 1 (3), tau_min (3), tau_max (3),
# anti-windup, sigma, diag(Gamma)
_FastPack = tuple[
    float,
    float,
    float,
    Vec3 | None,
    int,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    float,
    bool,
    float,
    tuple[float, ...],
]


class NNController:
    """Kinematic backstepping + single-layer regressor NN + robust term (eq. (21)).

    Parameters
    ----------
    kinematic : KinematicLaw
        Provides nu_c and nu_c_dot (13).
    network : NeuralNetwork
        The weights W and the learning law (22), (38).
    robust : RobustTerm
        gamma of (26).
    K_c : (3,) positive
        Diagonal feedback gain of (21).
    saturation : Saturation
        Actuator limits applied after the law.
    anti_windup : "freeze" or "off"
        Stop learning on saturated axes, or not (see module docstring).
    """

    __slots__ = (
        "K_c",
        "_fast",
        "anti_windup",
        "kinematic",
        "name",
        "network",
        "robust",
        "saturation",
    )

    def __init__(
        self,
        *,
        kinematic: KinematicLaw,
        network: NeuralNetwork,
        robust: RobustTerm,
        K_c: Vec3,
        saturation: Saturation | None = None,
        anti_windup: Literal["freeze", "off"] = "freeze",
        name: str = "nn",
    ) -> None:
        if not all(k > 0 for k in K_c):
            raise ValueError(f"K_c must be > 0 per axis, got {K_c}")
        self.name = name
        self.kinematic = kinematic
        self.network = network
        self.robust = robust
        self.K_c = K_c
        self.saturation = saturation or Saturation()
        if anti_windup not in ("freeze", "off"):
            raise ValueError(f"anti_windup must be 'freeze' or 'off', got {anti_windup!r}")
        self.anti_windup = anti_windup == "freeze"
        self._fast = self._pack()

    def reset(self) -> None:
        self.kinematic.reset()
        self.network.reset()

    def set_learning(self, enabled: bool) -> None:
        self.network.learning = enabled

    def step_composed(self, eta: Vec3, nu: Vec3, ref: Reference, dt: float) -> StepReport:
        """One step written as the composition of the pieces (the readable definition).

        :meth:`step` computes the same numbers (a test checks it to 1e-12) with the pieces
        fused into one function, which is ~3x faster in CPython.
        """
        e = body_error(eta[0], eta[1], eta[2], ref)
        nu_c, nu_c_dot = self.kinematic.command(e, nu, ref, dt)
        e_c = (nu_c[0] - nu[0], nu_c[1] - nu[1], nu_c[2] - nu[2])
        net = self.network
        t_nn = regressor_dot(nu, nu_c, nu_c_dot, net.w)
        g = self.robust.gamma(e_c, e)
        kc = self.K_c
        cmd = (
            kc[0] * e_c[0] + t_nn[0] - g[0],
            kc[1] * e_c[1] + t_nn[1] - g[1],
            kc[2] * e_c[2] + t_nn[2] - g[2],
        )
        tau, sat = self.saturation.apply(cmd[0], cmd[1], cmd[2])
        if net.learning:
            e_l = e_c
            if self.anti_windup and (sat[0] or sat[1] or sat[2]):
                e_l = (
                    0.0 if sat[0] else e_c[0],
                    0.0 if sat[1] else e_c[1],
                    0.0 if sat[2] else e_c[2],
                )
            net.update(regressor_transpose_dot(nu, nu_c, nu_c_dot, e_l), dt)
        w = tuple(net.w)
        return StepReport(cmd, tau, e, e_c, nu_c, math.sqrt(sum(x * x for x in w)), w, sat)

    def _pack(self) -> _FastPack | None:
        """Constants of the fused step, read once (the pieces are not changed after init)."""
        kin = self.kinematic
        net = self.network
        if kin.nu_c_dot_mode != "exact" or net._diag is None or net.law == "projection":
            return None
        rob = self.robust
        mode = {"tanh": 0, "sign": 1, "paper": 2}[rob.mode]
        kc1, kc2, kc3 = self.K_c
        return (
            kin.k1,
            kin.k2,
            kin.k3,
            kin.nu_max,
            mode,
            1.0 / rob.eps,
            *rob.k_d,
            kc1 + 1.0,
            kc2 + 1.0,
            kc3 + 1.0,
            *self.saturation.tau_min,
            *self.saturation.tau_max,
            self.anti_windup,
            net.sigma if net.law == "sigma" else 0.0,
            tuple(net._diag),
        )

    def step(self, eta: Vec3, nu: Vec3, ref: Reference, dt: float) -> StepReport:
        """One control step (eq. (5), (13), (15), (21), (22), (26), (38)); see module docstring."""
        pack = self._fast
        if pack is None:
            return self.step_composed(eta, nu, ref, dt)
        (
            k1,
            k2,
            k3,
            nmax,
            mode,
            inv_eps,
            kd1,
            kd2,
            kd3,
            kc1,
            kc2,
            kc3,
            lo1,
            lo2,
            lo3,
            hi1,
            hi2,
            hi3,
            aw,
            sg,
            d,
        ) = pack
        x, y, psi = eta
        u, v, r = nu
        x_d, y_d, psi_d, _, _, u_d, r_d, u_d_dot, r_d_dot, _, _ = ref
        # (5) body-frame error
        c = _cos(psi)
        s = _sin(psi)
        xe = x - x_d
        ye = y - y_d
        ex = c * xe + s * ye
        ey = -s * xe + c * ye
        ep = psi - psi_d
        if not -_PI < ep <= _PI:
            ep = wrap_pi(ep)
        # (13) corrected, and its exact derivative through (6)
        ce = _cos(ep)
        se = _sin(ep)
        uc = -k1 * ex + u_d * ce
        vc = -k2 * ey - u_d * se
        rc = -k3 * ep + r_d
        epd = r - r_d
        ucd = -k1 * (u + r * ey - u_d * ce) + u_d_dot * ce - u_d * se * epd
        vcd = -k2 * (v - r * ex + u_d * se) - u_d_dot * se - u_d * ce * epd
        rcd = -k3 * epd + r_d_dot
        if nmax is not None:
            mu, mv, mr = nmax
            tu = _tanh(uc / mu)
            tv = _tanh(vc / mv)
            tr = _tanh(rc / mr)
            uc = mu * tu
            vc = mv * tv
            rc = mr * tr
            ucd *= 1.0 - tu * tu
            vcd *= 1.0 - tv * tv
            rcd *= 1.0 - tr * tr
        # (15)
        c1 = uc - u
        c2 = vc - v
        c3 = rc - r
        # (22) with the corrected regressor (18)
        net = self.network
        w = net.w
        w0, w1, w2, w3, w4, w5, w6, w7, w8 = w
        uv = u * v
        ur = u * r
        vr = v * r
        rr = r * r
        vcd_ur = vcd + ur
        # (26): -gamma = K_d b(e_c) + e_c - e_eta
        if mode == 0:
            b1 = kd1 * _tanh(c1 * inv_eps)
            b2 = kd2 * _tanh(c2 * inv_eps)
            b3 = kd3 * _tanh(c3 * inv_eps)
        elif mode == 1:
            b1 = kd1 if c1 > 0.0 else (-kd1 if c1 < 0.0 else 0.0)
            b2 = kd2 if c2 > 0.0 else (-kd2 if c2 < 0.0 else 0.0)
            b3 = kd3 if c3 > 0.0 else (-kd3 if c3 < 0.0 else 0.0)
        else:
            b1, b2, b3 = kd1, kd2, kd3
        # (21), kc here is K_c + 1 (the -e_c of gamma folded in)
        t1 = kc1 * c1 + ucd * w0 - vr * w1 - rr * w2 + uc * w4 + b1 - ex
        t2 = kc2 * c2 + ur * w0 + vcd * w1 + rcd * w2 + vc * w5 + rc * w6 + b2 - ey
        t3 = kc3 * c3 + uv * (w1 - w0) + vcd_ur * w2 + rcd * w3 + vc * w7 + rc * w8 + b3 - ep
        a1 = hi1 if t1 > hi1 else (lo1 if t1 < lo1 else t1)
        a2 = hi2 if t2 > hi2 else (lo2 if t2 < lo2 else t2)
        a3 = hi3 if t3 > hi3 else (lo3 if t3 < lo3 else t3)
        e_c = (c1, c2, c3)
        # (38) / sigma-modification, explicit Euler over dt, anti-windup per axis
        if net.learning and dt > 0.0:
            if aw:
                if a1 != t1:
                    c1 = 0.0
                if a2 != t2:
                    c2 = 0.0
                if a3 != t3:
                    c3 = 0.0
            g0 = ucd * c1 + ur * c2 - uv * c3
            g1 = -vr * c1 + vcd * c2 + uv * c3
            g2 = -rr * c1 + rcd * c2 + vcd_ur * c3
            if sg:
                w0 += dt * d[0] * (g0 - sg * w0)
                w1 += dt * d[1] * (g1 - sg * w1)
                w2 += dt * d[2] * (g2 - sg * w2)
                w3 += dt * d[3] * (rcd * c3 - sg * w3)
                w4 += dt * d[4] * (uc * c1 - sg * w4)
                w5 += dt * d[5] * (vc * c2 - sg * w5)
                w6 += dt * d[6] * (rc * c2 - sg * w6)
                w7 += dt * d[7] * (vc * c3 - sg * w7)
                w8 += dt * d[8] * (rc * c3 - sg * w8)
            else:
                w0 += dt * d[0] * g0
                w1 += dt * d[1] * g1
                w2 += dt * d[2] * g2
                w3 += dt * d[3] * rcd * c3
                w4 += dt * d[4] * uc * c1
                w5 += dt * d[5] * vc * c2
                w6 += dt * d[6] * rc * c2
                w7 += dt * d[7] * vc * c3
                w8 += dt * d[8] * rc * c3
            w[:] = (w0, w1, w2, w3, w4, w5, w6, w7, w8)
        return _new_report(
            StepReport,
            (
                (t1, t2, t3),
                (a1, a2, a3),
                (ex, ey, ep),
                e_c,
                (uc, vc, rc),
                _sqrt(
                    w0 * w0
                    + w1 * w1
                    + w2 * w2
                    + w3 * w3
                    + w4 * w4
                    + w5 * w5
                    + w6 * w6
                    + w7 * w7
                    + w8 * w8
                ),
                (w0, w1, w2, w3, w4, w5, w6, w7, w8),
                (a1 != t1, a2 != t2, a3 != t3),
            ),
        )
