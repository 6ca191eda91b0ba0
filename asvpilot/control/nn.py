"""The paper's controller: kinematic law (13) + NN (22) + feedback + robust term, law (21).

One step, in order:

1. body-frame error e_eta (5);
2. velocity command nu_c and its derivative (13), see :mod:`.kinematic`;
3. e_c = nu_c - nu (15);
4. tau_nn = Y(xi) W (22) with the corrected regressor (18);
5. tau_cmd = K_c e_c + tau_nn - gamma (21), gamma from (26);
6. actuator saturation of tau_cmd;
7. the learning law updates W (explicit Euler over dt). **Anti-windup**: an axis whose force
   was clipped in this step contributes nothing to the update (its component of e_c is
   zeroed in ``Y^T e_c``), so the weights do not integrate an error the actuators cannot
   remove. This is conditional integration per axis; the other axes keep learning.
"""

from __future__ import annotations

import math

from asvpilot.control.base import Saturation, StepReport
from asvpilot.control.kinematic import KinematicLaw, body_error
from asvpilot.control.learning import NeuralNetwork
from asvpilot.control.regressor import regressor_dot, regressor_transpose_dot
from asvpilot.control.robust import RobustTerm
from asvpilot.trajectory import Reference

Vec3 = tuple[float, float, float]

__all__ = ["NNController"]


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
    anti_windup : bool
        Stop learning on saturated axes (see module docstring).
    """

    __slots__ = ("K_c", "anti_windup", "kinematic", "name", "network", "robust", "saturation")

    def __init__(
        self,
        *,
        kinematic: KinematicLaw,
        network: NeuralNetwork,
        robust: RobustTerm,
        K_c: Vec3,
        saturation: Saturation | None = None,
        anti_windup: bool = True,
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
        self.anti_windup = anti_windup

    def reset(self) -> None:
        self.kinematic.reset()
        self.network.reset()

    def set_learning(self, enabled: bool) -> None:
        self.network.learning = enabled

    def step(self, eta: Vec3, nu: Vec3, ref: Reference, dt: float) -> StepReport:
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
                e_l = (0.0 if sat[0] else e_c[0], 0.0 if sat[1] else e_c[1],
                       0.0 if sat[2] else e_c[2])
            net.update(regressor_transpose_dot(nu, nu_c, nu_c_dot, e_l), dt)
        w = tuple(net.w)
        return StepReport(cmd, tau, e, e_c, nu_c, math.sqrt(sum(x * x for x in w)), w, sat)
