"""Tracking: the segment clock, one control step, and the per-segment metrics.

Every entry to TRACKING opens a **segment** (:class:`Segments`): the CSV's ``segment`` column,
``metrics.json``'s ``segments``. The trajectory clock is the schedule's (picked at construction):

- :class:`WallClock` (fixed schedule): trajectory time is the receive-time clock since the
  segment started; dt is the measured time since the previous step.
- :class:`VehicleClock` (on_state schedule): trajectory time and dt come from the vehicle's
  ``time_boot_ms``. Over a jump of that clock (the stamps ran ahead of our receive clock by
  more than :data:`~asvpilot.service.vehicle_state.JUMP_MS`) the trajectory clock skips the
  jump; over a hole in the stream (the stamps and the receive clock moved on together: the
  vehicle went on) it does not: the reference is where the vehicle's time says.

Either way dt is bounded: a step longer than ``control.max_gap_periods`` periods is a stale
state: no step over it (no learning, no integration), a neutral setpoint, ``gaps`` counted.
Behind the estimator, the filter predicts over a hole no longer than
``safety.stale_timeout_s`` with the force that was held and takes the new pose; after a
jump, or a longer gap, it starts again.

The pipeline is the offline runner's (:func:`asvpilot_sim.scenario.run_controller`): the
trajectory through the reference model (``control.reference``), and, when
``control.estimator`` says so (:func:`asvpilot.estimation.estimating`), the state from MAVLink
through the Kalman filter before the controller, which predicts with the force the encoder
actually sent. The filter starts again on every segment and after a jump or a long gap, and it never
stands in for a measurement: staleness is judged on the poses received
(:class:`~asvpilot.service.vehicle_state.VehicleState`), a stale or missing pose is a neutral
setpoint whatever the filter could predict.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from asvpilot.allocation import DeliveredLimits
from asvpilot.control.base import Controller, Limits, Saturation
from asvpilot.control.factory import build_controller
from asvpilot.estimation import EstimatingController, estimating, estimating_controller
from asvpilot.frames import wrap_pi
from asvpilot.refmodel import build_reference
from asvpilot.runlog import NO_ESTIMATE, RunningMetrics, run_row
from asvpilot.service.config import ServiceConfig
from asvpilot.service.encoder import Encoder
from asvpilot.service.scheduler import LatencyStats
from asvpilot.service.vehicle_state import JUMP_MS, VehicleState
from asvpilot.trajectory import Trajectory, Transformed, build_trajectory

__all__ = ["Segments", "Step", "Tracker", "VehicleClock", "WallClock"]

Vec3 = tuple[float, float, float]


def _finite(v: Any) -> bool:
    return all(math.isfinite(float(x)) for x in v)


class WallClock:
    """Fixed schedule: trajectory time from our clock (receive times)."""

    on_state = False
    jumped = False
    """Never: the receive clock does not jump."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.t0 = 0.0
        self.last: float | None = None

    def start(self, now: float, _time_ms: int) -> None:
        self.t0 = now

    def resume(self) -> None:
        self.last = None

    def on_reboot(self) -> None:
        pass

    def advance(self, now: float, _time_ms: int, _gap_max: float) -> tuple[float, float]:
        """(dt, trajectory time) of a step now."""
        dt = self.period if self.last is None else now - self.last
        self.last = now
        return dt, now - self.t0


class VehicleClock:
    """on_state schedule: trajectory time from the vehicle's time_boot_ms."""

    on_state = True

    def __init__(self, period: float) -> None:
        self.period = period
        self.ms0 = 0
        self.last_ms: int | None = None
        self.last_rx = 0.0
        self.jumped = False
        """The last gap was a jump of the vehicle's clock (skipped), not a hole."""

    def start(self, _now: float, time_ms: int) -> None:
        self.ms0 = time_ms

    def resume(self) -> None:
        self.last_ms = None

    def on_reboot(self) -> None:
        self.last_ms = None

    def advance(self, now: float, time_ms: int, gap_max: float) -> tuple[float, float]:
        """(dt, trajectory time) of a step on the pose stamped ``time_ms`` received ``now``."""
        dt = self.period if self.last_ms is None else (time_ms - self.last_ms) / 1000.0
        self.jumped = False
        if dt > gap_max and self.last_ms is not None:
            # what the stamps moved on by beyond what our receive clock saw pass: a jump of
            # the vehicle's clock (skipped). A hole (the vehicle went on, its messages did not
            # come) moves both clocks: the trajectory runs over it, as the vehicle did.
            ahead = dt - max(now - self.last_rx, self.period)
            if ahead * 1000.0 > JUMP_MS:
                self.ms0 += round(ahead * 1000.0)
                self.jumped = True
        self.last_ms = time_ms
        self.last_rx = now
        return dt, (time_ms - self.ms0) / 1000.0


class Segments:
    """Per-segment running metrics; the last ``keep`` closed segments are kept."""

    def __init__(self, period: float, converged_m: float, ss_start_s: float | None) -> None:
        self.period = period
        self.converged_m = converged_m
        self.ss_start_s = ss_start_s
        self.number = 0
        self.current: RunningMetrics | None = None
        self.closed: deque[dict[str, Any]] = deque(maxlen=100)

    def open(self) -> None:
        self.close()
        self.number += 1
        self.current = RunningMetrics(
            self.period, converged_m=self.converged_m, ss_start_s=self.ss_start_s
        )

    def close(self) -> None:
        m = self.current
        if m is not None and m.rows:
            self.closed.append({"segment": self.number, **m.result()})
        self.current = None

    def add(self, row: tuple[float, ...]) -> None:
        if self.current is not None:
            self.current.add(row)

    def metrics(self) -> dict[str, Any]:
        """Per-segment metrics and, at the top level, the last segment's (offline keys)."""
        segs = list(self.closed)
        m = self.current
        if m is not None and m.rows:
            segs.append({"segment": self.number, **m.result()})
        out: dict[str, Any] = {}
        if segs:
            last = dict(segs[-1])
            last.pop("segment")
            out.update(last)
            out["diverged"] = False
            out["segment"] = segs[-1]["segment"]
        out["segments"] = segs
        return out


@dataclass(frozen=True)
class Step:
    """What one control step produced."""

    message: Any
    """The setpoint to send; None: send neutral (a gap, or a fault)."""
    u: Vec3 | None = None
    """The normalised command sent (None: neutral over a gap)."""
    fault: str = ""
    """'' or why the output could not be used (non-finite): the caller's guard acts."""
    done: bool = False
    """The configured duration of tracking is reached."""


class Tracker:
    """Controller, trajectory and segment clock; :meth:`step` is one control step.

    Parameters
    ----------
    cfg : ServiceConfig
        Control, encoder and log sections are used.
    log : callable
        Gap lines.
    clock_us : callable or None
        Microsecond clock for SET_ACTUATOR_CONTROL_TARGET stamps (virtual in tests).

    The :class:`~asvpilot.service.encoder.Encoder` (``encoder``) builds the setpoint; its
    allocation model also clips the controller.
    """

    def __init__(
        self,
        cfg: ServiceConfig,
        log: Callable[[str], None],
        *,
        clock_us: Callable[[], int] | None = None,
    ) -> None:
        self.cfg = cfg
        self.encoder = encoder = Encoder(
            cfg.encoder,
            target_sysid=cfg.link.vehicle_sysid,
            target_compid=cfg.link.vehicle_compid,
            clock_us=clock_us,
        )
        self._neutral_fallback = encoder.neutral()
        self.log = log
        self.on_row: Callable[[tuple[float, ...]], None] | None = None
        fmax = cfg.encoder.force_max
        box = Saturation(tau_min=(-fmax[0], -fmax[1], -fmax[2]), tau_max=fmax)
        # with an allocation model the controller clips through the encoder's own allocator:
        # anti-windup sees what the actuators deliver, not only the box (docs/actuators.md)
        self.delivered_limits: DeliveredLimits | None = None
        if encoder.allocator is not None or encoder.thrusters is not None:
            self.delivered_limits = DeliveredLimits(
                box, channels=encoder.allocator, thrusters=encoder.thrusters
            )
        limits: Limits = self.delivered_limits or encoder.frame or box
        cc = cfg.control
        self.estimator: EstimatingController | None = None
        """The controller behind the state estimator (None: it sees the MAVLink state)."""
        if estimating(cc.estimator, cc.sensors, cc.rate_hz):
            self.estimator = estimating_controller(
                cc.controller, limits, cc.estimator, cc.sensors, cc.rate_hz
            )
            self.controller: Controller = self.estimator
            log(f"estimator: Kalman filter in front of '{cc.controller.name}'")
        else:
            self.controller = build_controller(cc.controller, limits)
        self.learning = bool(getattr(cfg.control.controller, "learning", True))
        self.base_trajectory: Trajectory = build_reference(
            cc.reference,
            build_trajectory(cc.trajectory),
            tau_min=box.tau_min,
            tau_max=box.tau_max,
            speed=float(getattr(cc.trajectory, "speed", 0.0) or 0.0),
            duration=cfg.duration if cfg.duration is not None else 600.0,
            dt=1.0 / cc.rate_hz,
        )
        self.trajectory: Trajectory = self.base_trajectory
        self.period = 1.0 / cfg.control.rate_hz
        self.gap_max = cfg.control.max_gap_periods * self.period
        self.clock: WallClock | VehicleClock = (
            VehicleClock(self.period)
            if cfg.control.schedule == "on_state"
            else WallClock(self.period)
        )
        self.segments = Segments(self.period, cfg.log.converged_m, cfg.log.ss_start_s)
        self.relative_start = cfg.control.trajectory_start == "relative"
        self.used_version = -1
        self.steps = 0
        self.gaps = 0
        self.tracking_time = 0.0
        self.last_report: Any = None
        self.last_ref: Any = None
        self.last_tau_norm: Vec3 = (0.0, 0.0, 0.0)
        self.pose_age = LatencyStats()
        self.stamps: tuple[int | None, int | None] = (None, None)
        """The message stamps (LOCAL_POSITION_NED, ATTITUDE) the estimator last used."""

    def set_rate(self, hz: float) -> None:
        """Step at ``hz`` from now on: dt's nominal value, the gap bound and the metrics'
        step follow (the negotiated pose rate, :meth:`BridgeCore.control_hz`)."""
        self.period = 1.0 / hz
        self.gap_max = self.cfg.control.max_gap_periods * self.period
        self.clock.period = self.segments.period = self.period
        if self.segments.current is not None:
            self.segments.current.dt = self.period

    def start(self, now: float, state: VehicleState, *, fresh: bool) -> None:
        """Open a segment; with ``fresh`` the trajectory starts again (relative: at the pose)."""
        if fresh:
            self.clock.start(now, state.time_ms)
            if self.relative_start:
                (x, y, psi), _ = state.eta_nu()
                ref0 = self.base_trajectory.reference(0.0)
                dpsi = wrap_pi(psi - ref0.psi_d)
                c, s = math.cos(dpsi), math.sin(dpsi)
                rx, ry = c * ref0.x_d - s * ref0.y_d, s * ref0.x_d + c * ref0.y_d
                self.trajectory = Transformed(self.base_trajectory, x - rx, y - ry, dpsi)
            else:
                self.trajectory = self.base_trajectory
        self.clock.resume()
        self.controller.set_learning(self.learning)  # the configuration, every time
        if self.estimator is not None:
            self.estimator.restart()  # a segment starts from a fresh measurement
        self.segments.open()

    def neutral(self) -> Any:
        """The all-zero setpoint (it becomes the command shown); never raises."""
        self.last_tau_norm = (0.0, 0.0, 0.0)
        try:
            if self.estimator is not None:
                self.estimator.applied((0.0, 0.0, 0.0))  # what goes out now
            return self.encoder.neutral()
        except Exception:  # the one message that must always go out
            return self._neutral_fallback

    def _fresh(self, state: VehicleState) -> tuple[bool, ...]:
        """Which of (x, y, psi, u, v, r) are new samples: a new message stamp (a vehicle at
        rest repeats its values)."""
        stamps = (state.lp_ms, state.att_ms)
        new_lp, new_att = (stamps[i] != self.stamps[i] for i in range(2))
        self.stamps = stamps
        return (new_lp, new_lp, new_att, new_lp, new_lp, new_att)

    def has_unused_pose(self, state: VehicleState) -> bool:
        return state.version != self.used_version

    def step(self, now: float, state: VehicleState) -> Step | None:
        """One control step on the current state; None when there is nothing new (on_state)."""
        if self.clock.on_state and state.version == self.used_version:
            return None
        self.used_version = state.version
        eta, nu = state.eta_nu()
        dt, t_ref = self.clock.advance(now, state.time_ms, self.gap_max)
        if dt > self.gap_max:
            self.gaps += 1
            self.log(
                f"controller gap {dt:.3f} s > {self.gap_max:.3f} s: stale state, no step over it"
            )
            est = self.estimator
            if est is not None:
                if self.clock.jumped or dt > self.cfg.safety.stale_timeout_s:
                    est.restart()  # nothing to predict over: start again
                else:  # a hole: the vehicle held the last force; predict with it, take the pose
                    est.estimator.step(eta, nu, est.tau, dt, self._fresh(state))
            return Step(None)
        ref = self.trajectory.reference(t_ref)
        if self.estimator is not None:
            rep = self.estimator.step(eta, nu, ref, dt, self._fresh(state))
        else:
            rep = self.controller.step(eta, nu, ref, dt)
        if not (_finite(rep.tau) and _finite(rep.tau_cmd) and math.isfinite(rep.w_norm)):
            return Step(None, fault="non-finite controller output")
        u, applied = self.encoder.command(rep.tau, nu, rep.actuation)  # the step's allocation
        msg = self.encoder.encode_normalised(u)
        if self.estimator is not None:
            self.estimator.applied(applied)  # the next prediction: what was sent
        self.pose_age.record(now - max(state.lp_rx, state.att_rx))
        self.last_tau_norm = u
        self.last_report = rep
        self.last_ref = ref
        self.steps += 1
        self.tracking_time = t_ref
        row = (
            *run_row(t_ref, eta, nu, ref, rep.tau_cmd, applied, rep.w_norm),
            self.segments.number,
            *(NO_ESTIMATE if self.estimator is None else self.estimator.estimate),
        )
        self.segments.add(row)
        if self.on_row is not None:
            self.on_row(row)
        d = self.cfg.duration
        done = d is not None and t_ref >= d - 1e-9
        if done:
            self.log(f"duration {d:g} s of tracking reached")
        return Step(msg, u=u, done=done)
