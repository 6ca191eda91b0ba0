"""How a force/moment setpoint travels in MAVLink: the one definition both ends use.

There is no standard force/torque message (see docs/service.md, "Output encoders").
tau = (X [N], Y [N], N [N m]) is normalised by configured per-axis maxima into [-1, 1] and
carried by one of:

``rc_override``
    RC_CHANNELS_OVERRIDE, PWM = 1500 + 500 u on configured channels (ArduPilot omni boat in
    MANUAL: throttle = surge, steering = yaw moment, lateral = sway). 65535 = leave the
    channel as it is; 0 = release the channel (neutral here: there is no RC receiver).
``manual_control``
    MANUAL_CONTROL with the spec's semantics: x = surge, y = sway, r = yaw, int16 in
    [-1000, 1000]; INT16_MAX marks an axis as invalid (left as it is).
``actuator_control``
    SET_ACTUATOR_CONTROL_TARGET group 0, ``controls[slot]`` in [-1, 1] with a configured slot
    per axis (group 0 has no lateral slot, so the mapping must be configured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from asvpilot.config import param

__all__ = [
    "RC_IGNORE",
    "RC_RELEASE",
    "ActuatorSlots",
    "RcChannels",
    "denormalise",
    "norm_from_pwm",
    "normalise",
    "pwm_from_norm",
]

Vec3 = tuple[float, float, float]

RC_IGNORE = 65535
RC_RELEASE = 0
MANUAL_INVALID = 32767
RC_CHANNELS = 18


def _clip1(x: float) -> float:
    if not math.isfinite(x):
        return 0.0
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


def normalise(tau: Vec3, force_max: Vec3) -> Vec3:
    """tau / force_max per axis, saturated to [-1, 1]; a non-finite input becomes 0."""
    return (
        _clip1(tau[0] / force_max[0]),
        _clip1(tau[1] / force_max[1]),
        _clip1(tau[2] / force_max[2]),
    )


def denormalise(u: Vec3, force_max: Vec3) -> Vec3:
    """Normalised command back to N, N, N m (saturated at the maxima)."""
    return (_clip1(u[0]) * force_max[0], _clip1(u[1]) * force_max[1], _clip1(u[2]) * force_max[2])


def pwm_from_norm(u: float) -> int:
    """PWM [us] for a normalised value: 1500 + 500 u, rounded, within [1000, 2000]."""
    return 1500 + round(500.0 * _clip1(u))


def norm_from_pwm(pwm: int) -> float:
    """Normalised value of a PWM [us], saturated to [-1, 1]."""
    return _clip1((pwm - 1500) / 500.0)


@dataclass(frozen=True, kw_only=True)
class RcChannels:
    """RC channels (1-based) carrying each axis (ArduPilot RCMAP_THROTTLE/ROLL/YAW)."""

    surge: int = param(3, ge=1, le=RC_CHANNELS, doc="throttle channel (RCMAP_THROTTLE)")
    sway: int = param(4, ge=1, le=RC_CHANNELS, doc="lateral channel (RCMAP_YAW)")
    yaw: int = param(1, ge=1, le=RC_CHANNELS, doc="steering channel (RCMAP_ROLL)")

    def __post_init__(self) -> None:
        if len({self.surge, self.sway, self.yaw}) != 3:
            raise ValueError("rc channels for surge, sway and yaw must differ")


@dataclass(frozen=True, kw_only=True)
class ActuatorSlots:
    """``controls[]`` slots of SET_ACTUATOR_CONTROL_TARGET group 0 for each axis."""

    surge: int = param(3, ge=0, le=7, doc="slot of the surge command (3 = throttle)")
    sway: int = param(4, ge=0, le=7, doc="slot of the sway command (no standard slot)")
    yaw: int = param(2, ge=0, le=7, doc="slot of the yaw moment command (2 = yaw)")

    def __post_init__(self) -> None:
        if len({self.surge, self.sway, self.yaw}) != 3:
            raise ValueError("actuator slots for surge, sway and yaw must differ")
