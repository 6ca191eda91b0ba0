"""Service configuration: ``asvpilot --config service.yaml`` (strict, like scenario files)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from asvpilot.allocation import AllocationConfig, Cybership2ThrustersConfig, FrameConfig
from asvpilot.config import Ctx, load_dataclass, load_yaml_file, param
from asvpilot.control.factory import ControllerConfig, NNConfig
from asvpilot.control.underactuated_factory import controller_axes
from asvpilot.estimation import EstimatorConfig, SensorsConfig
from asvpilot.hulls import FULL, UNDERACTUATED, axes_text, check_axes, parse_axes
from asvpilot.link.setpoint import ActuatorSlots, RcChannels
from asvpilot.link.url import LinkUrlError, parse_link_url
from asvpilot.refmodel import ReferenceConfig
from asvpilot.trajectory import CircleConfig, TrajectoryConfig

__all__ = ["ServiceConfig", "load_service_config"]


def _url(value: Any, ctx: Ctx) -> str:
    if not isinstance(value, str):
        ctx.fail("a connection string such as udp:127.0.0.1:14550", value)
    try:
        parse_link_url(value)
    except LinkUrlError as exc:
        ctx.fail(f"a valid connection string ({exc})")
    return value


def _default_controller() -> NNConfig:
    return NNConfig(type="nn")


def _default_trajectory() -> CircleConfig:
    return CircleConfig(type="circle", radius=10.0, omega=0.05)


@dataclass(frozen=True, kw_only=True)
class LinkConfig:
    """The MAVLink connection to the autopilot."""

    connect: str = param(
        "udp:127.0.0.1:14550",
        parse=_url,
        type_doc="connection string",
        doc="udp:/udpin: (listen), udpout:, tcp:, tcpin:, or /dev/ttyX:BAUD",
    )
    sysid: int = param(
        255, ge=1, le=255, doc="our sysid; ArduPilot takes RC overrides only from SYSID_MYGCS (255)"
    )
    compid: int = param(191, ge=0, le=255, doc="our compid (191 = MAV_COMP_ID_ONBOARD_COMPUTER)")
    vehicle_sysid: int = param(1, ge=1, le=255, doc="accept state only from this sysid")
    vehicle_compid: int = param(1, ge=0, le=255, doc="... and this compid")
    signing_key_file: str | None = param(None, doc="MAVLink 2 signing key (32 bytes or 64 hex)")
    heartbeat_hz: float = param(1.0, gt=0.0, le=10.0, unit="Hz", doc="our HEARTBEAT rate")
    stream_hz: float = param(
        50.0, gt=0.0, le=1000.0, unit="Hz", doc="rate requested for LOCAL_POSITION_NED and ATTITUDE"
    )
    min_stream_hz: float = param(
        10.0,
        gt=0.0,
        le=1000.0,
        unit="Hz",
        doc="below this negotiated LOCAL_POSITION_NED / ATTITUDE rate the service says so and "
        "does not track (an autopilot may refuse stream_hz: it steps down to what is accepted)",
    )
    feedback_hz: float = param(
        5.0,
        ge=0.0,
        le=50.0,
        unit="Hz",
        doc="rate requested for RC_CHANNELS (what the vehicle applies; 0 = do not check)",
    )


@dataclass(frozen=True, kw_only=True)
class ControlConfig:
    """What runs and how often."""

    rate_hz: float = param(50.0, gt=0.0, le=1000.0, unit="Hz", doc="control rate (fixed mode)")
    schedule: Literal["fixed", "on_state"] = param(
        "fixed", doc="fixed: deadline scheduler; on_state: one step per new state (lockstep SITL)"
    )
    controller: ControllerConfig = param(
        default_factory=_default_controller, doc="controller (as in a scenario's controllers list)"
    )
    axes: tuple[str, ...] | None = param(
        None,
        parse=parse_axes,
        type_doc="list of surge, sway, yaw, or null",
        doc="the axes the vessel's actuators have ([surge, yaw]: skid steering, motorboat); "
        "null: surge, sway, yaw. The controller must need exactly these",
    )
    trajectory: TrajectoryConfig = param(
        default_factory=_default_trajectory, doc="reference trajectory (as in a scenario)"
    )
    trajectory_start: Literal["absolute", "relative"] = param(
        "absolute",
        doc="absolute: NED coordinates as given; relative: shifted and rotated so that its "
        "start is the vehicle's pose when tracking starts",
    )
    restart_on_resume: bool = param(
        True, doc="after a failsafe, restart the trajectory (true) or continue its clock"
    )
    max_gap_periods: float = param(
        5.0,
        gt=1.0,
        le=1000.0,
        doc="a controller dt longer than this many periods is a stale state: no step (and no "
        "learning) over the gap, neutral for that tick",
    )
    phase_lock: bool = param(
        True,
        doc="fixed schedule: align the ticks just after the vehicle's pose arrivals (when "
        "stream_hz equals rate_hz)",
    )
    phase_margin_ms: float = param(
        0.5, ge=0.0, le=20.0, unit="ms", doc="tick this long after the expected pose arrival"
    )
    sensors: SensorsConfig | None = param(
        None,
        doc="what the vehicle's LOCAL_POSITION_NED / ATTITUDE are like (a scenario's sensors "
        "keys; seed and jumps unused): the estimator's noise levels and its auto rule "
        "(null: exact measurements)",
    )
    estimator: EstimatorConfig = param(
        default_factory=EstimatorConfig,
        doc="state estimator between the MAVLink state and the controller (as a scenario's; "
        "auto: on when sensors are noisy, biased, late, lossy or slower than rate_hz)",
    )
    reference: ReferenceConfig = param(
        default_factory=ReferenceConfig,
        doc="the reference the controller tracks (as a scenario's; auto checks the first "
        "duration, 600 s when null, of the trajectory against encoder.force_max)",
    )

    def __post_init__(self) -> None:
        c = self.controller
        check_axes(self.axes or FULL, controller_axes(c), f"'{c.name}' (type {c.type})")


@dataclass(frozen=True, kw_only=True)
class EncoderConfig:
    """How tau is put into MAVLink."""

    type: Literal["rc_override", "manual_control", "actuator_control"] = param(
        "rc_override",
        doc="output message (docs/service.md, Output encoders); rc_override needs MANUAL mode",
    )
    force_max: tuple[float, float, float] = param(
        (8.0, 4.0, 2.5), unit="N, N, N m", doc="force at normalised command 1 per axis"
    )
    rc_channels: RcChannels = param(default_factory=RcChannels, doc="RC channel per axis")
    actuator_slots: ActuatorSlots = param(
        default_factory=ActuatorSlots, doc="SET_ACTUATOR_CONTROL_TARGET slot per axis"
    )
    allocation: AllocationConfig | None = param(
        None,
        doc="omni boat mixer + thrust curve model (asvpilot-calibrate writes it); "
        "null = linear (tau / force_max)",
    )
    thrusters: Cybership2ThrustersConfig | None = param(
        None,
        doc="actuator_control only: allocate tau to Cybership II's thrusters, "
        "controls[0..4] = (n1, n2, n3, delta1, delta2) / limits; null = per-axis slots",
    )

    frame: FrameConfig | None = param(
        None,
        doc="an ArduPilot boat without lateral thrust (skid steering or motorboat): tau -> "
        "throttle and steering through the inverse of its MANUAL mixing "
        "(docs/underactuated.md); needs control.axes [surge, yaw]; force_max then unused",
    )

    def __post_init__(self) -> None:
        if not all(f > 0 for f in self.force_max):
            raise ValueError("encoder.force_max must be > 0 per axis")
        if self.frame is not None and self.type == "manual_control":
            raise ValueError(
                "encoder.frame needs encoder.type rc_override or actuator_control "
                "(ArduPilot reads MANUAL_CONTROL's z as throttle, not x)"
            )
        if self.frame is not None and (self.allocation is not None or self.thrusters is not None):
            raise ValueError("encoder.frame excludes encoder.allocation and encoder.thrusters")
        if self.thrusters is not None and self.type != "actuator_control":
            raise ValueError("encoder.thrusters needs encoder.type actuator_control")
        if self.thrusters is not None and self.allocation is not None:
            raise ValueError("encoder.allocation and encoder.thrusters exclude each other")


@dataclass(frozen=True, kw_only=True)
class SafetyConfig:
    """Failsafe triggers and start-up behaviour."""

    stale_timeout_s: float = param(
        0.5, gt=0.0, le=30.0, unit="s", doc="pose older than this -> failsafe"
    )
    heartbeat_timeout_s: float = param(
        3.0, gt=0.0, le=60.0, unit="s", doc="no vehicle HEARTBEAT for this long -> failsafe"
    )
    vehicle_timeout_s: float = param(
        30.0, gt=0.0, unit="s", doc="exit with an error if no vehicle is seen this long"
    )
    arm: bool = param(
        False,
        doc="arm the vehicle when ready, once per run: retried with backoff while the "
        "autopilot refuses, for at most arm_timeout_s (otherwise wait for the operator)",
    )
    arm_timeout_s: float = param(
        60.0, gt=0.0, le=600.0, unit="s", doc="give up arming after refusals for this long"
    )
    set_manual: bool = param(False, doc="put the vehicle in MANUAL when ready")
    max_speed: float = param(20.0, gt=0.0, unit="m/s", doc="state beyond this is rejected")
    max_yaw_rate: float = param(10.0, gt=0.0, unit="rad/s", doc="state beyond this is rejected")
    max_position: float = param(1e5, gt=0.0, unit="m", doc="|x|, |y| beyond this is rejected")
    disarm_on_exit: bool = param(
        False, doc="on exit send neutral, then DISARM (otherwise the vehicle stays armed)"
    )
    conflict_hold_s: float = param(
        2.0, gt=0.0, le=60.0, unit="s", doc="failsafe this long after conflicting pose sources"
    )
    fault_hold_s: float = param(
        2.0,
        gt=0.0,
        le=60.0,
        unit="s",
        doc="failsafe this long after a controller/encoder fault or ignored setpoints",
    )
    ignored_timeout_s: float = param(
        1.0,
        gt=0.0,
        le=30.0,
        unit="s",
        doc="RC_CHANNELS disagreeing with the sent overrides this long -> failsafe",
    )


@dataclass(frozen=True, kw_only=True)
class LogConfig:
    """What is kept."""

    run_dir: str | None = param(
        "runs/service", doc="folder for CSV, .tlog, metrics.json; null = none"
    )
    tlog: bool = param(
        True, doc="record accepted and sent MAVLink traffic to a .tlog (mavlogdump.py reads it)"
    )
    status_interval_s: float = param(
        5.0, gt=0.0, unit="s", doc="period of the plain log line (no terminal)"
    )
    ss_start_s: float | None = param(
        None,
        ge=0.0,
        unit="s",
        doc="steady-state window start (trajectory time); null: from the first error norm "
        "<= converged_m",
    )
    converged_m: float = param(
        0.1, gt=0.0, unit="m", doc="error norm (41) that counts as converged"
    )
    telemetry_hz: float = param(
        2.0,
        ge=0.0,
        le=10.0,
        unit="Hz",
        doc="NAMED_VALUE_FLOAT trk_err and W_norm to the GCS (0 = off)",
    )


@dataclass(frozen=True, kw_only=True)
class ServiceConfig:
    """The whole service configuration file."""

    link: LinkConfig = param(default_factory=LinkConfig, doc="MAVLink connection")
    control: ControlConfig = param(default_factory=ControlConfig, doc="controller and schedule")
    encoder: EncoderConfig = param(default_factory=EncoderConfig, doc="output message")
    safety: SafetyConfig = param(default_factory=SafetyConfig, doc="failsafes")
    log: LogConfig = param(default_factory=LogConfig, doc="run directory")
    duration: float | None = param(
        None, gt=0.0, unit="s", doc="stop after this long tracking (null: run until signalled)"
    )

    def __post_init__(self) -> None:
        _check_frame(self)


def _check_frame(cfg: ServiceConfig) -> None:
    """encoder.frame is a vessel with surge and yaw only: control.axes must say so."""
    frame = cfg.encoder.frame
    axes = cfg.control.axes or FULL
    if frame is not None and tuple(axes) != UNDERACTUATED:
        raise ValueError(
            f"control.axes ({axes_text(axes)}) for the vessel of encoder.frame "
            f"({frame.type}: {axes_text(UNDERACTUATED)}); set control.axes: [surge, yaw]"
        )


def load_service_config(path: str | Path | None) -> ServiceConfig:
    """Load and validate a service YAML file (None: all defaults)."""
    if path is None:
        return ServiceConfig()
    return load_dataclass(ServiceConfig, load_yaml_file(path), source=str(path))
