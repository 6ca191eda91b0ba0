"""The service's synchronous bridge core: messages in, messages out, time as an argument.

:class:`BridgeCore` composes the pieces that each own one concern:

- :class:`~asvpilot.service.vehicle_state.VehicleState`: the pose and its clocks;
- :class:`~asvpilot.service.vehicle_link.VehicleLink`: heartbeat, armed, mode, reboots, the
  disarm latch;
- :class:`~asvpilot.service.streams.StreamRequests` and :class:`~asvpilot.service.streams.Commands`:
  the stream rates we ask for and measure, COMMAND_LONG out and COMMAND_ACK in;
- :class:`~asvpilot.service.arming.StartupCommands`: MANUAL and ARM when configured;
- :mod:`asvpilot.service.feedback`: does the vehicle apply our setpoints?
- :class:`~asvpilot.service.tracking.Tracker`: controller, trajectory, segment clock, metrics;
- :mod:`asvpilot.service.messages`: every other message we send;

and applies the policy, :func:`asvpilot.service.safety.decide` (pure), on every step. It
never reads a clock, sleeps or does I/O; the async shell (:mod:`asvpilot.service.runner`) calls

- :meth:`BridgeCore.on_message` ``(msg, now)`` for every accepted message from the vehicle,
- :meth:`BridgeCore.tick` ``(now)`` at the control rate (fixed schedule) or at 20 Hz
  (on_state schedule: the step happens in ``on_message`` when a new pose pair is complete),
- :meth:`BridgeCore.finish` ``(now, reason)`` once at exit,

and acts on the :class:`CoreOutput` each returns: the messages to send and what happened
(a control step, a new pose, a vehicle reboot, a request to stop). Virtual-time tests drive it
the same way.

One guard wraps every entry point: an exception anywhere in the step (controller, encoder,
trajectory, stream requests) or a non-finite command forces FAILSAFE with a neutral setpoint
and a logged reason; the fault is held for ``safety.fault_hold_s``, and tracking then resumes
with a reset controller.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.modes import MANUAL
from asvpilot.service import messages
from asvpilot.service.arming import StartupCommands
from asvpilot.service.config import ServiceConfig
from asvpilot.service.diagnosis import Diagnosis
from asvpilot.service.feedback import feedback_for
from asvpilot.service.reporting import ReasonReporter
from asvpilot.service.safety import (
    EXIT_NO_VEHICLE,
    PolicyInputs,
    SafetyMachine,
    ServiceState,
    decide,
)
from asvpilot.service.scheduler import PhaseEstimator
from asvpilot.service.streams import Commands, StreamRequests, Wanted
from asvpilot.service.tracking import Tracker
from asvpilot.service.vehicle_link import Latch, VehicleLink
from asvpilot.service.vehicle_state import VehicleState

__all__ = ["EXIT_NO_VEHICLE", "BridgeCore", "CoreOutput"]

LPN = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE
HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
ACK = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
STATUSTEXT = mavlink.MAVLINK_MSG_ID_STATUSTEXT
STALE_PERIODS = 3.0
"""The stale timeout is at least this many periods of the negotiated pose rate."""


@dataclass
class CoreOutput:
    """What one call into the core produced: the messages to send, and what happened."""

    messages: list[Any] = field(default_factory=list)
    stepped_rx: float | None = None
    """A control step ran; the receive time [s] of the pose it used."""
    new_pose: bool = False
    """A new (LOCAL_POSITION_NED, ATTITUDE) pair is complete."""
    rebooted: bool = False
    """The vehicle rebooted (its sequence numbers start again)."""
    stop: int | None = None
    """The core asks the shell to stop with this exit code."""
    rate_hz: float | None = None
    """The control loop's rate changed to this [Hz] (fixed schedule: the shell's tick grid
    follows, :meth:`BridgeCore.control_hz`)."""


@dataclass
class HeldFault:
    """A controller / encoder / feedback fault, held until ``until``."""

    why: str = ""
    until: float = -math.inf
    count: int = 0
    reset_controller: bool = False

    def set(self, why: str, until: float) -> None:
        self.why, self.until = why, until
        self.count += 1
        self.reset_controller = True

    def active(self, now: float) -> str:
        return self.why if now < self.until else ""


@dataclass
class Conflict:
    """The last evidence of two senders from the link endpoint (the state has its own)."""

    t: float = -math.inf
    why: str = ""

    def active(self, now: float, state_t: float, hold_s: float) -> str:
        """'' or the conflict held at ``now`` (``state_t``: the pose clocks' own evidence)."""
        if now - max(self.t, state_t) > hold_s:
            return ""
        if self.t >= state_t:
            return self.why
        return "conflicting pose sources: vehicle clock goes back and forth"


class Periodic:
    """Our HEARTBEAT at ``link.heartbeat_hz``; NAMED_VALUE_FLOAT telemetry while tracking."""

    def __init__(self, cfg: ServiceConfig, started: float) -> None:
        self.heartbeat_period = 1.0 / cfg.link.heartbeat_hz
        self.telemetry_hz = cfg.log.telemetry_hz
        self.started = started
        self.next_heartbeat = started
        self.next_telemetry = started

    def heartbeat(self, now: float) -> list[Any]:
        if now < self.next_heartbeat:
            return []
        self.next_heartbeat = now + self.heartbeat_period
        return [messages.heartbeat()]

    def telemetry(self, now: float, tracking: bool, rep: Any) -> list[Any]:
        """trk_err (error norm (41)) and W_norm at ``log.telemetry_hz``, from ``rep``."""
        hz = self.telemetry_hz
        if hz <= 0 or now < self.next_telemetry or not tracking:
            return []
        self.next_telemetry = now + 1.0 / hz
        if rep is None:
            return []
        e = rep.e_eta
        ms = int((now - self.started) * 1000)
        err = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
        return [
            messages.named_value_float(ms, b"trk_err", err),
            messages.named_value_float(ms, b"W_norm", rep.w_norm),
        ]


class BridgeCore:
    """The synchronous bridge between one vehicle and the tracking controller.

    ``cfg`` is honoured on every entry to TRACKING; ``log`` takes human-readable events;
    ``started`` [s] is the start (the vehicle timeout and telemetry stamps count from it);
    ``link_name`` is shown in the WAITING hint; ``clock_us`` stamps SET_ACTUATOR_CONTROL_TARGET;
    ``on_row`` receives each CSV row (:data:`asvpilot.runlog.SEGMENT_COLUMNS`).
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
    ) -> None:
        self.cfg = cfg
        self.log = log
        self.started = started
        self.link_name = link_name or cfg.link.connect
        self.rejected: dict[str, int] = {}
        s = cfg.safety
        self.state = VehicleState(
            max_speed=s.max_speed,
            max_yaw_rate=s.max_yaw_rate,
            max_position=s.max_position,
            stale_s=s.stale_timeout_s,
        )
        self.safety = SafetyMachine(log=self._on_transition, entered_at=started)
        self.tracker = Tracker(cfg, self._log, clock_us=clock_us)
        self.tracker.on_row = on_row
        self.vehicle = VehicleLink(s, log=self._log, reject=self._reject)
        self.commands = Commands(cfg.link, reject=self._reject)
        self.startup = StartupCommands(self.commands, arm_timeout_s=s.arm_timeout_s, log=self._log)
        # the encoder's strategies, picked once: RC overrides need MANUAL; what shows that the
        # vehicle applies our setpoints depends on the message (feedback.py)
        kind = cfg.encoder.type
        self.needs_manual = kind == "rc_override"
        self.feedback = feedback_for(kind, cfg.encoder.rc_channels, s.ignored_timeout_s)
        fb, fb_hz = self.feedback, cfg.link.feedback_hz
        self.streams = StreamRequests(
            cfg.link.stream_hz,
            Wanted(fb.mtype, fb.msgid, fb_hz) if fb_hz > 0 else None,
            # on_state (lockstep): the vehicle steps when we do, its rate is ours: no minimum
            min_hz=0.0
            if cfg.control.schedule == "on_state"
            else min(cfg.link.min_stream_hz, cfg.link.stream_hz),
        )
        self.phase = PhaseEstimator()
        self.fault = HeldFault()
        self.conflict = Conflict()
        self.periodic = Periodic(cfg, started)
        self.link_hint = (
            f"no HEARTBEAT from sysid {cfg.link.vehicle_sysid} on {self.link_name} - is the "
            "vehicle or `asvpilot-sim sitl` running?"
        )
        self.reporter = ReasonReporter()
        self.diagnosis = Diagnosis(
            our_sysid=cfg.link.sysid,
            we_sign=cfg.link.signing_key_file is not None,
            checks_gcs_sysid=cfg.encoder.type in ("rc_override", "manual_control"),
        )
        self.unsigned_rejected: Callable[[], int] = lambda: 0
        """How many packets with the vehicle's ids failed our signature check (the shell's
        endpoint counts them; the core never sees them)."""
        self.statustext_id = 0
        self.stop: int | None = None
        """Set once the core asked to stop (the exit code)."""
        self._out = CoreOutput()

    # ------------------------------------------------------------------ views
    @property
    def steps(self) -> int:
        return self.tracker.steps

    @property
    def period(self) -> float:
        return self.tracker.period

    def control_hz(self) -> float:
        """The rate the control loop runs at now [Hz]."""
        return 1.0 / self.tracker.period

    # ------------------------------------------------------------------ helpers
    def _reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    def _log(self, text: str) -> None:
        with contextlib.suppress(Exception):  # logging is best-effort
            self.log(text)

    def _send(self, msg: Any) -> None:
        self._out.messages.append(msg)

    def _request_stop(self, code: int) -> None:
        if self.stop is None:
            self.stop = code
        self._out.stop = self.stop

    def _on_transition(self, text: str) -> None:
        self._log(text)
        self.reporter.transition(self.safety.entered_at, self.safety.reason)
        self._statustext(f"asvpilot {self.safety.state.value}: {self.safety.reason}")

    def _statustext(self, text: str) -> None:
        """To the GCS: WARNING in FAILSAFE, INFO otherwise; long text in MAVLink 2 chunks."""
        warn = self.safety.state is ServiceState.FAILSAFE
        sev = mavlink.MAV_SEVERITY_WARNING if warn else mavlink.MAV_SEVERITY_INFO
        self.statustext_id += 1
        self._out.messages += messages.statustext(sev, text, self.statustext_id)

    def _notice(self, text: str) -> None:
        """Something the operator should hear of once: log line and STATUSTEXT."""
        self._log(text)
        self._statustext(f"asvpilot: {text}")

    def neutral(self) -> Any:
        """The all-zero setpoint; never raises."""
        return self.tracker.neutral()

    def _drain(self) -> CoreOutput:
        out, self._out = self._out, CoreOutput()
        return out

    # ------------------------------------------------------------------ inputs
    def on_message(self, msg: Any, now: float) -> CoreOutput:
        """One accepted message from the vehicle; what to send now and what happened."""
        try:
            self._dispatch(msg, now)
        except Exception as exc:  # the guard
            self._guard(now, f"message handler: {type(exc).__name__}: {exc}")
        return self._drain()

    def operator_resume(self) -> None:
        """The operator's local action (SIGUSR1): clear the disarm latch and allow one more
        arming attempt. Nothing that arrives on a link can do this."""
        was = self.vehicle.operator_resume()
        self.startup.operator_resume()
        self._log(
            "operator resume (SIGUSR1): "
            + ("disarm latch cleared" if was else "no latch was set")
            + ("; one arming attempt allowed" if self.cfg.safety.arm else "")
        )

    def on_conflict(self, now: float, why: str) -> None:
        """The link saw two senders with the vehicle's ids (address change, sequence jumps)."""
        self.conflict.t = now
        self.conflict.why = f"conflicting pose sources: {why}"

    def _dispatch(self, msg: Any, now: float) -> None:
        self.streams.rates.hit(msg.get_type(), now)
        self.diagnosis.on_vehicle_message(msg)
        mid = msg.get_msgId()
        if mid in (LPN, ATT):
            st = self.state
            reboots, version = st.counters.reboots, st.version
            ok = st.on_local_position(msg, now) if mid == LPN else st.on_attitude(msg, now)
            if st.counters.reboots != reboots:
                self._on_vehicle_reboot(now)
            if ok and st.version != version:  # a new pose pair is complete
                self.phase.add(now)
                self._out.new_pose = True
                if self.tracker.clock.on_state:
                    self._step(now)
        elif mid == HEARTBEAT:
            if self.vehicle.on_heartbeat(msg, now, self.state.age(now)):
                self.state.note_heartbeat(now)
                if self.vehicle.armed:
                    self.startup.on_armed()
        elif mid == STATUSTEXT:
            self.startup.on_statustext(str(msg.text))
        elif mid == ACK:
            self._on_ack(msg, now)
        elif mid == self.feedback.msgid:
            self._on_feedback(msg, now)

    def _on_vehicle_reboot(self, now: float) -> None:
        """The pose clock restarted after the stream was silent (VehicleState saw it)."""
        self._log("vehicle clock restarted after silence: vehicle rebooted")
        self._out.rebooted = True
        self.vehicle.on_reboot()
        self.streams.reset()
        self.tracker.clock.on_reboot()

    def _on_ack(self, msg: Any, now: float) -> None:
        got = self.commands.on_ack(msg)
        if got is not None and got[0] == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            for text in self.streams.on_ack(now, got[1]):
                self._notice(text)
        if got is None or got[1] != mavlink.MAV_RESULT_ACCEPTED:
            return
        # taken now, so that a lockstep vehicle waiting for the first setpoint gets it at
        # this very pose
        self.vehicle.on_accepted(got[0])
        if got[0] == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and self.vehicle.armed:
            self.startup.on_armed()
        if self.tracker.clock.on_state:
            self._step(now)

    def _on_feedback(self, msg: Any, now: float) -> None:
        why = self.feedback.on_feedback(msg, now, tracking=self.safety.tracking)
        if why:
            self._set_fault(now, why)

    # ------------------------------------------------------------------ the guard
    def _set_fault(self, now: float, why: str) -> None:
        self.fault.set(why, now + self.cfg.safety.fault_hold_s)

    def _guard(self, now: float, why: str) -> None:
        """Something raised or went non-finite: FAILSAFE, neutral, reason logged."""
        self._set_fault(now, f"fault: {why}"[:200])
        self._log(f"error: {why}")
        with contextlib.suppress(Exception):
            self.tracker.controller.set_learning(False)
        if self.safety.state is ServiceState.TRACKING:
            self.safety.to(ServiceState.FAILSAFE, self.fault.why, now)
        if self.safety.state is not ServiceState.READY and self.vehicle.seen:
            self._send(self.neutral())

    # ------------------------------------------------------------------ periodic
    def tick(self, now: float) -> CoreOutput:
        """Housekeeping, the safety policy, and (fixed schedule) one control step."""
        try:
            self._housekeeping(now)
            self._step(now, from_tick=True)
            tr = self.tracker
            self._out.messages += self.periodic.telemetry(now, self.safety.tracking, tr.last_report)
        except Exception as exc:  # the guard
            self._guard(now, f"{type(exc).__name__}: {exc}")
        return self._drain()

    def _housekeeping(self, now: float) -> None:
        self._out.messages += self.periodic.heartbeat(now)
        if self.vehicle.seen:
            link = self.cfg.link
            self._out.messages += self.diagnosis.requests(
                now, (link.vehicle_sysid, link.vehicle_compid)
            )
            w, notices = self.streams.due(now)
            for text in notices:  # each once: a rate the autopilot refused, a stream too slow
                self._notice(text)
            self._follow_pose_rate()
            if w is not None:
                self._send(
                    self.commands.send(
                        now, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, w.msgid, 1e6 / w.hz
                    )
                )
        self.commands.expire(now)

    def _follow_pose_rate(self) -> None:
        """Fixed schedule: run at the rate the pose streams are accepted *and* delivered at
        when that is below ``control.rate_hz`` (a 40 Hz pose stepped at 50 Hz steps on the
        same pose twice in 4 of 5 ticks), never above it. The rate changes only when the
        negotiation settles on a new one (never on a rate asked for and not got); the
        operator hears of each change once."""
        if self.tracker.clock.on_state:
            return  # on_state steps on every pose pair: its rate is the vehicle's already
        settled = self.streams.settled_hz()
        if settled is None or settled < self.streams.negotiator.min_hz:
            return  # below the minimum it does not track (and housekeeping keeps its rate)
        configured = self.cfg.control.rate_hz
        hz = min(configured, settled)
        if abs(hz - self.control_hz()) < 1e-9:
            return
        self.tracker.set_rate(hz)
        self._out.rate_hz = hz
        if hz < configured:
            self._notice(
                f"control loop at {hz:g} Hz, the pose rate (control.rate_hz {configured:g})"
            )
        else:
            self._notice(f"control loop back at {hz:g} Hz (control.rate_hz)")

    # ------------------------------------------------------------------ safety
    def stale_timeout_s(self) -> float:
        """``safety.stale_timeout_s``, or 3 periods of the negotiated pose rate when that is
        longer: a pose stream the autopilot holds at a lower rate is not stale between
        two of its messages (no flapping on a rate we asked for and did not get)."""
        hz = self.streams.planned_hz()
        base = self.cfg.safety.stale_timeout_s
        return base if hz is None or hz <= 0 else max(base, STALE_PERIODS / hz)

    def _pose_missing(self) -> str:
        """The one state message that has never arrived while the other has ('' else)."""
        lp, att = self.state.lp_rx > -math.inf, self.state.att_rx > -math.inf
        if att and not lp:
            return "LOCAL_POSITION_NED"
        if lp and not att:
            return "ATTITUDE"
        return ""

    def inputs(self, now: float) -> PolicyInputs:
        """The facts the policy decides on, at ``now``."""
        s = self.cfg.safety
        v = self.vehicle
        mode_reason = ""
        if self.needs_manual and v.mode != MANUAL:
            mode_reason = f"vehicle not in MANUAL (mode {v.mode})"
        dg = self.diagnosis
        hint = dg.rejected_hint()
        fault = self.fault.active(now)
        if fault.startswith("vehicle ignores setpoints"):
            fault += hint
        return PolicyInputs(
            heartbeat_age_s=v.heartbeat_age(now),
            heartbeat_timeout_s=s.heartbeat_timeout_s,
            pose_complete=self.state.complete,
            pose_age_s=self.state.age(now),
            stale_timeout_s=self.stale_timeout_s(),
            streams=self.streams.below_minimum() or dg.gcs_sysid_blocker(),
            pose_missing=self._pose_missing(),
            armed=v.armed,
            mode_reason=mode_reason,
            conflict=self.conflict.active(now, self.state.conflict_t, s.conflict_hold_s),
            fault=fault,
            disarmed_hint=hint,
            disarm_latched=v.latch is Latch.LATCHED,
            link_hint=self.link_hint
            + dg.waiting_hint(self.unsigned_rejected(), self.cfg.link.vehicle_sysid),
            since_start_s=now - self.started,
            vehicle_timeout_s=s.vehicle_timeout_s,
            restart_on_resume=self.cfg.control.restart_on_resume,
            wants_mode=s.set_manual and v.mode != MANUAL,
            wants_arm=s.arm and not v.armed and self.startup.may_arm,
            vehicle_restarted=v.restarted,
        )

    def _update_safety(self, now: float) -> None:
        sm = self.safety
        st = sm.state
        if st is ServiceState.STOPPED:
            return
        d = decide(st, self.inputs(now))
        if d.exit_code is not None:
            if self.stop is None:
                to = self.cfg.safety.vehicle_timeout_s
                self._log(f"error: no vehicle after {to:g} s: {self.link_hint}")
            self._request_stop(d.exit_code)
            return
        if d.state is ServiceState.TRACKING and st is not ServiceState.TRACKING:
            reason = d.reason if st is ServiceState.READY else f"cause cleared ({sm.reason})"
            self._start_tracking(now, reason, fresh=d.fresh_start)
            return
        if d.state is not st:
            sm.to(d.state, d.reason, now)
            if d.state is ServiceState.FAILSAFE:
                self.tracker.controller.set_learning(False)
                self.feedback.reset()
        elif d.reason and st is not ServiceState.TRACKING:
            # READY / WAITING / FAILSAFE: say what it waits for once per cause (its numbers
            # change every tick), then a summary every 10 s while it lasts (reporting.py)
            sm.reason = d.reason
            line = self.reporter.update(now, st.value, d.reason)
            if line is not None:
                self._log(line)
                self._statustext(f"asvpilot {line}")
        for m in self.startup.run(now, d):
            self._send(m)

    def _start_tracking(self, now: float, reason: str, *, fresh: bool) -> None:
        if self.fault.reset_controller:
            self.tracker.controller.reset()
            self.fault.reset_controller = False
            fresh = True
        self.tracker.start(now, self.state, fresh=fresh)
        self.vehicle.restarted = False
        self.safety.to(ServiceState.TRACKING, reason, now)

    # ------------------------------------------------------------------ control step
    def _step(self, now: float, *, from_tick: bool = False) -> None:
        self._update_safety(now)
        st = self.safety.state
        if st is ServiceState.TRACKING:
            # on_state: a tick steps only on a complete pair nobody has used yet (the one
            # that was there when tracking started); the rest step as they arrive
            if not self.tracker.clock.on_state or not (from_tick and self.state.half_pair):
                self._control(now)
        elif st is ServiceState.FAILSAFE:
            self._send(self.neutral())
            self.tracker.used_version = self.state.version

    def _control(self, now: float) -> None:
        step = self.tracker.step(now, self.state)
        if step is None:
            return
        if step.fault:
            self._guard(now, step.fault)
            return
        if step.message is None or step.u is None:
            self._send(self.neutral())
            return
        self._send(step.message)
        self.feedback.record(now, step.u)
        self._out.stepped_rx = max(self.state.lp_rx, self.state.att_rx)
        if step.done:
            self._request_stop(0)

    # ------------------------------------------------------------------ exit
    def finish(self, now: float, reason: str) -> CoreOutput:
        """STOPPED; the messages to send at exit: neutral (if a vehicle was seen), then
        DISARM when ``safety.disarm_on_exit``."""
        if self.safety.state is not ServiceState.STOPPED:
            self.safety.to(ServiceState.STOPPED, reason, now)
        self.tracker.segments.close()
        if self.vehicle.seen:
            self._send(self.neutral())
            if self.cfg.safety.disarm_on_exit:
                self.vehicle.we_disarmed = True
                self._send(self.commands.send(now, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0))
        return self._drain()

    # ------------------------------------------------------------------ reporting
    def metrics(self) -> dict[str, Any]:
        """Per-segment metrics and, at the top level, the last segment's (offline keys)."""
        return self.tracker.segments.metrics()
