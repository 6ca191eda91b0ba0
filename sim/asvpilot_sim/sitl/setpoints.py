"""Setpoint inputs, what the vehicle applies, and the setpoint / GCS failsafes.

Three paths, each only from MAV_GCS_SYSID (ArduPilot's rule for RC overrides and
MANUAL_CONTROL), only addressed to our sysid, only while armed:

- RC_CHANNELS_OVERRIDE (MANUAL mode only): throttle = surge on RCMAP_THROTTLE, steering =
  yaw moment on RCMAP_ROLL, lateral = sway on RCMAP_YAW; 65535 leaves a channel, 0
  releases it (channels 9-18: 0 and 65535 leave, 65534 releases).
- MANUAL_CONTROL: x surge, y sway, r yaw, / 1000; INT16_MAX leaves an axis. Like ArduPilot,
  which turns MANUAL_CONTROL into RC overrides, the axes it sets show as overrides on their
  RCMAP channels (1500 + 500 u) in RC_CHANNELS.
- SET_ACTUATOR_CONTROL_TARGET (group 0): the slots ASV_ACT_*; on a thruster-level plant
  (``actuators: cybership2``) controls[0..4] are the five thruster commands. Not RC input:
  RC_CHANNELS does not show it.

What is applied (:meth:`Setpoints.applied`) is zero while disarmed or in failsafe; the
vehicle reports it in SERVO_OUTPUT_RAW for every path.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.setpoint import (
    MANUAL_INVALID,
    RC_CHANNELS,
    RC_IGNORE,
    RC_RELEASE,
    norm_from_pwm,
    pwm_from_norm,
)
from asvpilot_sim.sitl.params import ParamTable
from asvpilot_sim.sitl.status import MODE_MANUAL, VehicleCounters, VehicleStatus

__all__ = ["AXIS_RCMAP", "Setpoints"]

AXIS_RCMAP = ("RCMAP_THROTTLE", "RCMAP_YAW", "RCMAP_ROLL")
"""RC channel parameter of surge, sway and yaw (throttle, lateral, steering)."""
_RC_FIELDS = operator.attrgetter(*(f"chan{ch}_raw" for ch in range(1, RC_CHANNELS + 1)))
"""chan1_raw .. chan18_raw of an RC_CHANNELS_OVERRIDE, in one call (the lockstep's hot path)."""
DIRECT_SLOTS = (0, 1, 2, 3, 4)
"""Thruster-level plant: n1, n2, n3, delta1, delta2 in SET_ACTUATOR_CONTROL_TARGET."""


class Setpoints:
    """The vehicle's setpoint state: last accepted command, RC input, failsafe.

    Parameters
    ----------
    status, params, counters
        The vehicle's (shared, read here).
    direct : bool
        Thruster-level plant: only SET_ACTUATOR_CONTROL_TARGET with five commands.
    notify : callable
        ``notify(text, severity)``: a STATUSTEXT and a log line.
    hold : callable
        Switch to HOLD (FS_ACTION >= 1: the SITL has no RTL, every action holds).
    """

    def __init__(
        self,
        status: VehicleStatus,
        params: ParamTable,
        counters: VehicleCounters,
        *,
        direct: bool,
        notify: Callable[[str, int], None],
        hold: Callable[[], object],
    ) -> None:
        self.status = status
        self.params = params
        self.counters = counters
        self.direct = direct
        self.notify = notify
        self.hold = hold
        self.u: list[float] = [0.0] * (len(DIRECT_SLOTS) if direct else 3)
        """Last accepted normalised command (surge, sway, yaw; or the five thrusters)."""
        self.rc_in: list[int] = [0] * RC_CHANNELS
        """RC input per channel as the vehicle uses it: accepted overrides [us], 0 = none."""
        self.last_setpoint_t: float | None = None
        self.in_failsafe = False
        self.failsafe_reason = ""
        self.last_gcs_heartbeat_wall: float | None = None

    # ------------------------------------------------------------------ what is applied
    def applied(self) -> tuple[float, ...]:
        """The normalised command the actuators get now (zero when disarmed or in failsafe)."""
        if not self.status.armed or self.in_failsafe:
            return (0.0,) * len(self.u)
        return tuple(self.u)

    def reset(self) -> None:
        """Arming or disarming: neutral, no input, nothing timed out."""
        self.u = [0.0] * len(self.u)
        self.rc_in = [0] * RC_CHANNELS
        self.last_setpoint_t = None
        self.in_failsafe = False

    # ------------------------------------------------------------------ inputs
    def allowed(self, msg: Any, kind: str, *, manual_only: bool, target: int) -> bool:
        """Addressed to us, from MAV_GCS_SYSID, armed (and in MANUAL if asked); else counted."""
        if target != self.status.sysid:
            self.counters.reject(f"{kind}: not addressed to us")
            return False
        if msg.get_srcSystem() != self.params["MAV_GCS_SYSID"]:
            self.counters.reject(f"{kind}: not from MAV_GCS_SYSID")
            return False
        if not self.status.armed:
            self.counters.reject(f"{kind}: disarmed")
            return False
        if self.direct and kind != "actuator_control":
            self.counters.reject(f"{kind}: thruster-level vehicle takes actuator_control only")
            return False
        if manual_only and self.status.mode != MODE_MANUAL:
            self.counters.reject(f"{kind}: not in MANUAL")
            return False
        return True

    def _accept(self, u: list[float], t: float, wall: float) -> None:
        self.u = u
        self.last_setpoint_t = t
        self.counters.setpoints += 1
        if self.in_failsafe and self.failsafe_reason.startswith("no setpoint"):
            self.check_failsafe(t, wall)

    def rc_override(self, msg: Any, t: float, wall: float) -> None:
        if not self.allowed(msg, "rc_override", manual_only=True, target=msg.target_system):
            return
        rc_in = list(self.rc_in)
        touched = set()
        for ch, raw in enumerate(_RC_FIELDS(msg), start=1):
            if ch <= 8:  # MAVLink: UINT16_MAX ignores the channel, 0 releases it
                if raw == RC_IGNORE:
                    continue
                release = raw == RC_RELEASE
            else:  # chan9..18: 0 and UINT16_MAX ignore, UINT16_MAX - 1 releases
                if raw in (0, RC_IGNORE):
                    continue
                release = raw == RC_IGNORE - 1
            rc_in[ch - 1] = 0 if release else raw
            touched.add(ch)
        u = list(self.u)
        for axis, pname in enumerate(AXIS_RCMAP):
            ch = int(self.params[pname])
            if ch in touched:
                u[axis] = 0.0 if rc_in[ch - 1] == 0 else norm_from_pwm(rc_in[ch - 1])
        self.rc_in = rc_in
        self._accept(u, t, wall)

    def manual_control(self, msg: Any, t: float, wall: float) -> None:
        if not self.allowed(msg, "manual_control", manual_only=False, target=msg.target):
            return
        u = list(self.u)
        rc_in = list(self.rc_in)
        for axis, raw in enumerate((msg.x, msg.y, msg.r)):
            if raw != MANUAL_INVALID:
                u[axis] = max(-1.0, min(1.0, raw / 1000.0))
                rc_in[int(self.params[AXIS_RCMAP[axis]]) - 1] = pwm_from_norm(u[axis])
        self.rc_in = rc_in
        self._accept(u, t, wall)

    def actuator_control(self, msg: Any, t: float, wall: float) -> None:
        if not self.allowed(msg, "actuator_control", manual_only=False, target=msg.target_system):
            return
        if msg.group_mlx != 0:
            self.counters.reject("actuator_control: group not 0")
            return
        p = self.params
        slots = (
            DIRECT_SLOTS
            if self.direct
            else (int(p["ASV_ACT_SURGE"]), int(p["ASV_ACT_SWAY"]), int(p["ASV_ACT_YAW"]))
        )
        u = []
        for s in slots:
            x = float(msg.controls[s])
            u.append(max(-1.0, min(1.0, x)) if math.isfinite(x) else 0.0)
        self._accept(u, t, wall)

    def gcs_heartbeat(self, wall: float) -> None:
        self.last_gcs_heartbeat_wall = wall

    # ------------------------------------------------------------------ failsafe
    def check_failsafe(self, t: float, wall: float) -> None:
        """Enter or leave the failsafe (sim time ``t`` for setpoints, wall for the GCS)."""
        if not self.status.armed:
            return
        p = self.params
        reason = ""
        timeout = p["RC_OVERRIDE_TIME"]
        # Like ArduPilot: the timeout runs from the last setpoint; before the first one after
        # arming the force is zero anyway and nothing has "timed out".
        if self.last_setpoint_t is not None and t - self.last_setpoint_t > timeout:
            reason = f"no setpoint for {timeout:g} s"
        if (
            not reason
            and p["FS_GCS_ENABLE"] >= 1
            and (
                self.last_gcs_heartbeat_wall is None
                or wall - self.last_gcs_heartbeat_wall > p["FS_GCS_TIMEOUT"]
            )
        ):
            reason = "GCS heartbeat lost"
        if reason and not self.in_failsafe:
            self.in_failsafe = True
            self.rc_in = [0] * RC_CHANNELS  # no override is in use any more
            self.failsafe_reason = reason
            self.counters.failsafes += 1
            self.notify(f"Failsafe: {reason}: zero force", mavlink.MAV_SEVERITY_WARNING)
            if p["FS_ACTION"] >= 1:
                self.hold()
        elif not reason and self.in_failsafe:
            self.in_failsafe = False
            self.notify(f"Failsafe cleared ({self.failsafe_reason})", mavlink.MAV_SEVERITY_INFO)
            self.failsafe_reason = ""
