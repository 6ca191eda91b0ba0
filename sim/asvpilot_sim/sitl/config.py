"""Configuration of the SITL vehicle: the ``sitl:`` section of a scenario or plant file.

The files themselves are read by :mod:`asvpilot_sim.sitl.plantfile` (this module does not
know scenarios, so that the scenario schema can include this section without a cycle).
"""

from __future__ import annotations

from dataclasses import dataclass

from asvpilot.config import param
from asvpilot.link.setpoint import ActuatorSlots, RcChannels

__all__ = ["Origin", "SitlConfig", "StreamRates"]


@dataclass(frozen=True, kw_only=True)
class StreamRates:
    """Default message rates [Hz] (0 = off); SET_MESSAGE_INTERVAL changes them per link.

    ArduPilot's defaults: its streams run at ~1 Hz until a ground station or the companion
    asks for more (measured on Rover SITL, docs/sitl.md)."""

    local_position_ned: float = param(1.0, ge=0.0, le=1000.0, doc="LOCAL_POSITION_NED", unit="Hz")
    attitude: float = param(1.0, ge=0.0, le=1000.0, doc="ATTITUDE", unit="Hz")
    sys_status: float = param(1.0, ge=0.0, le=100.0, doc="SYS_STATUS", unit="Hz")
    system_time: float = param(1.0, ge=0.0, le=100.0, doc="SYSTEM_TIME", unit="Hz")
    global_position_int: float = param(1.0, ge=0.0, le=100.0, doc="GLOBAL_POSITION_INT", unit="Hz")
    home_position: float = param(0.5, ge=0.0, le=10.0, doc="HOME_POSITION", unit="Hz")
    rc_channels: float = param(
        1.0, ge=0.0, le=100.0, doc="RC_CHANNELS (the overrides in use)", unit="Hz"
    )
    servo_output_raw: float = param(
        1.0, ge=0.0, le=100.0, doc="SERVO_OUTPUT_RAW (the outputs applied)", unit="Hz"
    )


@dataclass(frozen=True, kw_only=True)
class Origin:
    """Geodetic origin of the local NED frame (EKF origin and home)."""

    lat_deg: float = param(63.4305, ge=-90.0, le=90.0, doc="latitude", unit="deg")
    lon_deg: float = param(10.3951, ge=-180.0, le=180.0, doc="longitude", unit="deg")
    alt_m: float = param(0.0, doc="altitude (AMSL)", unit="m")


@dataclass(frozen=True, kw_only=True)
class SitlConfig:
    """How the simulated vehicle behaves on MAVLink."""

    sysid: int = param(1, ge=1, le=255, doc="our MAVLink system id (compid is 1)")
    gcs_sysid: int = param(
        255,
        ge=1,
        le=255,
        doc="only this sysid may send setpoints (param MAV_GCS_SYSID, older name SYSID_MYGCS)",
    )
    sched_loop_rate_hz: int = param(
        50,
        ge=50,
        le=400,
        unit="Hz",
        doc="main loop rate (param SCHED_LOOP_RATE): streams above 0.8 x it are refused",
    )
    prearm_s: float = param(
        15.0,
        ge=0.0,
        le=600.0,
        unit="s",
        doc="after boot, ARM is refused this long (PreArm STATUSTEXT; param ASV_PREARM_S)",
    )
    ekf_origin_s: float = param(
        11.0,
        ge=0.0,
        le=600.0,
        unit="s",
        doc="LOCAL_POSITION_NED starts this long after boot (param ASV_EKF_ORIGIN_S)",
    )
    streams: StreamRates = param(default_factory=StreamRates, doc="default stream rates")
    origin: Origin = param(default_factory=Origin, doc="NED origin for GLOBAL_POSITION_INT")
    override_timeout_s: float = param(
        1.0,
        gt=0.0,
        le=120.0,
        unit="s",
        doc="no setpoint for this long -> zero force (param RC_OVERRIDE_TIME; ArduPilot: 3 s)",
    )
    force_max: tuple[float, float, float] | None = param(
        None,
        unit="N, N, N m",
        doc="force at normalised command 1 (ASV_FMAX_X/Y/N); null = actuator_limits.tau_max",
    )
    rc_channels: RcChannels = param(default_factory=RcChannels, doc="RC channel per axis")
    actuator_slots: ActuatorSlots = param(
        default_factory=ActuatorSlots, doc="SET_ACTUATOR_CONTROL_TARGET slot per axis"
    )
    failsafe_hold: bool = param(False, doc="on setpoint timeout also switch to HOLD (FS_ACTION)")
    gcs_failsafe: bool = param(False, doc="failsafe when the GCS heartbeat is lost (FS_GCS_ENABLE)")
    gcs_timeout_s: float = param(
        5.0, gt=0.0, unit="s", doc="GCS heartbeat timeout (FS_GCS_TIMEOUT)"
    )
    signing_key_file: str | None = param(None, doc="MAVLink 2 signing key (32 bytes or 64 hex)")
    allow_unsigned: bool = param(
        False, doc="with signing on, still accept unsigned packets (bench)"
    )
    lockstep_timeout_s: float = param(
        1.0, gt=0.0, unit="s", doc="lockstep: advance anyway after waiting this long"
    )
    log_interval_s: float = param(5.0, gt=0.0, unit="s", doc="period of the counters log line")

    def __post_init__(self) -> None:
        if self.force_max is not None and not all(f > 0 for f in self.force_max):
            raise ValueError("force_max must be > 0 per axis")
