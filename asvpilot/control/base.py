"""What every controller shares: the step report, actuator saturation, the protocol."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from asvpilot.control.xp import SCALAR, Namespace
from asvpilot.trajectory import Reference

Vec3 = tuple[float, float, float]

_INF = math.inf


class StepReport(NamedTuple):
    """What a controller did in one step (for logs, the dashboard and tests)."""

    tau_cmd: Vec3
    """Force/moment the control law asked for, before saturation [N, N, N m]."""
    tau: Vec3
    """Force/moment after actuator saturation: what is sent [N, N, N m]."""
    e_eta: Vec3
    """Tracking error: body-frame e_eta of eq. (5) for the NN controller; earth-frame
    eta - eta_d for PID and SMC (their laws are written in the earth frame) [m, m, rad]."""
    e_c: Vec3
    """Velocity error nu_c - nu of eq. (15) (NN); zeros for controllers without one."""
    nu_c: Vec3
    """Velocity command of eq. (13) (NN); the reference velocity for SMC; zeros for PID."""
    w_norm: float
    """Euclidean norm of the NN weights W (0 for controllers without weights)."""
    w: tuple[float, ...]
    """The NN weights W after this step's update (empty for other controllers)."""
    saturated: tuple[bool, bool, bool]
    """Per axis: was the commanded value clipped?"""
    actuation: Any = None
    """What the limits computed to deliver ``tau`` (an allocation, see
    ``asvpilot.allocation.DeliveredLimits``), handed on to the encoder so that the allocation
    runs once per tick; None for a plain box."""


@dataclass(frozen=True, slots=True)
class Saturation:
    """Per-axis actuator limits, asymmetric allowed; ``inf`` means no limit."""

    tau_min: Vec3 = (-_INF, -_INF, -_INF)
    tau_max: Vec3 = (_INF, _INF, _INF)

    def __post_init__(self) -> None:
        for lo, hi in zip(self.tau_min, self.tau_max, strict=True):
            if not lo < hi:
                raise ValueError(
                    f"actuator limits need tau_min < tau_max per axis, got {lo} >= {hi}"
                )

    def apply(self, t1: float, t2: float, t3: float) -> tuple[Vec3, tuple[bool, bool, bool]]:
        """Clip each axis into its limits; report which were clipped."""
        tau, flags, _ = self.limit(SCALAR, t1, t2, t3, (0.0, 0.0, 0.0))
        return tau, flags

    def limit(self, xp: Namespace, t1: Any, t2: Any, t3: Any, nu: Any) -> tuple[Any, Any, Any]:
        """The box as a kernel: (clipped tau, per-axis clipped flags, None)."""
        lo1, lo2, lo3 = self.tau_min
        hi1, hi2, hi3 = self.tau_max
        clip = xp.clip
        a1 = clip(t1, lo1, hi1)
        a2 = clip(t2, lo2, hi2)
        a3 = clip(t3, lo3, hi3)
        return (a1, a2, a3), (a1 != t1, a2 != t2, a3 != t3), None


class Limits(Protocol):
    """What a controller clips its command with: :class:`Saturation` (a box), or a model of
    the real actuators (``asvpilot.allocation.DeliveredLimits``), which returns the tau they
    deliver, so that anti-windup sees what was really applied."""

    @property
    def tau_min(self) -> Vec3:
        """Lower bound of the box the actuators can reach at most, per axis."""
        ...

    @property
    def tau_max(self) -> Vec3:
        """Upper bound of that box, per axis."""
        ...

    def limit(self, xp: Namespace, t1: Any, t2: Any, t3: Any, nu: Any) -> tuple[Any, Any, Any]:
        """(tau as applied, per axis whether it differs from the command (clipped), what was
        computed to deliver it: an allocation, or None). ``nu`` is the measured body velocity
        (the propellers' advance speed); ``xp`` the namespace of the components."""
        ...


class Controller(Protocol):
    """A pure, synchronous tracking controller.

    ``step`` takes the measured pose ``eta = (x, y, psi)`` [m, m, rad] in NED, the measured
    body velocities ``nu = (u, v, r)`` [m/s, m/s, rad/s], the reference at the same instant,
    and the time since the previous step ``dt`` [s]; it returns what it commands.
    """

    name: str

    def step(self, eta: Vec3, nu: Vec3, ref: Reference, dt: float) -> StepReport: ...

    def reset(self) -> None:
        """Forget integrator / learning state (weights back to their initial value)."""
        ...

    def set_learning(self, enabled: bool) -> None:
        """Freeze (False) or resume (True) any on-line adaptation."""
        ...
