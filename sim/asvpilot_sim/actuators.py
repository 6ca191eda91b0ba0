"""Thruster-level actuator models for the plant: what a command really delivers as tau.

Propeller (Skjetne, Smogeli, Fossen 2004, Cybership II main propellers):
``T = T_nn |n| n - T_nu |n| u_a`` with separate forward (n >= 0) and reverse coefficients,
u_a the advance speed along the thrust axis. Shaft speed n [rps] follows its demand through a
first-order lag (time constant ``tau_n_s``) with a rate limit ``n_dot_max`` [rps/s] and the
limit ``|n| <= n_max``. The time constant and rate limit are our assumptions (the sources give
none); the coefficients are docs/paper-notes.md's.

Models (all keep per-actuator peak values, so a run can show that limits held):

- :class:`Cybership2Actuators`: two main propellers at (-0.499, +/-0.078) m, each with a rudder
  at x = -0.549 m, and the bow tunnel thruster at x = 0.466 m (``T3 = k3 |n3| n3``). Rudder
  lift comes from the propeller slipstream only: ``L = k_lift * max(T, 0) * delta`` (our
  simple model: no lift in reverse or at n = 0), acting sideways at the rudder. Commands are
  normalised: (n1, n2, n3) / n_max and (delta1, delta2) / delta_max.
- :class:`OmniBoat`: an ArduPilot-style omni boat: N propellers at (x, y) pointing at
  ``angle`` (from the bow, positive to starboard), commanded by normalised motor outputs
  (ArduPilot's motor outputs, n_cmd = out * n_max).

A plant takes an :class:`ActuatorModel` (``apply(command, nu, dt) -> tau``); what the command
is depends on the chain: :class:`ChannelDriven` (SITL: throttle/lateral/steering channels through
the ArduPilot mixer) or :class:`TauDriven` (offline: the service's allocation in front).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

from asvpilot.allocation import (
    AllocationConfig,
    ChannelAllocator,
    Cybership2Allocator,
    Cybership2ThrustersConfig,
    DeliveredLimits,
    propeller_n,
    propeller_thrust,
)
from asvpilot.config import param
from asvpilot.control.base import Limits, Saturation
from asvpilot.hulls import HullLimits, RudderBoatConfig, TwinThrustersConfig
from asvpilot.link.setpoint import normalise
from asvpilot_sim.mixer import MixerParams, OmniMixer

Vec3 = tuple[float, float, float]

__all__ = [
    "ActuatorModel",
    "ActuatorsConfig",
    "ChannelDriven",
    "Cybership2Actuators",
    "MixerConfig",
    "OmniBoat",
    "Propeller",
    "PropellerParams",
    "TauDriven",
    "build_actuators",
    "omnix_layout",
]


class ActuatorModel(Protocol):
    """What the plant calls where the commanded force used to be applied."""

    def apply(self, command: Sequence[float], nu: Vec3, dt: float) -> Vec3:
        """Hold ``command`` for ``dt`` [s] at body velocity ``nu``; return tau [N, N, N m]."""
        ...

    def reset(self) -> None: ...


@dataclass(frozen=True, kw_only=True)
class PropellerParams:
    """One propeller: thrust coefficients and shaft dynamics (Cybership II main props)."""

    T_nn_fwd: float = 3.65034e-3
    """N/rps^2, n >= 0."""
    T_nu_fwd: float = 1.52468e-4
    """N/(rps m/s), n >= 0."""
    T_nn_rev: float = 5.10256e-3
    """N/rps^2, n < 0."""
    T_nu_rev: float = 4.55822e-2
    """N/(rps m/s), n < 0."""
    n_max: float = 33.0
    """Shaft speed limit [rps]."""
    tau_n_s: float = 0.1
    """Shaft speed time constant [s] (assumed)."""
    n_dot_max: float = 200.0
    """Shaft acceleration limit [rps/s] (assumed)."""

    def thrust(self, n: float, u_a: float) -> float:
        """T = T_nn |n| n - T_nu |n| u_a [N] (:func:`asvpilot.allocation.propeller_thrust`)."""
        return propeller_thrust(
            n, u_a, (self.T_nn_fwd, self.T_nn_rev), (self.T_nu_fwd, self.T_nu_rev)
        )

    def n_for_thrust(self, thrust: float, u_a: float) -> float:
        """Shaft speed giving ``thrust`` at advance speed ``u_a`` (clipped to +/- n_max)."""
        return propeller_n(
            thrust, u_a, (self.T_nn_fwd, self.T_nn_rev), (self.T_nu_fwd, self.T_nu_rev), self.n_max
        )


class Propeller:
    """Shaft state of one propeller; :meth:`step` integrates it and returns the thrust."""

    def __init__(self, params: PropellerParams) -> None:
        self.p = params
        self.n = 0.0
        self.peak_n = 0.0

    def reset(self) -> None:
        self.n = 0.0
        self.peak_n = 0.0

    def step(self, n_cmd: float, u_a: float, dt: float) -> float:
        p = self.p
        target = max(-p.n_max, min(p.n_max, n_cmd)) if math.isfinite(n_cmd) else 0.0
        dn = (
            (target - self.n) * (1.0 - math.exp(-dt / p.tau_n_s))
            if p.tau_n_s > 0
            else (target - self.n)
        )
        lim = p.n_dot_max * dt
        if p.n_dot_max > 0 and abs(dn) > lim:
            dn = math.copysign(lim, dn)
        self.n += dn
        self.peak_n = max(self.peak_n, abs(self.n))
        return p.thrust(self.n, u_a)


class Cybership2Actuators:
    """Two propellers with rudders and a bow thruster; commands normalised to [-1, 1].

    ``apply(cmd, nu, dt)`` with cmd = (n_port, n_stbd, n_bow, delta_port, delta_stbd) / limits.
    Positions and coefficients: :class:`asvpilot.allocation.Cybership2ThrustersConfig` (the
    one place they are written); shaft lag, shaft and rudder rate limits are ours.
    """

    def __init__(
        self,
        cfg: Cybership2ThrustersConfig | None = None,
        *,
        tau_n_s: float = 0.1,
        n_dot_max: float = 200.0,
        delta_rate: float = 1.0,
    ) -> None:
        c = self.cfg = cfg or Cybership2ThrustersConfig()
        main = PropellerParams(
            T_nn_fwd=c.T_nn[0],
            T_nn_rev=c.T_nn[1],
            T_nu_fwd=c.T_nu[0],
            T_nu_rev=c.T_nu[1],
            n_max=c.n_max,
            tau_n_s=tau_n_s,
            n_dot_max=n_dot_max,
        )
        bow = PropellerParams(
            T_nn_fwd=c.k_bow,
            T_nn_rev=c.k_bow,
            T_nu_fwd=0.0,
            T_nu_rev=0.0,
            n_max=c.n_bow_max,
            tau_n_s=tau_n_s,
            n_dot_max=n_dot_max * c.n_bow_max / c.n_max,
        )
        self.props = [Propeller(main), Propeller(main)]
        self.bow = Propeller(bow)
        self.delta_rate = delta_rate
        self.delta = [0.0, 0.0]
        self.peak_delta = 0.0

    def reset(self) -> None:
        for p in (*self.props, self.bow):
            p.reset()
        self.delta = [0.0, 0.0]
        self.peak_delta = 0.0

    def apply(self, command: Sequence[float], nu: Vec3, dt: float) -> Vec3:
        c = self.cfg
        if len(command) < 5:  # e.g. the vehicle's neutral (0, 0, 0): missing = 0
            command = [*command, 0.0, 0.0, 0.0, 0.0, 0.0][:5]
        u, v, r = nu
        X = Y = N = 0.0
        for i, side in enumerate((-1.0, 1.0)):  # port (y < 0), starboard
            y = side * c.y_main
            T = self.props[i].step(_c(command[i]) * c.n_max, u - r * y, dt)
            d_cmd = _c(command[3 + i]) * c.delta_max
            step = self.delta_rate * dt
            self.delta[i] += max(-step, min(step, d_cmd - self.delta[i]))
            self.peak_delta = max(self.peak_delta, abs(self.delta[i]))
            lift = c.k_lift * max(T, 0.0) * self.delta[i]
            X += T
            Y += lift
            N += -y * T + c.x_rudder * lift
        T3 = self.bow.step(_c(command[2]) * c.n_bow_max, v + r * c.x_bow, dt)
        return (X, Y + T3, N + c.x_bow * T3)


@dataclass(frozen=True, kw_only=True)
class MotorPlace:
    """Where one omni motor sits and where it pushes."""

    x: float
    y: float
    angle_rad: float
    """Thrust direction from the bow, positive towards starboard."""


def omnix_layout(x: float = 0.4, y: float = 0.15) -> tuple[MotorPlace, ...]:
    """Vectored thrusters at 45 deg whose signs match ArduPilot's OmniX factors (FRAME_TYPE 2).

    Motor i's (throttle, steering, lateral) factor signs equal the signs of its (X, N, Y)
    contribution, so that ArduPilot's mix drives each axis the right way.
    """
    q = math.pi / 4
    return (
        MotorPlace(x=x, y=y, angle_rad=-q),
        MotorPlace(x=-x, y=y, angle_rad=q),
        MotorPlace(x=-x, y=-y, angle_rad=-q),
        MotorPlace(x=x, y=-y, angle_rad=q),
    )


class OmniBoat:
    """N propellers at fixed angles, driven by normalised motor outputs."""

    def __init__(self, places: Sequence[MotorPlace], prop: PropellerParams) -> None:
        self.places = tuple(places)
        self.props = [Propeller(prop) for _ in self.places]
        self.prop = prop

    def reset(self) -> None:
        for p in self.props:
            p.reset()

    def columns(self) -> list[Vec3]:
        """tau per newton of thrust of each motor."""
        out = []
        for m in self.places:
            c, s = math.cos(m.angle_rad), math.sin(m.angle_rad)
            out.append((c, s, m.x * s - m.y * c))
        return out

    def step(self, outputs: Sequence[float], nu: Vec3, dt: float) -> Vec3:
        u, v, r = nu
        X = Y = N = 0.0
        for m, prop, out in zip(self.places, self.props, outputs, strict=True):
            c, s = math.cos(m.angle_rad), math.sin(m.angle_rad)
            u_a = c * (u - r * m.y) + s * (v + r * m.x)
            T = prop.step(_c(out) * prop.p.n_max, u_a, dt)
            X += c * T
            Y += s * T
            N += (m.x * s - m.y * c) * T
        return (X, Y, N)


class ChannelDriven:
    """SITL chain: (throttle, lateral, steering) channels -> ArduPilot omni mixer -> boat.

    The command is in the plant's axis order (surge, sway, yaw) = (throttle, lateral, steering).
    """

    def __init__(self, mixer: OmniMixer, boat: OmniBoat) -> None:
        if mixer.n_motors != len(boat.places):
            raise ValueError(
                f"frame {mixer.params.FRAME_TYPE} has {mixer.n_motors} motors, "
                f"the boat {len(boat.places)}"
            )
        self.mixer = mixer
        self.boat = boat
        self.min_scale = 1.0

    def reset(self) -> None:
        self.mixer.reset()
        self.boat.reset()
        self.min_scale = 1.0

    def apply(self, command: Sequence[float], nu: Vec3, dt: float) -> Vec3:
        out = self.mixer.step(command[0], command[2], command[1], dt)
        self.min_scale = min(self.min_scale, out.scale)
        return self.boat.step(out.motors, nu, dt)


class TauDriven:
    """Offline chain: tau -> ``allocate`` (the service's allocation) -> an inner chain."""

    def __init__(
        self, allocate: Callable[[Vec3, Vec3], Sequence[float]], inner: ActuatorModel
    ) -> None:
        self.allocate = allocate
        self.inner = inner

    def reset(self) -> None:
        self.inner.reset()

    def apply(self, command: Sequence[float], nu: Vec3, dt: float) -> Vec3:
        return self.inner.apply(self.allocate((command[0], command[1], command[2]), nu), nu, dt)


def omni_full_scale(places: Sequence[MotorPlace], prop: PropellerParams) -> Vec3:
    """Per-axis force when every motor gives full forward thrust in its factor's sign."""
    t_max = prop.thrust(prop.n_max, 0.0)
    cols = OmniBoat(places, prop).columns()
    return (
        t_max * sum(abs(c[0]) for c in cols),
        t_max * sum(abs(c[1]) for c in cols),
        t_max * sum(abs(c[2]) for c in cols),
    )


def _c(x: float) -> float:
    if not math.isfinite(x):
        return 0.0
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


@dataclass(frozen=True, kw_only=True)
class MixerConfig:
    """Initial ArduPilot mixer parameters of the SITL boat (SITL params of the same names)."""

    MOT_THST_EXPO: float = param(0.0, ge=-1.0, le=1.0, doc="thrust curve exponent (0 linear)")
    MOT_SLEWRATE: float = param(
        100.0, ge=0.0, le=1000.0, unit="%/s", doc="throttle slew rate (0 = off)"
    )
    MOT_THR_MIN: float = param(0.0, ge=0.0, le=20.0, unit="%", doc="throttle minimum")
    MOT_THR_MAX: float = param(100.0, ge=5.0, le=100.0, unit="%", doc="throttle maximum")
    PILOT_STEER_TYPE: Literal[0, 2, 3] = param(
        0, doc="0/2: steering reversed while reversing (ArduPilot default 0); 3: unchanged"
    )

    def params(self, frame_type: int) -> MixerParams:
        return MixerParams(
            FRAME_TYPE=frame_type,
            MOT_THST_EXPO=self.MOT_THST_EXPO,
            MOT_SLEWRATE=self.MOT_SLEWRATE,
            MOT_THR_MIN=self.MOT_THR_MIN,
            MOT_THR_MAX=self.MOT_THR_MAX,
            PILOT_STEER_TYPE=self.PILOT_STEER_TYPE,
        )


@dataclass(frozen=True, kw_only=True)
class ActuatorsConfig:
    """Scenario key ``actuators``: what turns commands into force (default ``ideal``)."""

    type: Literal["ideal", "omni", "cybership2", "twin", "rudder"] = param(
        "ideal",
        doc="ideal: tau applied within actuator_limits; omni: ArduPilot OmniX boat (propellers); "
        "cybership2: its propellers, rudders and bow thruster, commanded per thruster; "
        "twin: two fixed thrusters (Otter USV, surge + yaw only); rudder: one throttle and a "
        "rudder (motorboat, surge + yaw only); see docs/underactuated.md",
    )
    twin: TwinThrustersConfig = param(
        default_factory=TwinThrustersConfig, doc="type twin: the two thrusters (Otter defaults)"
    )
    rudder: RudderBoatConfig = param(
        default_factory=RudderBoatConfig, doc="type rudder: propeller and rudder (Cybership II's)"
    )
    cybership2: Cybership2ThrustersConfig = param(
        default_factory=Cybership2ThrustersConfig,
        doc="type cybership2: layout and coefficients (shaft lag / rate from tau_n_s, n_dot_max)",
    )
    n_max: float = param(28.0, gt=0.0, le=200.0, unit="rps", doc="propeller shaft speed limit")
    tau_n_s: float = param(0.1, ge=0.0, le=5.0, unit="s", doc="shaft speed time constant")
    n_dot_max: float = param(200.0, ge=0.0, unit="rps/s", doc="shaft acceleration limit (0 = none)")
    T_nn: tuple[float, float] = param(
        (3.65034e-3, 5.10256e-3), unit="N/rps^2", doc="thrust coefficient (forward, reverse)"
    )
    T_nu: tuple[float, float] = param(
        (1.52468e-4, 4.55822e-2), unit="N s/(rps m)", doc="advance-speed coefficient (fwd, rev)"
    )
    motor_x: float = param(0.4, gt=0.0, le=5.0, unit="m", doc="OmniX motors at x = +/- motor_x")
    motor_y: float = param(0.15, gt=0.0, le=5.0, unit="m", doc="... and y = +/- motor_y")
    mixer: MixerConfig = param(default_factory=MixerConfig, doc="ArduPilot mixer parameters")
    allocation: AllocationConfig | None = param(
        None,
        doc="offline runs: the service's allocation in front of the mixer; "
        "null = the plain encoder (tau / encoder_force_max, linear)",
    )
    encoder_force_max: tuple[float, float, float] = param(
        (8.0, 4.0, 2.5), unit="N, N, N m", doc="offline, allocation null: encoder force_max"
    )

    def propeller(self) -> PropellerParams:
        return PropellerParams(
            T_nn_fwd=self.T_nn[0],
            T_nn_rev=self.T_nn[1],
            T_nu_fwd=self.T_nu[0],
            T_nu_rev=self.T_nu[1],
            n_max=self.n_max,
            tau_n_s=self.tau_n_s,
            n_dot_max=self.n_dot_max,
        )

    def places(self) -> tuple[MotorPlace, ...]:
        return omnix_layout(self.motor_x, self.motor_y)


def build_actuators(cfg: ActuatorsConfig, *, input_kind: str = "tau") -> ActuatorModel | None:
    """The actuator chain of a scenario: None for ``ideal``.

    ``input_kind`` ``"tau"`` (offline: the controller's force through the service's allocation)
    or ``"channels"`` (SITL: the vehicle's throttle / lateral / steering channels).
    """
    if cfg.type == "ideal":
        return None
    if cfg.type in ("twin", "rudder"):
        return _hull_actuators(cfg, input_kind)
    if cfg.type == "cybership2":
        cs2 = Cybership2Actuators(cfg.cybership2, tau_n_s=cfg.tau_n_s, n_dot_max=cfg.n_dot_max)
        if input_kind == "channels":
            return cs2
        thr = Cybership2Allocator(cfg.cybership2)

        def per_thruster(tau: Vec3, nu: Vec3) -> Sequence[float]:
            return thr.allocate(tau, nu).commands

        return TauDriven(per_thruster, cs2)
    chain = ChannelDriven(OmniMixer(cfg.mixer.params(2)), OmniBoat(cfg.places(), cfg.propeller()))
    if input_kind == "channels":
        return chain
    if cfg.allocation is not None:
        alloc = ChannelAllocator(cfg.allocation)

        def allocate(tau: Vec3, nu: Vec3) -> Vec3:
            return alloc.allocate(tau).u

        return TauDriven(allocate, chain)
    fmax = cfg.encoder_force_max

    def linear(tau: Vec3, nu: Vec3) -> Vec3:
        return normalise(tau, fmax)

    return TauDriven(linear, chain)


def _hull_actuators(cfg: ActuatorsConfig, input_kind: str) -> ActuatorModel:
    """The underactuated hulls' chains (:mod:`asvpilot_sim.hulls`)."""
    from asvpilot_sim.hulls import RudderBoat, TwinThrusters

    inner: ActuatorModel
    if cfg.type == "twin":
        inner = TwinThrusters(cfg.twin)
        twin = cfg.twin

        def alloc(tau: Vec3, nu: Vec3) -> Sequence[float]:
            return twin.allocate(tau).commands

    else:
        inner = RudderBoat(cfg.rudder, tau_n_s=cfg.tau_n_s)
        rud = cfg.rudder

        def alloc(tau: Vec3, nu: Vec3) -> Sequence[float]:
            return rud.allocate(tau, nu).commands

    return inner if input_kind == "channels" else TauDriven(alloc, inner)


def controller_limits(cfg: ActuatorsConfig, box: Saturation) -> Limits | None:
    """What a controller clips with offline: the same allocation model the service is given
    for these actuators (so anti-windup sees what is delivered), or None for the plain box."""
    if cfg.type == "twin":
        return HullLimits(cfg.twin)
    if cfg.type == "rudder":
        return HullLimits(cfg.rudder)
    if cfg.type == "cybership2":
        return DeliveredLimits(box, thrusters=Cybership2Allocator(cfg.cybership2))
    if cfg.type == "omni" and cfg.allocation is not None:
        return DeliveredLimits(box, channels=ChannelAllocator(cfg.allocation))
    return None
