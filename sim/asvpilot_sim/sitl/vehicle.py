"""What the simulated vehicle does on MAVLink: identity, streams, commands, parameters,
setpoint inputs and failsafes. Synchronous: :class:`SitlVehicle` is driven by the runner with
received messages and clock ticks and hands outgoing messages to its links.

Behaviour (ArduPilot Rover where it has one):

- HEARTBEAT 1 Hz (wall clock), MAV_TYPE_SURFACE_BOAT, MAV_AUTOPILOT_ARDUPILOTMEGA, Rover
  custom modes MANUAL (0) and HOLD (4), armed bit in base_mode, system_status STANDBY /
  ACTIVE.
- Streams per link at configurable rates: LOCAL_POSITION_NED, ATTITUDE, SYS_STATUS (sensors
  healthy, geofence bit healthy), SYSTEM_TIME, GLOBAL_POSITION_INT, HOME_POSITION,
  RC_CHANNELS (the overrides in use) and SERVO_OUTPUT_RAW (the outputs applied), so that a
  sender can see whether its setpoints are obeyed. SET_MESSAGE_INTERVAL,
  REQUEST_DATA_STREAM and REQUEST_MESSAGE are honoured; AUTOPILOT_VERSION carries the
  MAVLink 2 capability bit.
- COMMAND_ACK for every COMMAND_LONG / COMMAND_INT addressed to us; MAV_RESULT_UNSUPPORTED
  for commands we do not implement. ARM_DISARM only for param1 exactly 1 or 0. TIMESYNC
  answered. FILE_TRANSFER_PROTOCOL gets a NAK so that MAVProxy falls back to the parameter
  protocol at once; PARAM_REQUEST_LIST draws at most one list per link per second.
- Setpoints: RC_CHANNELS_OVERRIDE (MANUAL mode, armed, from SYSID_MYGCS only), MANUAL_CONTROL
  (x surge, y sway, r yaw; armed, from SYSID_MYGCS) and SET_ACTUATOR_CONTROL_TARGET (group 0,
  configured slots; armed, from SYSID_MYGCS). Normalised commands times ASV_FMAX_*;
  the plant then applies its actuator limits.
- Failsafe: no setpoint for RC_OVERRIDE_TIME while armed -> zero force, a STATUSTEXT, a
  counter (and HOLD with FS_ACTION = 1); optional GCS-heartbeat failsafe; disarm -> zero force.
- Signing: with a key, unsigned or badly signed packets are rejected (counted) unless
  allow_unsigned is set.
- Every rejection is counted under a key from a fixed set (:data:`REJECT_REASONS`), never
  under something a packet chose (a mode number, a sysid, a command id).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.frames import body_to_earth
from asvpilot.link.codec import LinkCounters, MavCodec
from asvpilot.link.modes import GUIDED, HOLD, MANUAL, ROVER_MODES
from asvpilot.link.setpoint import (
    MANUAL_INVALID,
    RC_CHANNELS,
    RC_IGNORE,
    RC_RELEASE,
    denormalise,
    norm_from_pwm,
    pwm_from_norm,
)
from asvpilot_sim.actuators import ChannelDriven, Cybership2Actuators
from asvpilot_sim.mixer import MixerParams
from asvpilot_sim.plant import Cybership2
from asvpilot_sim.sitl.config import SitlConfig
from asvpilot_sim.sitl.params import ParamTable
from asvpilot_sim.sitl.routing import Router, inbound_from_message

__all__ = ["MODE_HOLD", "MODE_MANUAL", "SitlLink", "SitlVehicle"]

Vec3 = tuple[float, float, float]

# the modes this SITL implements; numbers and names from asvpilot/link/modes.py
MODE_MANUAL, MODE_HOLD, MODE_GUIDED = MANUAL, HOLD, GUIDED
MODE_NAMES = {m: ROVER_MODES[m] for m in (MODE_MANUAL, MODE_HOLD, MODE_GUIDED)}

COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
MIXER_PARAM_NAMES = (
    "FRAME_TYPE",
    "MOT_THST_EXPO",
    "MOT_SLEWRATE",
    "MOT_THR_MIN",
    "MOT_THR_MAX",
    "PILOT_STEER_TYPE",
)
EARTH_RADIUS_M = 6378137.0

# Stream ids we serve, and which REQUEST_DATA_STREAM groups they belong to.
STREAMED = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "local_position_ned",
    mavlink.MAVLINK_MSG_ID_ATTITUDE: "attitude",
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: "sys_status",
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: "system_time",
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "global_position_int",
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: "home_position",
    mavlink.MAVLINK_MSG_ID_RC_CHANNELS: "rc_channels",
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: "servo_output_raw",
}
DATA_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (mavlink.MAVLINK_MSG_ID_SYS_STATUS,),
    mavlink.MAV_DATA_STREAM_POSITION: (
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,),
    # ArduPilot's STREAM_RC_CHANNELS group (SRn_RC_CHAN)
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: (
        mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
        mavlink.MAVLINK_MSG_ID_RC_CHANNELS,
    ),
}
SETPOINT_IDS = {
    mavlink.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE,
    mavlink.MAVLINK_MSG_ID_MANUAL_CONTROL,
    mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
}
# SYS_STATUS sensor bits of a healthy boat as ArduPilot reports them. The geofence bit is
# "healthy" only (no fence present): MAVProxy's fence module starts out healthy and says
# "fence breach" on the first SYS_STATUS whose health lacks MAV_SYS_STATUS_GEOFENCE.
SENSORS_PRESENT = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
SENSORS_HEALTH_ONLY = mavlink.MAV_SYS_STATUS_GEOFENCE

# PARAM_REQUEST_LIST: one full list per link per this many seconds (wall clock); requests in
# between are counted and answered by one more list when the interval is over, so a flood
# of 14-byte requests can draw at most one list per interval (no amplification).
PARAM_LIST_INTERVAL_S = 1.0

# Stream rate limits per message per link. ArduPilot (GCS_MAVLINK::set_message_interval)
# answers a SET_MESSAGE_INTERVAL faster than 0.8 x SCHED_LOOP_RATE with MAV_RESULT_DENIED
# (Rover, 400 Hz loop: intervals under 3 ms), an interval below -1 with DENIED, clamps
# intervals above 60 s to 60 s, and caps REQUEST_DATA_STREAM rates silently (that message
# has no ACK). The SITL gives the same answers with a lower limit: a real autopilot's UART
# bounds its streams, our UDP/TCP links do not, so one 40-byte request must not be able to
# draw hundreds of messages per second (issue 10). 100 Hz = twice the default state rate.
MAX_STREAM_HZ = 100.0
MAX_STREAM_INTERVAL_S = 60.0

# ArduPilot's rule for MAV_CMD_COMPONENT_ARM_DISARM: is_equal(param1, 1) arms,
# is_zero(param1) disarms (|x| < FLT_EPSILON), anything else is MAV_RESULT_UNSUPPORTED.
FLT_EPSILON = 1.1920929e-07

# Every rejection reason the vehicle counts; anything else (e.g. the runner's handler
# errors) is counted under its own name while fewer than MAX_OTHER_REASONS such names exist,
# then as "other": the table cannot grow with what strangers send.
REJECT_REASONS = frozenset(
    {
        "unsigned or bad signature",
        *(
            f"{kind}: {why}"
            for kind in ("rc_override", "manual_control", "actuator_control")
            for why in ("not addressed to us", "not from SYSID_MYGCS", "disarmed")
        ),
        "rc_override: not in MANUAL",
        "actuator_control: group not 0",
        "set_mode: unknown mode",
        "command: bad parameters",
        "stream: faster than MAX_STREAM_HZ",
        "command: unsupported",
        "arm: param1 not 0 or 1",
        "param_request_list: rate limited",
        "param_set: unknown parameter",
        "param_set: refused",
    }
)
MAX_OTHER_REASONS = 16
OTHER_REASON = "other"

# MAVLink FTP opcodes / errors used for the fast NAK
FTP_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7


def _param_name(msg: Any) -> str:
    """PARAM_* param_id as text (pymavlink gives str or bytes, NUL padded)."""
    pid = msg.param_id
    text = pid if isinstance(pid, str) else pid.decode(errors="replace")
    return str(text).rstrip("\x00")


@dataclass
class SitlLink:
    """One connection of the vehicle: its codec and its own stream schedule."""

    name: str
    codec: MavCodec
    send_bytes: Callable[[bytes], bool]
    intervals: dict[int, float] = field(default_factory=dict)
    """Stream interval per message id [s]; absent or <= 0 = off."""
    due: dict[int, float] = field(default_factory=dict)
    param_list_wall: float | None = None
    """Wall time [s] the last full parameter list was sent on this link."""
    param_list_pending: bool = False
    """A PARAM_REQUEST_LIST arrived within PARAM_LIST_INTERVAL_S: one more list is due."""

    def send(self, msg: Any) -> None:
        data = self.codec.pack(msg)
        if not self.send_bytes(data):
            self.codec.counters.tx_dropped += 1


@dataclass
class VehicleCounters:
    """Vehicle-level counters (the links count bytes, packets, malformed and loss)."""

    setpoints: int = 0
    failsafes: int = 0
    lockstep_timeouts: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str) -> None:
        """Count one rejection; the key set stays bounded (see REJECT_REASONS)."""
        if reason not in REJECT_REASONS and reason not in self.rejected:
            others = sum(1 for k in self.rejected if k not in REJECT_REASONS)
            if others >= MAX_OTHER_REASONS:
                reason = OTHER_REASON
        self.rejected[reason] = self.rejected.get(reason, 0) + 1


class SitlVehicle:
    """The MAVLink behaviour around a :class:`Cybership2` plant.

    Parameters
    ----------
    plant : Cybership2
        The simulated hull (its actuator limits apply to what the setpoints ask).
    cfg : SitlConfig
        Vehicle behaviour.
    force_max : (3,)
        Force at normalised command 1, per axis (initial ASV_FMAX_*).
    sign_required : bool
        Signing is on and unsigned packets are to be rejected.
    log : callable
        Where human-readable events go (failsafe, arming, mode changes).
    """

    def __init__(
        self,
        plant: Cybership2,
        cfg: SitlConfig,
        force_max: Vec3,
        *,
        sign_required: bool = False,
        log: Callable[[str], None] = print,
    ) -> None:
        self.plant = plant
        self.cfg = cfg
        self.sysid = cfg.sysid
        # Thruster-level plant: setpoints go to ArduPilot's omni mixer in front of the thrusters
        # (asvpilot_sim.sitl.mixer), with its MOT_* parameters served and settable.
        self.mixed = plant.actuators if isinstance(plant.actuators, ChannelDriven) else None
        # Cybership II thruster-level plant: SET_ACTUATOR_CONTROL_TARGET controls[0..4] are the
        # thruster commands (n1, n2, n3, delta1, delta2) / limits; other setpoints are refused.
        self.direct = plant.actuators if isinstance(plant.actuators, Cybership2Actuators) else None
        mixer_params = None
        if self.mixed is not None:
            mp = self.mixed.mixer.params
            mixer_params = {n: float(getattr(mp, n)) for n in MIXER_PARAM_NAMES}
        self.params = ParamTable(cfg, force_max, mixer_params)
        self.links: list[SitlLink] = []
        self.sign_required = sign_required
        self.log = log
        self.armed = False
        self.mode = MODE_MANUAL
        self.u: list[float] = [0.0, 0.0, 0.0]
        """Last accepted normalised setpoint (surge, sway, yaw)."""
        self.last_setpoint_t: float | None = None
        self.in_failsafe = False
        self.failsafe_reason = ""
        self.last_gcs_heartbeat_wall: float | None = None
        self.counters = VehicleCounters()
        self.boot_wall = time.monotonic()
        self.next_heartbeat_wall = 0.0
        self.setpoint_event: Callable[[], None] | None = None
        """Called for every setpoint message from SYSID_MYGCS (the lockstep clock waits on it)."""
        self.rc_in: list[int] = [0] * RC_CHANNELS
        """RC input per channel as the vehicle uses it: accepted overrides [us], 0 = none."""
        self.wall_clock: Callable[[], float] = time.monotonic
        """Wall clock [s] of the rate limits (replaceable in tests)."""
        self.router = Router(self.sysid, COMPID)
        """MAVLink routing between the links (routing.py), one router link per SitlLink."""

    # ------------------------------------------------------------------ links and output
    def add_link(self, link: SitlLink) -> None:
        rates = self.cfg.streams
        for msgid, attr in STREAMED.items():
            hz = getattr(rates, attr)
            if hz > 0:
                link.intervals[msgid] = 1.0 / hz
        self.router.add_link()
        self.links.append(link)

    def broadcast(self, msg: Any) -> None:
        for link in self.links:
            link.send(msg)

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.log(text)
        self.broadcast(mavlink.MAVLink_statustext_message(severity, text[:50].encode()))

    @property
    def force_max(self) -> Vec3:
        p = self.params
        return (p["ASV_FMAX_X"], p["ASV_FMAX_Y"], p["ASV_FMAX_N"])

    def tau(self) -> tuple[float, ...]:
        """What the plant is given now: force and moment [N, N, N m] for the ideal plant, or
        the (throttle, lateral, steering) channels in [-1, 1] for a thruster-level plant (whose
        actuator chain is the ArduPilot mixer, :mod:`asvpilot_sim.sitl.mixer`)."""
        if not self.armed or self.in_failsafe:
            return (0.0, 0.0, 0.0)
        if self.mixed is not None:
            self._sync_mixer()
            return (self.u[0], self.u[1], self.u[2])
        if self.direct is not None:
            return tuple(self.u)
        return denormalise((self.u[0], self.u[1], self.u[2]), self.force_max)

    def _sync_mixer(self) -> None:
        """Apply PARAM_SET changes of the MOT_* / PILOT_STEER_TYPE parameters to the mixer."""
        assert self.mixed is not None
        mp = self.mixed.mixer.params
        p = self.params
        if any(p[n] != getattr(mp, n) for n in MIXER_PARAM_NAMES):
            kw = {n: p[n] for n in MIXER_PARAM_NAMES}
            kw["FRAME_TYPE"] = mp.FRAME_TYPE
            kw["PILOT_STEER_TYPE"] = int(kw["PILOT_STEER_TYPE"])
            if kw["PILOT_STEER_TYPE"] == 1:  # two paddles: not modelled, treated as default
                kw["PILOT_STEER_TYPE"] = 0
            self.mixed.mixer.params = MixerParams(**kw)  # type: ignore[arg-type]

    # ------------------------------------------------------------------ messages out
    def heartbeat(self) -> Any:
        base = (
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        )
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        if self.in_failsafe and self.armed:
            status = mavlink.MAV_STATE_CRITICAL
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_SURFACE_BOAT,
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            base,
            self.mode,
            status,
            3,
        )

    def _boot_ms(self, t: float) -> int:
        return round(t * 1000.0) & 0xFFFFFFFF

    def state_messages(self, t: float) -> tuple[Any, Any]:
        """LOCAL_POSITION_NED and ATTITUDE for sim time ``t``."""
        p = self.plant
        vn, ve = body_to_earth(p.psi, p.u, p.v)
        ms = self._boot_ms(t)
        return (
            mavlink.MAVLink_local_position_ned_message(ms, p.x, p.y, 0.0, vn, ve, 0.0),
            mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, p.psi, 0.0, 0.0, p.r),
        )

    def _global_position(self, t: float) -> Any:
        p = self.plant
        o = self.cfg.origin
        lat = o.lat_deg + math.degrees(p.x / EARTH_RADIUS_M)
        lon = o.lon_deg + math.degrees(p.y / (EARTH_RADIUS_M * math.cos(math.radians(o.lat_deg))))
        vn, ve = body_to_earth(p.psi, p.u, p.v)
        hdg = round(math.degrees(p.psi) * 100.0) % 36000
        return mavlink.MAVLink_global_position_int_message(
            self._boot_ms(t),
            round(lat * 1e7),
            round(lon * 1e7),
            round(o.alt_m * 1000),
            0,
            round(vn * 100),
            round(ve * 100),
            0,
            hdg,
        )

    def _home(self) -> Any:
        o = self.cfg.origin
        return mavlink.MAVLink_home_position_message(
            round(o.lat_deg * 1e7),
            round(o.lon_deg * 1e7),
            round(o.alt_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
        )

    def _sys_status(self) -> Any:
        tot = self.link_totals()
        drops = tot.rx_malformed
        seen = drops + tot.rx_packets
        return mavlink.MAVLink_sys_status_message(
            SENSORS_PRESENT,
            SENSORS_PRESENT,
            SENSORS_PRESENT | SENSORS_HEALTH_ONLY,
            50,
            12600,
            -1,
            -1,
            round(10000 * drops / seen) if seen else 0,  # drop_rate_comm [c%]
            min(drops, 0xFFFF),  # errors_comm
            0,
            0,
            0,
            0,
        )

    def applied_norm(self) -> Vec3:
        """The normalised command the actuators get now (zero when disarmed or in failsafe)."""
        fm = self.force_max
        tau = self.tau()
        return (tau[0] / fm[0], tau[1] / fm[1], tau[2] / fm[2])

    def _rc_channels(self, t: float) -> Any:
        """RC_CHANNELS: the RC input the vehicle uses, i.e. the overrides it accepted."""
        return mavlink.MAVLink_rc_channels_message(self._boot_ms(t), RC_CHANNELS, *self.rc_in, 255)

    def _servo_output_raw(self, t: float) -> Any:
        """SERVO_OUTPUT_RAW: PWM of what is applied, surge / sway / yaw on their RCMAP channels
        (ArduPilot: SERVOn_FUNCTION throttle / lateral / steering), 0 on unused outputs."""
        out = [0] * 16
        p = self.params
        u = self.applied_norm()
        for axis, pname in enumerate(("RCMAP_THROTTLE", "RCMAP_YAW", "RCMAP_ROLL")):
            ch = int(p[pname])
            if ch <= 16:
                out[ch - 1] = pwm_from_norm(u[axis])
        usec = round(t * 1e6) & 0xFFFFFFFF
        return mavlink.MAVLink_servo_output_raw_message(usec, 0, *out)

    def _system_time(self, t: float) -> Any:
        return mavlink.MAVLink_system_time_message(int(time.time() * 1e6), self._boot_ms(t))

    def _autopilot_version(self) -> Any:
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        )
        return mavlink.MAVLink_autopilot_version_message(
            caps,
            (4 << 24) | (5 << 16) | (0 << 8) | 255,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x20250001,
            [0] * 18,
        )

    def message_for(self, msgid: int, t: float) -> Any | None:
        """Build one message by id (for streams and REQUEST_MESSAGE)."""
        if msgid == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            return self.state_messages(t)[0]
        if msgid == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            return self.state_messages(t)[1]
        if msgid == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            return self._sys_status()
        if msgid == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
            return self._system_time(t)
        if msgid == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return self._global_position(t)
        if msgid == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return self._home()
        if msgid == mavlink.MAVLINK_MSG_ID_RC_CHANNELS:
            return self._rc_channels(t)
        if msgid == mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW:
            return self._servo_output_raw(t)
        if msgid == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self._autopilot_version()
        if msgid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        return None

    # ------------------------------------------------------------------ clock
    def tick(self, t: float, *, streams: bool = True, skip_state: bool = False) -> None:
        """Send what is due at sim time ``t`` and run the failsafe checks.

        ``skip_state``: LOCAL_POSITION_NED and ATTITUDE are sent by the lockstep clock itself.
        """
        wall = time.monotonic()
        if wall >= self.next_heartbeat_wall:
            self.next_heartbeat_wall = wall + 1.0
            self.broadcast(self.heartbeat())
        if streams:
            state_ids = (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE)
            for link in self.links:
                for msgid, interval in link.intervals.items():
                    if interval <= 0 or (skip_state and msgid in state_ids):
                        continue
                    due = link.due.get(msgid, 0.0)
                    if t + 1e-9 >= due:
                        # next due on the interval grid, without bursts after a stall
                        link.due[msgid] = max(due + interval, t + 0.5 * interval)
                        m = self.message_for(msgid, t)
                        if m is not None:
                            link.send(m)
        self._send_pending_param_lists()
        self._check_failsafe(t, wall)

    def _check_failsafe(self, t: float, wall: float) -> None:
        if not self.armed:
            return
        reason = ""
        timeout = self.params["RC_OVERRIDE_TIME"]
        # Like ArduPilot: the timeout runs from the last setpoint; before the first one after
        # arming the force is zero anyway and nothing has "timed out".
        if self.last_setpoint_t is not None and t - self.last_setpoint_t > timeout:
            reason = f"no setpoint for {timeout:g} s"
        if (
            not reason
            and self.params["FS_GCS_ENABLE"] >= 1
            and (
                self.last_gcs_heartbeat_wall is None
                or wall - self.last_gcs_heartbeat_wall > self.params["FS_GCS_TIMEOUT"]
            )
        ):
            reason = "GCS heartbeat lost"
        if reason and not self.in_failsafe:
            self.in_failsafe = True
            self.rc_in = [0] * RC_CHANNELS  # no override is in use any more
            self.failsafe_reason = reason
            self.counters.failsafes += 1
            self.statustext(f"Failsafe: {reason}: zero force", mavlink.MAV_SEVERITY_WARNING)
            if self.params["FS_ACTION"] >= 1:
                self._set_mode(MODE_HOLD, "failsafe")
        elif not reason and self.in_failsafe:
            self.in_failsafe = False
            self.statustext(f"Failsafe cleared ({self.failsafe_reason})")
            self.failsafe_reason = ""

    # ------------------------------------------------------------------ input
    def on_message(self, link: SitlLink, msg: Any, t: float) -> None:
        """Handle one received message at sim time ``t``."""
        mid = msg.get_msgId()
        if (
            self.sign_required
            and not msg.get_signed()
            and mid != mavlink.MAVLINK_MSG_ID_RADIO_STATUS
        ):
            self.counters.reject("unsigned or bad signature")
            return
        self._forward(link, msg)
        src = msg.get_srcSystem()
        if (
            mid in SETPOINT_IDS
            and src == self.params["SYSID_MYGCS"]
            and self.setpoint_event is not None
        ):
            self.setpoint_event()  # the lockstep clock steps on every setpoint message
        handler = self._handlers.get(mid)
        if handler is not None:
            handler(self, link, msg, t)
        elif mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT and src == self.params["SYSID_MYGCS"]:
            self.last_gcs_heartbeat_wall = time.monotonic()

    def _forward(self, link: SitlLink, msg: Any) -> None:
        """Send ``msg`` as received (signature and all) on the links the router picks."""
        i = next((k for k, lk in enumerate(self.links) if lk is link), None)
        if i is None:
            return
        pkt = inbound_from_message(msg, i, signing=link.codec.signing)
        out = self.router.route(pkt, self.wall_clock())
        if out:
            data = bytes(msg.get_msgbuf())
            for k in out:
                if not self.links[k].send_bytes(data):
                    self.links[k].codec.counters.tx_dropped += 1

    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.sysid) and tc in (0, COMPID)

    def _setpoint_allowed(
        self, msg: Any, kind: str, *, manual_only: bool, target: int | None = None
    ) -> bool:
        """Addressed to us, from SYSID_MYGCS, armed (and in MANUAL if asked); else counted."""
        target = msg.target_system if target is None else target
        if target != self.sysid:
            self.counters.reject(f"{kind}: not addressed to us")
            return False
        if msg.get_srcSystem() != self.params["SYSID_MYGCS"]:
            self.counters.reject(f"{kind}: not from SYSID_MYGCS")
            return False
        if not self.armed:
            self.counters.reject(f"{kind}: disarmed")
            return False
        if self.direct is not None and kind != "actuator_control":
            self.counters.reject(f"{kind}: thruster-level vehicle takes actuator_control only")
            return False
        if manual_only and self.mode != MODE_MANUAL:
            self.counters.reject(f"{kind}: not in MANUAL")
            return False
        return True

    def _accept_setpoint(self, u: list[float], t: float) -> None:
        self.u = u
        self.last_setpoint_t = t
        self.counters.setpoints += 1
        if self.in_failsafe and self.failsafe_reason.startswith("no setpoint"):
            self._check_failsafe(t, time.monotonic())

    def _rc_override(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._setpoint_allowed(msg, "rc_override", manual_only=True):
            return
        p = self.params
        rc_in = list(self.rc_in)
        touched = set()
        for ch in range(1, RC_CHANNELS + 1):
            raw = getattr(msg, f"chan{ch}_raw")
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
        for axis, pname in enumerate(("RCMAP_THROTTLE", "RCMAP_YAW", "RCMAP_ROLL")):
            ch = int(p[pname])
            if ch in touched:
                u[axis] = 0.0 if rc_in[ch - 1] == 0 else norm_from_pwm(rc_in[ch - 1])
        self.rc_in = rc_in
        self._accept_setpoint(u, t)

    def _manual_control(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._setpoint_allowed(msg, "manual_control", manual_only=False, target=msg.target):
            return
        u = list(self.u)
        for axis, raw in enumerate((msg.x, msg.y, msg.r)):
            if raw != MANUAL_INVALID:
                u[axis] = max(-1.0, min(1.0, raw / 1000.0))
        self._accept_setpoint(u, t)

    def _actuator_control(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._setpoint_allowed(msg, "actuator_control", manual_only=False):
            return
        if msg.group_mlx != 0:
            self.counters.reject("actuator_control: group not 0")
            return
        p = self.params
        slots: tuple[int, ...] = (
            int(p["ASV_ACT_SURGE"]),
            int(p["ASV_ACT_SWAY"]),
            int(p["ASV_ACT_YAW"]),
        )
        if self.direct is not None:
            slots = (0, 1, 2, 3, 4)
        u = []
        for s in slots:
            x = float(msg.controls[s])
            u.append(max(-1.0, min(1.0, x)) if math.isfinite(x) else 0.0)
        self._accept_setpoint(u, t)

    def _set_mode(self, mode: int, why: str) -> bool:
        if mode not in MODE_NAMES:
            return False
        if mode != self.mode:
            self.mode = mode
            self.statustext(f"Mode {MODE_NAMES[mode]} ({why})")
        return True

    def _arm(self, arm: bool, why: str) -> None:
        if arm != self.armed:
            self.armed = arm
            self.u = [0.0, 0.0, 0.0]
            self.rc_in = [0] * RC_CHANNELS
            self.last_setpoint_t = None
            self.in_failsafe = False
            self.statustext(("Armed" if arm else "Disarmed") + f" ({why})")

    def _command(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._for_us(msg):
            return
        cmd = msg.command
        p1, p2 = msg.param1, msg.param2
        result = mavlink.MAV_RESULT_ACCEPTED
        follow_up: list[Any] = []
        known = (
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            mavlink.MAV_CMD_DO_SET_MODE,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
            mavlink.MAV_CMD_REQUEST_MESSAGE,
        )
        # Parameters the command uses must be finite and, where they are ids, in range
        # (found by tools/fuzz.py: int(nan) raises, a huge id cannot be packed).
        if cmd in known and not (
            math.isfinite(p1)
            and math.isfinite(p2)
            and -1e7 < p1 < 1e7
            and -1e10 < p2 < 1e10
            and (cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM or 0 <= p1 < 65536)
        ):
            result = mavlink.MAV_RESULT_DENIED
            self.counters.reject("command: bad parameters")
        elif cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p1 == 1.0 or abs(p1) < FLT_EPSILON:
                self._arm(p1 == 1.0, f"command from {msg.get_srcSystem()}")
            else:  # ArduPilot: only exactly 1 or 0 is an arm / disarm request
                result = mavlink.MAV_RESULT_UNSUPPORTED
                self.counters.reject("arm: param1 not 0 or 1")
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not self._set_mode(int(p2), f"command from {msg.get_srcSystem()}"):
                result = mavlink.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid = int(p1)
            interval_us = int(p2)  # ArduPilot: (int32_t)param2
            if msgid not in STREAMED or interval_us < -1:
                result = mavlink.MAV_RESULT_DENIED
            elif 0 < interval_us < 1e6 / MAX_STREAM_HZ:
                result = mavlink.MAV_RESULT_DENIED  # the old rate stays
                self.counters.reject("stream: faster than MAX_STREAM_HZ")
            else:
                if interval_us == -1:
                    link.intervals[msgid] = 0.0
                elif interval_us == 0:
                    hz = getattr(self.cfg.streams, STREAMED[msgid])
                    link.intervals[msgid] = 1.0 / hz if hz > 0 else 0.0
                else:
                    link.intervals[msgid] = min(interval_us * 1e-6, MAX_STREAM_INTERVAL_S)
                link.due[msgid] = t
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = int(p1)
            iv = link.intervals.get(msgid, 0.0)
            follow_up.append(
                mavlink.MAVLink_message_interval_message(msgid, int(iv * 1e6) if iv > 0 else -1)
            )
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msgid = int(p1)
            if msgid == mavlink.MAVLINK_MSG_ID_NAMED_VALUE_INT:
                follow_up.extend(self._counter_messages(t))
            else:
                m = self.message_for(msgid, t)
                if m is None:
                    result = mavlink.MAV_RESULT_DENIED
                else:
                    follow_up.append(m)
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            follow_up.append(self._autopilot_version())
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
            self.counters.reject("command: unsupported")
        link.send(
            mavlink.MAVLink_command_ack_message(
                cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )
        for m in follow_up:
            link.send(m)

    def _set_mode_msg(self, link: SitlLink, msg: Any, t: float) -> None:
        if msg.target_system == self.sysid and not self._set_mode(
            int(msg.custom_mode), f"SET_MODE from {msg.get_srcSystem()}"
        ):
            self.counters.reject("set_mode: unknown mode")

    def _request_data_stream(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._for_us(msg):
            return
        ids: tuple[int, ...]
        if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL:
            ids = tuple(i for g in DATA_STREAM_GROUPS.values() for i in g)
        else:
            ids = DATA_STREAM_GROUPS.get(msg.req_stream_id, ())
        hz = float(msg.req_message_rate)
        if ids and msg.start_stop and hz > MAX_STREAM_HZ:
            hz = MAX_STREAM_HZ  # capped silently, as ArduPilot does (no ACK for this message)
            self.counters.reject("stream: faster than MAX_STREAM_HZ")
        for msgid in ids:
            on = msg.start_stop and hz > 0
            link.intervals[msgid] = 1.0 / hz if on else 0.0
            link.due[msgid] = t

    def _param_request_list(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._for_us(msg):
            return
        last = link.param_list_wall
        if last is not None and self.wall_clock() - last < PARAM_LIST_INTERVAL_S:
            link.param_list_pending = True  # answered once when the interval is over
            self.counters.reject("param_request_list: rate limited")
            return
        self._send_param_list(link)

    def _send_param_list(self, link: SitlLink) -> None:
        link.param_list_wall = self.wall_clock()
        link.param_list_pending = False
        for name in self.params.order:
            link.send(self.params.value_message(name))

    def _send_pending_param_lists(self) -> None:
        for link in self.links:
            last = link.param_list_wall
            if (
                link.param_list_pending
                and last is not None
                and self.wall_clock() - last >= PARAM_LIST_INTERVAL_S
            ):
                self._send_param_list(link)

    def _param_request_read(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._for_us(msg):
            return
        name = _param_name(msg)
        if msg.param_index >= 0:
            if msg.param_index < len(self.params):
                link.send(self.params.value_message(self.params.order[msg.param_index]))
        elif name in self.params.values:
            link.send(self.params.value_message(name))

    def _param_set(self, link: SitlLink, msg: Any, t: float) -> None:
        if not self._for_us(msg):
            return
        name = _param_name(msg)
        if name not in self.params.values:
            self.counters.reject("param_set: unknown parameter")  # bounded key set
            return
        why = self.params.set(name, float(msg.param_value))
        if why is not None:
            self.counters.reject("param_set: refused")
            self.statustext(f"Param refused: {why}"[:50], mavlink.MAV_SEVERITY_WARNING)
        link.send(self.params.value_message(name))

    def _timesync(self, link: SitlLink, msg: Any, t: float) -> None:
        if msg.tc1 == 0:
            link.send(mavlink.MAVLink_timesync_message(time.monotonic_ns(), msg.ts1))

    def _ftp(self, link: SitlLink, msg: Any, t: float) -> None:
        if msg.target_system not in (0, self.sysid):
            return
        payload = bytes(msg.payload)
        if len(payload) < 12:
            return
        seq, session, opcode = struct.unpack_from("<HBB", payload, 0)
        reply = bytearray(251)
        struct.pack_into(
            "<HBBBBBBI", reply, 0, (seq + 1) & 0xFFFF, session, FTP_NAK, 1, opcode, 0, 0, 0
        )
        reply[12] = FTP_ERR_UNKNOWN_COMMAND
        link.send(
            mavlink.MAVLink_file_transfer_protocol_message(
                0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)
            )
        )

    def _counter_messages(self, t: float) -> list[Any]:
        tot = self.link_totals()
        ms = self._boot_ms(t)
        values = (
            ("rx", tot.rx_packets),
            ("rejected", tot.rx_rejected + sum(self.counters.rejected.values())),
            ("malformed", tot.rx_malformed),
            ("lost", tot.rx_lost),
            ("setpoints", self.counters.setpoints),
            ("failsafes", self.counters.failsafes),
        )
        out: list[Any] = [
            mavlink.MAVLink_named_value_int_message(ms, n.encode(), v) for n, v in values
        ]
        out.append(
            mavlink.MAVLink_statustext_message(
                mavlink.MAV_SEVERITY_INFO, self.summary()[:50].encode()
            )
        )
        return out

    _handlers: ClassVar[dict[int, Callable[[SitlVehicle, SitlLink, Any, float], None]]] = {
        mavlink.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE: _rc_override,
        mavlink.MAVLINK_MSG_ID_MANUAL_CONTROL: _manual_control,
        mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _actuator_control,
        mavlink.MAVLINK_MSG_ID_COMMAND_LONG: _command,
        mavlink.MAVLINK_MSG_ID_COMMAND_INT: _command,
        mavlink.MAVLINK_MSG_ID_SET_MODE: _set_mode_msg,
        mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: _request_data_stream,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _param_request_list,
        mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _param_request_read,
        mavlink.MAVLINK_MSG_ID_PARAM_SET: _param_set,
        mavlink.MAVLINK_MSG_ID_TIMESYNC: _timesync,
        mavlink.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: _ftp,
    }

    # ------------------------------------------------------------------ reporting
    def link_totals(self) -> LinkCounters:
        tot = LinkCounters()
        for link in self.links:
            c = link.codec.counters
            tot.rx_packets += c.rx_packets
            tot.rx_malformed += c.rx_malformed
            tot.rx_lost += c.rx_lost
            tot.tx_packets += c.tx_packets
            tot.tx_dropped += c.tx_dropped
        return tot

    def summary(self) -> str:
        tot = self.link_totals()
        rej = sum(self.counters.rejected.values())
        return (
            f"rx={tot.rx_packets} rej={rej} bad={tot.rx_malformed} lost={tot.rx_lost} "
            f"sp={self.counters.setpoints} fs={self.counters.failsafes}"
        )

    def log_line(self, t: float) -> str:
        tau = self.tau()
        reasons = ", ".join(f"{k}: {v}" for k, v in sorted(self.counters.rejected.items()))
        state = "ARMED" if self.armed else "disarmed"
        fs = f" FAILSAFE({self.failsafe_reason})" if self.in_failsafe else ""
        return (
            f"sitl t={t:8.2f} s {state} {MODE_NAMES.get(self.mode, self.mode)}{fs} "
            f"pos=({self.plant.x:.2f}, {self.plant.y:.2f}) m "
            f"tau=({tau[0]:.2f}, {tau[1]:.2f}, {tau[2]:.2f}) {self.summary()}"
            + (f" rejected[{reasons}]" if reasons else "")
            + (f" routing[{routed}]" if (routed := self.router.counters.summary()) else "")
        )
