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

from asvpilot.service.arming import StartupCommands
from asvpilot.service.config import ServiceConfig
from asvpilot.service.diagnosis import Diagnosis
from asvpilot.service.facts import policy_inputs
from asvpilot.service.feedback import feedback_for
from asvpilot.service.housekeeping import Housekeeping
from asvpilot.service.reporting import Announcer
from asvpilot.service.safety import (
    EXIT_NO_VEHICLE,
    PolicyInputs,
    SafetyMachine,
    ServiceState,
    decide,
)
from asvpilot.service.scheduler import PhaseEstimator
from asvpilot.service.streams import Commands, streams_for
from asvpilot.service.tracking import Tracker
from asvpilot.service.vehicle_link import VehicleLink
from asvpilot.service.vehicle_state import VehicleState

__all__ = ["EXIT_NO_VEHICLE", "BridgeCore", "CoreOutput"]

LPN = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE
HEARTBEAT = mavlink.MAVLINK_MSG_ID_HEARTBEAT
ACK = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
STATUSTEXT = mavlink.MAVLINK_MSG_ID_STATUSTEXT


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
        self.rejected: dict[str, int] = {}
        s = cfg.safety
        self.state = VehicleState(
            max_speed=s.max_speed,
            max_yaw_rate=s.max_yaw_rate,
            max_position=s.max_position,
            stale_s=s.stale_timeout_s,
        )
        self.voice = Announcer(
            self._log,
            self._out_messages,
            lambda: self.safety.state is ServiceState.FAILSAFE,
        )
        self.safety = SafetyMachine(
            log=lambda text: self.voice.transition(
                text, self.safety.entered_at, self.safety.state.value, self.safety.reason
            ),
            entered_at=started,
        )
        self.tracker = Tracker(cfg, self._log, clock_us=clock_us)
        self.tracker.on_row = on_row
        self.vehicle = VehicleLink(s, log=self._log, reject=self._reject)
        self.commands = Commands(cfg.link, reject=self._reject)
        self.startup = StartupCommands(self.commands, arm_timeout_s=s.arm_timeout_s, log=self._log)
        # what shows that the vehicle applies our setpoints depends on the message (feedback.py)
        self.feedback = feedback_for(cfg.encoder.type, cfg.encoder.rc_channels, s.ignored_timeout_s)
        self.streams, pose_rate = streams_for(cfg, self.feedback)
        self.phase = PhaseEstimator()
        self.fault = HeldFault()
        self.conflict = Conflict()
        self.link_hint = (
            f"no HEARTBEAT from sysid {cfg.link.vehicle_sysid} on {link_name or cfg.link.connect}"
            " - is the "
            "vehicle or `asvpilot-sim sitl` running?"
        )
        self.diagnosis = Diagnosis(
            our_sysid=cfg.link.sysid,
            we_sign=cfg.link.signing_key_file is not None,
            checks_gcs_sysid=cfg.encoder.type in ("rc_override", "manual_control"),
        )
        self.chores = Housekeeping(
            cfg,
            started=started,
            streams=self.streams,
            pose_rate=pose_rate,
            commands=self.commands,
            diagnosis=self.diagnosis,
        )
        self.stop: int | None = None
        """Set once the core asked to stop (the exit code)."""
        self._out = CoreOutput()

    # ------------------------------------------------------------------ views
    @property
    def needs_manual(self) -> bool:
        """RC overrides act only in MANUAL (the encoder's strategy, from the config)."""
        return self.cfg.encoder.type == "rc_override"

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

    def _out_messages(self, msgs: list[Any]) -> None:
        self._out.messages += msgs

    def _request_stop(self, code: int) -> None:
        if self.stop is None:
            self.stop = code
        self._out.stop = self.stop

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
                self.voice.notice(text)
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
            telemetry = self.chores.periodic.telemetry(now, self.safety.tracking, tr.last_report)
            self._out.messages += telemetry
        except Exception as exc:  # the guard
            self._guard(now, f"{type(exc).__name__}: {exc}")
        return self._drain()

    def _housekeeping(self, now: float) -> None:
        seen = self.vehicle.seen
        done = self.chores.run(now, vehicle_seen=seen, control_hz=self.control_hz())
        self._out.messages += done.messages
        for text in done.notices:
            self.voice.notice(text)
        if done.rate_hz is not None:  # the shell's tick grid follows (CoreOutput.rate_hz)
            self.tracker.set_rate(done.rate_hz)
            self._out.rate_hz = done.rate_hz

    # ------------------------------------------------------------------ safety
    def stale_timeout_s(self) -> float:
        """The stale timeout at the negotiated pose rate (:meth:`PoseRate.stale_timeout_s`)."""
        return self.chores.pose_rate.stale_timeout_s(self.streams.planned_hz())

    def inputs(self, now: float) -> PolicyInputs:
        """The facts the policy decides on, at ``now`` (:mod:`asvpilot.service.facts`)."""
        return policy_inputs(self, now)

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
            sm.reason = d.reason  # said once per cause, then summaries (reporting.py)
            self.voice.waiting(now, st.value, d.reason)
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
