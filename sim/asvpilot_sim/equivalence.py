"""The MAVLink round trip, offline: what the service sees of the plant and what the plant gets.

Used to show that the service against the lockstep SITL computes what the control core
computes offline (tests/service/test_sitl_loop.py): LOCAL_POSITION_NED and ATTITUDE carry
float32, and the ``actuator_control`` encoder carries float32 normalised commands.
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from asvpilot.frames import body_to_earth
from asvpilot.link.setpoint import denormalise, normalise
from asvpilot.service.vehicle_state import state_from_fields

__all__ = ["float32", "mavlink_actuate_for", "mavlink_measure"]

Vec3 = tuple[float, float, float]

_F = struct.Struct("<f")


def float32(x: float) -> float:
    """x rounded to the nearest float32 (as packed into a MAVLink float field)."""
    return float(_F.unpack(_F.pack(x))[0])


def mavlink_measure(eta: Vec3, nu: Vec3) -> tuple[Vec3, Vec3]:
    """(eta, nu) -> LOCAL_POSITION_NED + ATTITUDE fields (as the SITL fills them) -> the
    service's conversion (:func:`asvpilot.service.vehicle_state.state_from_fields`)."""
    x, y, psi = eta
    u, v, r = nu
    vn, ve = body_to_earth(psi, u, v)
    return state_from_fields(
        float32(x), float32(y), float32(vn), float32(ve), float32(psi), float32(r)
    )


def mavlink_actuate_for(force_max: Vec3) -> Callable[[Vec3], Vec3]:
    """tau -> normalised -> float32 (SET_ACTUATOR_CONTROL_TARGET) -> force at the vehicle."""

    def actuate(tau: Vec3) -> Vec3:
        u = normalise(tau, force_max)
        return denormalise((float32(u[0]), float32(u[1]), float32(u[2])), force_max)

    return actuate
