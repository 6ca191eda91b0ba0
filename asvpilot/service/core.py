"""The service's synchronous bridge core: messages in, messages out, time as an argument.

:class:`BridgeCore` owns everything the service decides: the vehicle state, stream
negotiation, command retries, the tracking clock, the controller, the encoder and the safety
state machine (whose policy is the pure :func:`asvpilot.service.safety.decide`). It never
reads a clock, sleeps or does I/O; the async shell (:mod:`asvpilot.service.runner`) calls

- :meth:`BridgeCore.on_message` ``(msg, now)`` for every accepted message from the vehicle,
- :meth:`BridgeCore.tick` ``(now)`` at the control rate (fixed schedule) or at 20 Hz
  (on_state schedule: the step happens in ``on_message`` when a new pose pair is complete),
- :meth:`BridgeCore.finish` ``(now, reason)`` once at exit,

and sends the messages each returns. Virtual-time tests drive it the same way.

One guard wraps every entry point: an exception anywhere in the step (controller, encoder,
trajectory, stream requests) or a non-finite command forces FAILSAFE with a neutral setpoint
and a logged reason; the fault is held for ``safety.fault_hold_s``, and tracking then resumes
with a reset controller.
"""

from __future__ import annotations

import contextlib
import math
from collections import deque
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.allocation import DeliveredLimits
from asvpilot.control.base import Controller, Limits, Saturation
from asvpilot.control.factory import build_controller
from asvpilot.frames import wrap_pi
from asvpilot.link.modes import MANUAL
from asvpilot.link.setpoint import pwm_from_norm
from asvpilot.runlog import RunningMetrics, run_row
from asvpilot.service.config import ServiceConfig
from asvpilot.service.encoder import Encoder
from asvpilot.service.safety import PolicyInputs, SafetyMachine, ServiceState, decide
from asvpilot.service.scheduler import LatencyStats
from asvpilot.service.vehicle_state import VehicleState
from asvpilot.trajectory import Trajectory, Transformed, build_trajectory

__all__ = ["EXIT_NO_VEHICLE", "BridgeCore", "PhaseEstimator", "RateMeter"]

EXIT_NO_VEHICLE = 3
MODE_MANUAL = MANUAL  # asvpilot/link/modes.py
Vec3 = tuple[float, float, float]

RATED_TYPES = ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT", "RC_CHANNELS")
"""Message types whose rates are measured (a bounded set)."""

NOT_A_VEHICLE = {
    mavlink.MAV_TYPE_GCS,
    mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
    mavlink.MAV_TYPE_GIMBAL,
    mavlink.MAV_TYPE_ADSB,
    mavlink.MAV_TYPE_CAMERA,
}
OUR_COMMANDS = {
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "SET_MESSAGE_INTERVAL",
    mavlink.MAV_CMD_DO_SET_MODE: "DO_SET_MODE",
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",
}
ACK_WINDOW_S = 5.0
REBOOT_GRACE_S = 10.0
STATUSTEXT_LEN = 50


class RateMeter:
    """Messages per second of each type in :data:`RATED_TYPES` over the last ``window`` s."""

    def __init__(self, window: float = 2.0) -> None:
        self.window = window
        self.times: dict[str, deque[float]] = {m: deque() for m in RATED_TYPES}
        self.last_seen: dict[str, float] = {}

    def hit(self, mtype: str, now: float) -> None:
        q = self.times.get(mtype)
        if q is None:
            return
        q.append(now)
        self.last_seen[mtype] = now
        while q and q[0] < now - self.window:
            q.popleft()

    def rate(self, mtype: str, now: float) -> float:
        q = self.times.get(mtype)
        if not q:
            return 0.0
        while q and q[0] < now - self.window:
            q.popleft()
        return len(q) / self.window


class PhaseEstimator:
    """Where in the control period new pose pairs arrive.

    Keeps the last ``size`` arrival times; :meth:`target` is the tick phase (relative to an
    anchor deadline) that lies ``margin`` after the 90th percentile of the arrival phases, so
    that a tick nearly always finds a pose that has just arrived.
    """

    def __init__(self, size: int = 50) -> None:
        self.arrivals: deque[float] = deque(maxlen=size)

    def add(self, t: float) -> None:
        self.arrivals.append(t)

    def target(self, anchor: float, period: float, margin: float) -> float | None:
        """Tick phase in [0, period) after ``anchor``; None until enough arrivals."""
        if len(self.arrivals) < 10:
            return None
        ref = (self.arrivals[-1] - anchor) % period
        d = sorted(((t - anchor - ref + period / 2) % period) - period / 2 for t in self.arrivals)
        p90 = d[min(len(d) - 1, int(0.9 * len(d)))]
        return (ref + p90 + margin) % period


def _finite(v: Any) -> bool:
    return all(math.isfinite(float(x)) for x in v)


class BridgeCore:
    """The synchronous bridge between one vehicle and the tracking controller.

    Parameters
    ----------
    cfg : ServiceConfig
        Everything configurable (honoured on every entry to TRACKING).
    log : callable
        Where human-readable events go (the shell makes it best-effort).
    started : float
        The time [s] of the start (vehicle timeout and telemetry stamps count from it).
    link_name : str
        Shown in the WAITING hint.
    clock_us : callable or None
        Microsecond clock for SET_ACTUATOR_CONTROL_TARGET stamps (virtual in tests).
    on_row : callable or None
        Receives each CSV row (:data:`asvpilot.runlog.SEGMENT_COLUMNS`).
    """

    def __init__(
        self,
        cfg: ServiceConfig,
        *,
        log: Callable[[str], None] = print,
        started: float = 0.0,
        link_name: str = "",
        clock_us: Callable[[], int] | None = None,
        on_row: Callable[[tuple[float, ...]], None] | None = None,
        on_reboot: Callable[[], None] | None = None,
    ) -> None:
        self.cfg = cfg
        self.log = log
        self.started = started
        self.link_name = link_name or cfg.link.connect
        self.on_row = on_row
        self.on_reboot = on_reboot
        s = cfg.safety
        self.state = VehicleState(
            max_speed=s.max_speed,
            max_yaw_rate=s.max_yaw_rate,
            max_position=s.max_position,
            stale_s=s.stale_timeout_s,
        )
        self.safety = SafetyMachine(log=self._on_transition)
        enc = cfg.encoder
        fmax = enc.force_max
        box = Saturation(tau_min=(-fmax[0], -fmax[1], -fmax[2]), tau_max=fmax)
        self.encoder = Encoder(
            enc,
            target_sysid=cfg.link.vehicle_sysid,
            target_compid=cfg.link.vehicle_compid,
            clock_us=clock_us,
        )
        # with an allocation model the controller clips through the encoder's own allocator:
        # anti-windup sees what the actuators deliver, not only the box (docs/actuators.md)
        self.delivered_limits: DeliveredLimits | None = None
        if self.encoder.allocator is not None or self.encoder.thrusters is not None:
            self.delivered_limits = DeliveredLimits(
                box, channels=self.encoder.allocator, thrusters=self.encoder.thrusters
            )
        self.saturation: Limits = self.delivered_limits or box
        self.controller: Controller = build_controller(cfg.control.controller, self.saturation)
        self.learning = bool(getattr(cfg.control.controller, "learning", True))
        self.base_trajectory: Trajectory = build_trajectory(cfg.control.trajectory)
        self.trajectory: Trajectory = self.base_trajectory
        self._neutral_fallback = self.encoder.neutral()
        self.period = 1.0 / cfg.control.rate_hz
        self.rates = RateMeter()
        self.rejected: dict[str, int] = {}
        self.out: list[Any] = []
        # vehicle status
        self.vehicle_hb: float | None = None
        self.armed = False
        self.mode: int | None = None
        self.disarm_latch = ""
        """'' / 'latched' (operator disarm: never re-arm) / 'provisional' (seen after a gap)."""
        self.reboot_t = -math.inf
        self.vehicle_restarted = False
        self.we_disarmed = False
        self.conflict_t = -math.inf
        self.conflict_why = ""
        self.fault = ""
        self.fault_until = -math.inf
        self.reset_controller = False
        # commands and streams
        self.pending_cmds: dict[int, float] = {}
        self.stream_ok: set[int] = set()
        self.feedback_requests = 0
        self.next_stream_request = 0.0
        self.next_mode_cmd = 0.0
        self.next_arm_cmd = 0.0
        self.next_heartbeat = started
        self.next_telemetry = started
        # feedback (RC_CHANNELS)
        self.sent_pwm: deque[tuple[float, tuple[int, int, int]]] = deque(maxlen=64)
        self.mismatch_since: float | None = None
        # tracking
        self.segment = 0
        self.segment_metrics: RunningMetrics | None = None
        self.segments: deque[dict[str, Any]] = deque(maxlen=100)
        self.track_t0 = 0.0
        self.track_ms0 = 0
        self.tracking_time = 0.0
        self.last_step_t: float | None = None
        self.last_step_ms: int | None = None
        self.used_version = -1
        self.steps = 0
        self.gaps = 0
        self.faults = 0
        self.last_report: Any = None
        self.last_ref: Any = None
        self.last_tau_norm: Vec3 = (0.0, 0.0, 0.0)
        self.pose_age = LatencyStats()
        self.phase = PhaseEstimator()
        self.stop_requested = False
        self.exit_code = 0
        self.stop_reason = ""

    # ------------------------------------------------------------------ helpers
    def _reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def _log(self, text: str) -> None:
        with contextlib.suppress(Exception):  # logging is best-effort
            self.log(text)

    def _on_transition(self, text: str) -> None:
        self._log(text)
        new = self.safety.state
        sev = (
            mavlink.MAV_SEVERITY_WARNING
            if new is ServiceState.FAILSAFE
            else mavlink.MAV_SEVERITY_INFO
        )
        body = f"asvpilot {new.value}: {self.safety.reason}"
        self.out.append(
            mavlink.MAVLink_statustext_message(
                sev, body[:STATUSTEXT_LEN].encode("ascii", "replace")
            )
        )

    def _command(self, now: float, cmd: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.pending_cmds[cmd] = now
        link = self.cfg.link
        self.out.append(
            mavlink.MAVLink_command_long_message(
                link.vehicle_sysid, link.vehicle_compid, cmd, 0, *p
            )
        )

    def heartbeat(self) -> Any:
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
            mavlink.MAV_AUTOPILOT_INVALID,
            0,
            0,
            mavlink.MAV_STATE_ACTIVE,
            3,
        )

    def neutral(self) -> Any:
        self.last_tau_norm = (0.0, 0.0, 0.0)
        try:
            return self.encoder.neutral()
        except Exception:  # the one message that must always go out
            return self._neutral_fallback

    def _drain(self) -> list[Any]:
        out, self.out = self.out, []
        return out

    # ------------------------------------------------------------------ inputs
    def on_message(self, msg: Any, now: float) -> list[Any]:
        """One accepted message from the vehicle; the messages to send now."""
        try:
            self._dispatch(msg, now)
        except Exception as exc:  # the guard
            self._guard(now, f"message handler: {type(exc).__name__}: {exc}")
        return self._drain()

    def on_conflict(self, now: float, why: str) -> None:
        """The link saw two senders with the vehicle's ids (address change, sequence jumps)."""
        self.conflict_t = now
        self.conflict_why = f"conflicting pose sources: {why}"

    def _dispatch(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        self.rates.hit(mtype, now)
        if mtype in ("LOCAL_POSITION_NED", "ATTITUDE"):
            reboots = self.state.counters.reboots
            version = self.state.version
            ok = (
                self.state.on_local_position(msg, now)
                if mtype == "LOCAL_POSITION_NED"
                else self.state.on_attitude(msg, now)
            )
            if self.state.counters.reboots != reboots:
                self._on_vehicle_reboot(now)
            if ok and self.state.version != version:  # a new pose pair is complete
                self.phase.add(now)
                if self.cfg.control.schedule == "on_state":
                    self._step(now)
        elif mtype == "HEARTBEAT":
            self._on_heartbeat(msg, now)
        elif mtype == "COMMAND_ACK":
            self._on_ack(msg, now)
        elif mtype == "RC_CHANNELS":
            self._on_rc_channels(msg, now)

    def _on_heartbeat(self, msg: Any, now: float) -> None:
        if msg.type in NOT_A_VEHICLE or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            self._reject("heartbeat not from a vehicle")
            return
        s = self.cfg.safety
        gap = math.inf if self.vehicle_hb is None else now - self.vehicle_hb
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        if self.armed and not armed and not self.we_disarmed:
            if now - self.reboot_t < REBOOT_GRACE_S:
                pass  # it rebooted: a reboot disarms, the operator did not
            elif gap <= s.heartbeat_timeout_s and self.state.age(now) <= s.stale_timeout_s:
                self.disarm_latch = "latched"
                self._log("vehicle disarmed while the link was up: arming latched off")
            else:
                self.disarm_latch = "provisional"
        if armed:
            self.disarm_latch = ""  # armed by somebody (the operator): nothing to hold
        self.vehicle_hb = now
        self.armed = armed
        self.mode = int(msg.custom_mode)

    def _on_vehicle_reboot(self, now: float) -> None:
        """The pose clock restarted after the stream was silent (VehicleState saw it)."""
        self._log("vehicle clock restarted after silence: vehicle rebooted")
        if self.on_reboot is not None:
            self.on_reboot()
        self.reboot_t = now
        if self.disarm_latch == "provisional":
            self.disarm_latch = ""
        self.armed = False
        self.vehicle_restarted = True
        self.stream_ok.clear()
        self.feedback_requests = 0
        self.next_stream_request = 0.0
        self.last_step_ms = None

    def _on_ack(self, msg: Any, now: float) -> None:
        ours = self.cfg.link.sysid
        target = getattr(msg, "target_system", 0)
        if target not in (0, ours):
            self._reject("ack addressed to another system")
            return
        cmd = int(msg.command)
        if cmd not in self.pending_cmds:
            self._reject("ack for a command we did not send")
            return
        if msg.result != mavlink.MAV_RESULT_ACCEPTED:
            result = int(msg.result) if 0 <= int(msg.result) <= 9 else "other"
            self._reject(f"command {OUR_COMMANDS.get(cmd, 'other')} refused (result {result})")
            return
        # Our own ARM / SET_MODE accepted: take it now (the next HEARTBEAT confirms it), so
        # that a lockstep vehicle waiting for the first setpoint gets it at this very pose.
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and not self.we_disarmed:
            self.armed = True
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            self.mode = MODE_MANUAL
        if self.cfg.control.schedule == "on_state":
            self._step(now)

    def _on_rc_channels(self, msg: Any, now: float) -> None:
        if self.encoder.kind != "rc_override" or not self.safety.tracking:
            self.mismatch_since = None
            return
        ch = self.cfg.encoder.rc_channels
        got = tuple(int(getattr(msg, f"chan{c}_raw")) for c in (ch.surge, ch.sway, ch.yaw))
        recent = [p for t, p in self.sent_pwm if now - t <= 0.5]
        if not recent:
            self.mismatch_since = None
            return
        if any(all(abs(a - b) <= 2 for a, b in zip(got, p, strict=True)) for p in recent):
            self.mismatch_since = None
            return
        if self.mismatch_since is None:
            self.mismatch_since = now
        elif now - self.mismatch_since > self.cfg.safety.ignored_timeout_s:
            self._set_fault(
                now,
                f"vehicle ignores setpoints (RC_CHANNELS {got} for "
                f"{now - self.mismatch_since:.1f} s)",
            )
            self.mismatch_since = None

    # ------------------------------------------------------------------ the guard
    def _set_fault(self, now: float, why: str) -> None:
        self.fault = why
        self.fault_until = now + self.cfg.safety.fault_hold_s
        self.faults += 1
        self.reset_controller = True

    def _guard(self, now: float, why: str) -> None:
        """Something raised or went non-finite: FAILSAFE, neutral, reason logged."""
        self._set_fault(now, f"fault: {why}"[:200])
        self._log(f"error: {why}")
        with contextlib.suppress(Exception):
            self.controller.set_learning(False)
        if self.safety.state is ServiceState.TRACKING:
            self.safety.to(ServiceState.FAILSAFE, self.fault, now)
        if self.safety.state is not ServiceState.READY and self.vehicle_hb is not None:
            self.out.append(self.neutral())

    # ------------------------------------------------------------------ periodic
    def tick(self, now: float) -> list[Any]:
        """Housekeeping, the safety policy, and (fixed schedule) one control step."""
        try:
            self._housekeeping(now)
            self._step(now, from_tick=True)
            self._telemetry(now)
        except Exception as exc:  # the guard
            self._guard(now, f"{type(exc).__name__}: {exc}")
        return self._drain()

    def _housekeeping(self, now: float) -> None:
        if now >= self.next_heartbeat:
            self.next_heartbeat = now + 1.0 / self.cfg.link.heartbeat_hz
            self.out.append(self.heartbeat())
        self._request_streams(now)
        for cmd, t in list(self.pending_cmds.items()):
            if now - t > ACK_WINDOW_S:
                del self.pending_cmds[cmd]

    def _request_streams(self, now: float) -> None:
        """SET_MESSAGE_INTERVAL for the state messages (and RC_CHANNELS feedback), again
        every second until the observed rate reaches 80 % of the requested one."""
        if self.vehicle_hb is None or now < self.next_stream_request:
            return
        want = self.cfg.link.stream_hz
        wanted = [("LOCAL_POSITION_NED", 32, want), ("ATTITUDE", 30, want)]
        fb = self.cfg.link.feedback_hz
        if fb > 0 and self.encoder.kind == "rc_override" and self.feedback_requests < 5:
            wanted.append(("RC_CHANNELS", 65, fb))  # optional: asked 5 times at most
        for mtype, msgid, hz in wanted:
            rate = self.rates.rate(mtype, now)
            if rate >= 0.8 * hz:
                self.stream_ok.add(msgid)
            elif msgid not in self.stream_ok or rate < 0.5 * hz:
                self.stream_ok.discard(msgid)
                self._command(now, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz)
                if msgid == 65:
                    self.feedback_requests += 1
        self.next_stream_request = now + 1.0

    def _telemetry(self, now: float) -> None:
        hz = self.cfg.log.telemetry_hz
        if hz <= 0 or now < self.next_telemetry or not self.safety.tracking:
            return
        self.next_telemetry = now + 1.0 / hz
        rep = self.last_report
        if rep is None:
            return
        e = rep.e_eta
        ms = int((now - self.started) * 1000) % (1 << 32)
        err = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
        self.out.append(mavlink.MAVLink_named_value_float_message(ms, b"trk_err", float(err)))
        self.out.append(mavlink.MAVLink_named_value_float_message(ms, b"W_norm", rep.w_norm))

    # ------------------------------------------------------------------ safety
    def inputs(self, now: float) -> PolicyInputs:
        s = self.cfg.safety
        link = self.cfg.link
        mode_reason = ""
        if self.encoder.kind == "rc_override" and self.mode != MODE_MANUAL:
            mode_reason = f"vehicle not in MANUAL (mode {self.mode})"
        conflict = ""
        last_conflict = max(self.conflict_t, self.state.conflict_t)
        if now - last_conflict <= s.conflict_hold_s:
            conflict = (
                self.conflict_why
                if self.conflict_t >= self.state.conflict_t
                else "conflicting pose sources: vehicle clock goes back and forth"
            )
        fault = self.fault if now < self.fault_until else ""
        return PolicyInputs(
            heartbeat_age_s=None if self.vehicle_hb is None else now - self.vehicle_hb,
            heartbeat_timeout_s=s.heartbeat_timeout_s,
            pose_complete=self.state.complete,
            pose_age_s=self.state.age(now),
            stale_timeout_s=s.stale_timeout_s,
            armed=self.armed,
            mode_reason=mode_reason,
            conflict=conflict,
            fault=fault,
            disarm_latched=bool(self.disarm_latch),
            link_hint=(
                f"no HEARTBEAT from sysid {link.vehicle_sysid} on {self.link_name} - is the "
                "vehicle or `asvpilot-sim sitl` running?"
            ),
        )

    def _update_safety(self, now: float) -> None:
        sm = self.safety
        st = sm.state
        if st is ServiceState.STOPPED:
            return
        new, why = decide(st, self.inputs(now))
        if st is ServiceState.WAITING_FOR_VEHICLE and new is st:
            to = self.cfg.safety.vehicle_timeout_s
            if self.vehicle_hb is None and now - self.started > to:
                self._log(
                    f"error: no vehicle after {to:g} s: no HEARTBEAT from sysid "
                    f"{self.cfg.link.vehicle_sysid} on {self.link_name} - is the vehicle or "
                    "`asvpilot-sim sitl` running?"
                )
                self.exit_code = EXIT_NO_VEHICLE
                self.stop_requested = True
                return
        if new is ServiceState.TRACKING and st is not ServiceState.TRACKING:
            fresh = st is ServiceState.READY or self.cfg.control.restart_on_resume
            reason = why if st is ServiceState.READY else f"cause cleared ({sm.reason})"
            self._start_tracking(now, reason, fresh=fresh)
            return
        if new is not st:
            sm.to(new, why, now)
            if new is ServiceState.FAILSAFE:
                self.controller.set_learning(False)
                self.mismatch_since = None
        elif why and why != sm.reason and st is not ServiceState.TRACKING:
            # READY / WAITING / FAILSAFE: say what it waits for now, once per change
            sm.reason = why
            self._log(f"{st.value}: {why}")
        if sm.state is ServiceState.READY or (
            sm.state is ServiceState.FAILSAFE
            and self.vehicle_restarted
            and self.vehicle_hb is not None
            and now - self.vehicle_hb <= self.cfg.safety.heartbeat_timeout_s
        ):
            # After a reboot the vehicle comes back disarmed in its default mode: redo what
            # the configuration asks at start (never after an operator's disarm: the latch).
            self._startup_commands(now)

    def _startup_commands(self, now: float) -> None:
        s = self.cfg.safety
        if s.set_manual and self.mode != MODE_MANUAL and now >= self.next_mode_cmd:
            self.next_mode_cmd = now + 1.0
            self._command(
                now,
                mavlink.MAV_CMD_DO_SET_MODE,
                mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                MODE_MANUAL,
            )
        if s.arm and not self.armed and not self.disarm_latch and now >= self.next_arm_cmd:
            self.next_arm_cmd = now + 1.0
            self._command(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def _start_tracking(self, now: float, reason: str, *, fresh: bool) -> None:
        if self.reset_controller:
            self.controller.reset()
            self.reset_controller = False
            fresh = True
        if fresh:
            self.track_t0 = now
            self.track_ms0 = self.state.time_ms
            if self.cfg.control.trajectory_start == "relative":
                (x, y, psi), _ = self.state.eta_nu()
                ref0 = self.base_trajectory.reference(0.0)
                dpsi = wrap_pi(psi - ref0.psi_d)
                c, s = math.cos(dpsi), math.sin(dpsi)
                rx, ry = c * ref0.x_d - s * ref0.y_d, s * ref0.x_d + c * ref0.y_d
                self.trajectory = Transformed(self.base_trajectory, x - rx, y - ry, dpsi)
            else:
                self.trajectory = self.base_trajectory
        self.last_step_t = None
        self.last_step_ms = None
        self.vehicle_restarted = False
        self.controller.set_learning(self.learning)  # the configuration, every time
        self._close_segment()
        self.segment += 1
        self.segment_metrics = RunningMetrics(
            self.period, converged_m=self.cfg.log.converged_m, ss_start_s=self.cfg.log.ss_start_s
        )
        self.safety.to(ServiceState.TRACKING, reason, now)

    def _close_segment(self) -> None:
        m = self.segment_metrics
        if m is not None and m.rows:
            self.segments.append({"segment": self.segment, **m.result()})
        self.segment_metrics = None

    # ------------------------------------------------------------------ control step
    def _step(self, now: float, *, from_tick: bool = False) -> None:
        self._update_safety(now)
        st = self.safety.state
        if st is ServiceState.TRACKING:
            # on_state: a tick steps only on a complete pair nobody has used yet (the one
            # that was there when tracking started); the rest step as they arrive
            if self.cfg.control.schedule == "fixed" or not (from_tick and self.state.half_pair):
                self._control(now)
        elif st is ServiceState.FAILSAFE:
            self.out.append(self.neutral())
            self.used_version = self.state.version

    def _control(self, now: float) -> None:
        on_state = self.cfg.control.schedule == "on_state"
        if on_state and self.state.version == self.used_version:
            return
        self.used_version = self.state.version
        eta, nu = self.state.eta_nu()
        nominal = self.period
        gap_max = self.cfg.control.max_gap_periods * nominal
        if on_state:
            ms = self.state.time_ms
            dt = nominal if self.last_step_ms is None else (ms - self.last_step_ms) / 1000.0
            if dt > gap_max:
                # the trajectory clock does not run over the gap either
                self.track_ms0 += round((dt - nominal) * 1000.0)
            self.last_step_ms = ms
            t_ref = (ms - self.track_ms0) / 1000.0
        else:
            dt = nominal if self.last_step_t is None else now - self.last_step_t
            self.last_step_t = now
            t_ref = now - self.track_t0
        if dt > gap_max:
            self.gaps += 1
            self._log(f"controller gap {dt:.3f} s > {gap_max:.3f} s: stale state, no step over it")
            self.out.append(self.neutral())
            return
        ref = self.trajectory.reference(t_ref)
        rep = self.controller.step(eta, nu, ref, dt)
        if not (_finite(rep.tau) and _finite(rep.tau_cmd) and math.isfinite(rep.w_norm)):
            self._guard(now, "non-finite controller output")
            return
        u, applied = self.encoder.command(rep.tau, nu, rep.actuation)  # the step's allocation
        msg = self.encoder.encode_normalised(u)
        self.out.append(msg)
        if self.encoder.kind == "rc_override":
            self.sent_pwm.append(
                (now, (pwm_from_norm(u[0]), pwm_from_norm(u[1]), pwm_from_norm(u[2])))
            )
        self.pose_age.record(now - max(self.state.lp_rx, self.state.att_rx))
        self.last_tau_norm = u
        self.last_report = rep
        self.last_ref = ref
        self.steps += 1
        self.tracking_time = t_ref
        row = (*run_row(t_ref, eta, nu, ref, rep.tau_cmd, applied, rep.w_norm), self.segment)
        if self.segment_metrics is not None:
            self.segment_metrics.add(row)
        if self.on_row is not None:
            self.on_row(row)
        d = self.cfg.duration
        if d is not None and t_ref >= d - 1e-9:
            self._log(f"duration {d:g} s of tracking reached")
            self.stop_requested = True

    # ------------------------------------------------------------------ exit
    def finish(self, now: float, reason: str) -> list[Any]:
        """STOPPED; the messages to send at exit: neutral (if a vehicle was seen), then
        DISARM when ``safety.disarm_on_exit``."""
        if self.safety.state is not ServiceState.STOPPED:
            self.safety.to(ServiceState.STOPPED, reason, now)
        self._close_segment()
        out = self._drain()
        if self.vehicle_hb is not None:
            out.append(self.neutral())
            if self.cfg.safety.disarm_on_exit:
                self.we_disarmed = True
                self.out = []
                self._command(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
                out += self._drain()
        return out

    # ------------------------------------------------------------------ reporting
    def metrics(self) -> dict[str, Any]:
        """Per-segment metrics and, at the top level, the last segment's (offline keys)."""
        segs = list(self.segments)
        m = self.segment_metrics
        if m is not None and m.rows:
            segs.append({"segment": self.segment, **m.result()})
        out: dict[str, Any] = {}
        if segs:
            last = dict(segs[-1])
            last.pop("segment")
            out.update(last)
            out["diverged"] = False
            out["segment"] = segs[-1]["segment"]
        out["segments"] = segs
        return out
