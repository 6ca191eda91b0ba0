"""The bridge core in virtual time: failsafe timings, the guard, config on every entry,
bounded dt, segments, stream negotiation, operator telemetry, disarm latch, spoofing."""

from __future__ import annotations

import itertools
import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.runlog import SEGMENT_COLUMNS
from asvpilot.service.safety import PolicyInputs, ServiceState, decide
from asvpilot.service.vehicle_link import Latch

from .virtual import Run, Script, att, config, drive, heartbeat, lp, make

W = SEGMENT_COLUMNS.index("w_norm")
SEG = SEGMENT_COLUMNS.index("segment")


def _neutral(m: Any) -> bool:
    return (m.chan1_raw, m.chan3_raw, m.chan4_raw) == (1500, 1500, 1500)


def _overrides(run: Any, since: float = -1.0) -> list[tuple[float, Any]]:
    return run.of("RC_CHANNELS_OVERRIDE", since)


def test_tracking_then_stale_pose_failsafe_exactly_one_tick_after_timeout() -> None:
    run = make(config(safety={"stale_timeout_s": 0.3}))
    script = Script(pose=(-5.0, -7.0, 0.78))
    drive(run, script, 0.0, 2.0)
    assert run.core.safety.state is ServiceState.TRACKING
    assert any(not _neutral(m) for _, m in _overrides(run))
    script.poses = False  # last pose at t = 2.0 (or just before)
    drive(run, script, 2.001, 3.0)
    (fs,) = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    last_pose = 2.0
    assert 0.3 < fs[0] - last_pose <= 0.3 + 0.02 + 1e-9  # first tick after the timeout
    assert "pose stale" in fs[3]
    after = _overrides(run, fs[0])
    assert after and all(_neutral(m) for _, m in after)
    script.poses = True
    script.next_pose = 3.0
    drive(run, script, 3.0, 4.0)
    assert run.transitions()[-1][1:3] == ("failsafe", "tracking")
    assert "cause cleared (pose stale" in run.transitions()[-1][3]


@pytest.mark.parametrize("where", ["controller", "encoder", "trajectory"])
def test_exception_in_the_step_forces_failsafe_with_neutral_and_a_reason(where: str) -> None:
    run = make()
    script = Script()
    drive(run, script, 0.0, 1.0)
    assert run.core.safety.state is ServiceState.TRACKING
    core = run.core

    def boom(*args: Any, **kw: Any) -> Any:
        raise RuntimeError("kaput")

    attr = {"controller": "controller", "encoder": "encoder", "trajectory": "trajectory"}[where]
    method = {"controller": "step", "encoder": "encode_normalised", "trajectory": "reference"}
    saved = getattr(core.tracker, attr)
    setattr(core.tracker, attr, _Raising(saved, method[where], boom))
    drive(run, script, 1.001, 1.1)
    assert core.safety.state is ServiceState.FAILSAFE
    assert "fault: RuntimeError: kaput" in core.safety.reason
    assert any("error: RuntimeError: kaput" in line for line in run.logs)
    t_fs = run.transitions()[-1][0]
    after = _overrides(run, t_fs)
    assert after and all(_neutral(m) for _, m in after)  # neutral from the faulting tick on
    # held for fault_hold_s, then tracking again with a reset controller
    setattr(core.tracker, attr, saved)
    drive(run, script, 1.101, 1.1 + core.cfg.safety.fault_hold_s + 0.2)
    assert core.safety.state is ServiceState.TRACKING


class _Raising:
    """``obj`` with one method replaced (the real objects use __slots__ / frozen classes)."""

    def __init__(self, obj: Any, name: str, fn: Any) -> None:
        self._obj, self._name, self._fn = obj, name, fn

    def __getattr__(self, item: str) -> Any:
        return self._fn if item == self._name else getattr(self._obj, item)


def test_non_finite_controller_output_is_a_fault() -> None:
    run = make()
    script = Script()
    drive(run, script, 0.0, 1.0)
    core = run.core
    real = core.tracker.controller.step

    def nan_step(*a: Any) -> Any:
        rep = real(*a)
        return rep._replace(tau=(math.nan, 0.0, 0.0))

    core.tracker.controller = _Raising(core.tracker.controller, "step", nan_step)
    drive(run, script, 1.001, 1.05)
    assert core.safety.state is ServiceState.FAILSAFE
    assert "non-finite controller output" in core.safety.reason


def test_learning_false_is_honoured_on_every_entry_to_tracking() -> None:
    run = make(config(control={"controller": _nn(learning=False)}))
    script = Script(pose=(-5.0, -7.0, 0.78))
    drive(run, script, 0.0, 2.0)
    script.poses = False
    drive(run, script, 2.001, 3.0)
    script.poses, script.next_pose = True, 3.0
    drive(run, script, 3.0, 5.0)
    kinds = [tr[1:3] for tr in run.transitions()]
    assert kinds.count(("failsafe", "tracking")) == 1
    assert run.core.tracker.controller.network.learning is False  # type: ignore[attr-defined]
    assert {row[W] for row in run.rows} == {0.0}  # W stayed at w0 = 0 in both segments


def _nn(**kw: Any) -> Any:
    from asvpilot.control.factory import NNConfig

    return NNConfig(type="nn", nu_max=(1.0, 0.5, 0.4), **kw)


def test_on_state_clock_jump_is_a_gap_not_one_huge_step() -> None:
    """+3 h of vehicle clock in one step: no step over the gap, ||W|| stays small."""
    run = make(config(control={"schedule": "on_state"}))
    script = Script(pose=(-5.0, -7.0, 0.78))
    drive(run, script, 0.0, 3.0)
    w_before = max(r[W] for r in run.rows)
    t_before = run.rows[-1][0]
    script.ms_offset = 3 * 3600 * 1000
    drive(run, script, 3.001, 6.0)
    assert run.core.tracker.gaps == 1
    assert max(r[W] for r in run.rows) < 2 * w_before + 1.0
    ts = [r[0] for r in run.rows]
    assert all(0 < b - a < 0.1 for a, b in itertools.pairwise(ts))  # trajectory clock
    assert ts[-1] - t_before < 3.1
    assert any("controller gap" in line for line in run.logs)


def test_fixed_schedule_gap_skips_the_step_and_sends_neutral() -> None:
    run = make()
    script = Script()
    drive(run, script, 0.0, 1.0)
    core = run.core
    steps = core.steps
    # the loop stalled for 25 periods; the pose is fresh (it came just now)
    core.on_message(lp(1500), 1.5)
    core.on_message(att(1500), 1.5)
    out = core.tick(1.5).messages
    assert core.tracker.gaps == 1 and core.steps == steps
    assert [m.get_type() for m in out if m.get_type() == "RC_CHANNELS_OVERRIDE"]
    assert all(_neutral(m) for m in out if m.get_type() == "RC_CHANNELS_OVERRIDE")


def test_segments_and_per_segment_metrics() -> None:
    run = make(config(safety={"stale_timeout_s": 0.3}))
    script = Script(pose=(0.05, 0.0, 0.0))
    drive(run, script, 0.0, 2.0)
    script.poses = False
    drive(run, script, 2.001, 3.0)
    script.poses, script.next_pose = True, 3.0
    drive(run, script, 3.0, 4.5)
    segs = sorted({r[SEG] for r in run.rows})
    assert segs == [1, 2]
    first_t2 = next(r[0] for r in run.rows if r[SEG] == 2)
    assert first_t2 == pytest.approx(0.0, abs=0.021)  # t restarts in the new segment
    m = run.core.metrics()
    assert [s["segment"] for s in m["segments"]] == [1, 2]
    assert m["segment"] == 2 and m["steps"] == sum(1 for r in run.rows if r[SEG] == 2)


class RoverStreams:
    """Answers SET_MESSAGE_INTERVAL like a default ArduPilot Rover (SCHED_LOOP_RATE 50:
    DENIED above 40 Hz) and streams the pose pair at what it accepted (1 Hz before)."""

    def __init__(self, run: Run, script: Script, limit_hz: float = 40.0) -> None:
        self.run, self.script, self.limit_hz = run, script, limit_hz
        self.seen = 0
        self.denied: list[tuple[int, float]] = []

    def __call__(self, t: float) -> list[Any]:
        out = []
        new, self.seen = self.run.sent[self.seen :], len(self.run.sent)
        for _, m in new:
            if m.get_type() != "COMMAND_LONG" or m.command != mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                continue
            hz = 1e6 / m.param2
            if hz > self.limit_hz:
                result = mavlink.MAV_RESULT_DENIED
                self.denied.append((int(m.param1), hz))
            else:
                result = mavlink.MAV_RESULT_ACCEPTED
                if int(m.param1) in (30, 32):
                    self.script.rate_hz = hz
            out.append(mavlink.MAVLink_command_ack_message(m.command, result, 0, 0, 255, 191))
        return out


def test_a_default_rover_denies_50_hz_the_service_takes_40_says_so_once_and_does_not_flap() -> None:
    run = make()
    script = Script(rate_hz=1.0)  # the firmware's default stream rate
    rover = RoverStreams(run, script)
    drive(run, script, 0.0, 30.0, extra=rover)
    assert rover.denied == [(32, 50.0), (30, 50.0)]  # one refusal per stream, not 236
    assert run.core.streams.planned_hz() == 40.0 and script.rate_hz == 40.0
    said = [line for line in run.logs if line.startswith(("stream LOCAL", "stream ATT"))]
    assert said == [
        "stream LOCAL_POSITION_NED: 40 Hz (asked 50 Hz; 50 Hz DENIED)",
        "stream ATTITUDE: 40 Hz (asked 50 Hz; 50 Hz DENIED)",
    ]
    texts = _reassembled([m for _, m in run.of("STATUSTEXT")])
    assert "asvpilot: stream ATTITUDE: 40 Hz (asked 50 Hz; 50 Hz DENIED)" in texts
    # tracking from the moment the pose arrives at 40 Hz, one segment, no failsafe
    assert [tr[2] for tr in run.transitions()] == ["ready", "tracking"]
    assert {r[SEG] for r in run.rows} == {1} and len(run.rows) > 25 * 40 * 0.9


def test_the_control_loop_runs_at_the_rate_the_pose_stream_delivers() -> None:
    run = make()  # control.rate_hz 50, link.stream_hz 50
    script = Script(rate_hz=1.0)
    drive(run, script, 0.0, 30.0, extra=RoverStreams(run, script))
    core = run.core
    # the loop stepped down once, to the 40 Hz the autopilot delivers, and stayed there
    assert [hz for _, hz in run.rates] == [40.0]
    assert core.period == pytest.approx(1 / 40) and core.tracker.gap_max == pytest.approx(0.125)
    assert core.stale_timeout_s() == max(core.cfg.safety.stale_timeout_s, 3 / 40)
    said = [line for line in run.logs if line.startswith("control loop")]
    assert said == ["control loop at 40 Hz, the pose rate (control.rate_hz 50)"]
    texts = _reassembled([m for _, m in run.of("STATUSTEXT")])
    assert "asvpilot: control loop at 40 Hz, the pose rate (control.rate_hz 50)" in texts
    # from the change on, one step per 40 Hz pose: dt (trajectory time) 25 ms, no pose twice
    t_change = run.rates[0][0]
    late = [r for r in run.rows if r[0] > t_change + 1.0 - 1e-9 and r[SEG] == 1]
    steps = [b[0] - a[0] for a, b in itertools.pairwise(late)]
    assert len(late) > 20 * 40 * 0.95
    assert min(steps) == pytest.approx(0.025, abs=1e-6)
    assert max(steps) == pytest.approx(0.025, abs=1e-6)
    assert core.tracker.gaps == 0
    assert [tr[2] for tr in run.transitions()] == ["ready", "tracking"]


def test_a_position_stream_that_waits_for_the_ekf_origin_is_not_stepped_down() -> None:
    # the bundled SITL with its defaults: LOCAL_POSITION_NED only after 11 s (no EKF origin
    # before). Found on it: 40 Hz, accepted while nothing arrived, was taken for a rate the
    # autopilot cannot deliver and walked down the ladder to 20 Hz.
    run = make()
    script = Script(rate_hz=1.0, lp_from=11.0)
    drive(run, script, 0.0, 30.0, extra=RoverStreams(run, script))
    assert run.core.streams.negotiator.negotiated_hz("LOCAL_POSITION_NED") == 40.0
    said = [line for line in run.logs if line.startswith(("stream LOCAL", "control loop"))]
    assert said == [
        "stream LOCAL_POSITION_NED: 40 Hz (asked 50 Hz; 50 Hz DENIED)",
        "control loop at 40 Hz, the pose rate (control.rate_hz 50)",
    ]
    assert [hz for _, hz in run.rates] == [40.0]


def test_a_rate_accepted_but_not_delivered_does_not_move_the_loop() -> None:
    run = make()
    script = Script(rate_hz=1.0)  # accepts every rate and never changes what it sends

    seen = 0

    def accepts_everything(_t: float) -> list[Any]:
        nonlocal seen
        new, seen = run.sent[seen:], len(run.sent)
        return [
            mavlink.MAVLink_command_ack_message(m.command, 0, 0, 0, 255, 191)
            for _, m in new
            if m.get_type() == "COMMAND_LONG"
        ]

    drive(run, script, 0.0, 40.0, extra=accepts_everything)
    assert run.rates == [] and run.core.period == pytest.approx(1 / 50)
    assert not [line for line in run.logs if line.startswith("control loop")]


def test_below_the_minimum_stream_rate_the_service_names_it_and_does_not_track() -> None:
    run = make()
    script = Script(rate_hz=1.0)
    drive(run, script, 0.0, 30.0, extra=RoverStreams(run, script, limit_hz=4.0))
    assert run.core.streams.planned_hz() == 2.0
    assert run.rates == []  # the loop (and its housekeeping) does not slow down to 2 Hz
    reason = run.core.safety.reason
    assert "stream LOCAL_POSITION_NED at 2 Hz, below the minimum 10 Hz" in reason
    assert "tracking" not in [tr[2] for tr in run.transitions()]
    assert sum("below the minimum 10 Hz: not tracking" in line for line in run.logs) == 2


def test_stream_requests_go_one_at_a_time_and_stop_when_the_rate_is_there() -> None:
    run = make()
    script = Script(rate_hz=5.0)  # the vehicle streams too slowly and answers nothing
    drive(run, script, 0.0, 10.0)
    reqs = [
        (t, int(m.param1), m.param2)
        for t, m in run.of("COMMAND_LONG")
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    ]
    ids = {i for _, i, _ in reqs}
    assert ids == {32, 30, 65}  # the pose pair and the RC_CHANNELS feedback
    assert all(b[0] - a[0] >= 1.5 - 1e-6 for a, b in itertools.pairwise(reqs))  # one in flight
    assert reqs[0][2] == 1e6 / 50.0
    run2 = make()
    drive(run2, Script(rate_hz=50.0), 0.0, 3.0)
    late = [
        m
        for t, m in run2.of("COMMAND_LONG", 2.5)
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and int(m.param1) in (30, 32)
    ]
    assert late == []  # at the asked rate: no more requests


def _reassembled(msgs: list[Any]) -> list[str]:
    """STATUSTEXT texts as a GCS shows them: chunks of one id joined in chunk_seq order."""
    out: list[str] = []
    open_id, parts = 0, []
    for m in msgs:
        if m.id == 0:
            out.append(m.text)
            continue
        if m.id != open_id:
            open_id, parts = m.id, []
        parts.append(m.text)
        if len(m.text) < 50:
            out.append("".join(parts))
            open_id = 0
    return out


def test_statustext_on_every_transition_and_named_values() -> None:
    run = make(config(safety={"stale_timeout_s": 0.3}))
    script = Script()
    drive(run, script, 0.0, 2.0)
    script.poses = False
    drive(run, script, 2.001, 2.6)
    texts = _reassembled([m for _, m in run.of("STATUSTEXT")])
    assert len(texts) == len(run.transitions())
    # longer than 50 characters: sent whole, in MAVLink 2 chunks (issue 21)
    assert any(
        t.startswith("asvpilot ready: vehicle heartbeat and pose received; ") and len(t) > 50
        for t in texts
    )
    assert any(t.startswith("asvpilot failsafe: pose stale") for t in texts)
    assert any(t.startswith("asvpilot tracking:") for t in texts)
    sev = [m.severity for _, m in run.of("STATUSTEXT") if "failsafe" in m.text]
    assert sev == [mavlink.MAV_SEVERITY_WARNING]
    nv = run.of("NAMED_VALUE_FLOAT")
    names = {m.name for _, m in nv}
    assert names == {"trk_err", "W_norm"}
    ts = sorted({t for t, m in nv if m.name == "trk_err"})
    assert all(b - a >= 0.5 - 1e-6 for a, b in itertools.pairwise(ts))  # 2 Hz
    assert all(math.isfinite(m.value) for _, m in nv)


def test_waiting_hint_and_ready_says_what_it_waits_for() -> None:
    run = make(config(safety={"vehicle_timeout_s": 2.0}))
    drive(run, Script(silent=lambda t: True), 0.0, 2.5)
    assert "no HEARTBEAT from sysid 1 on udp:127.0.0.1:14550" in run.core.safety.reason
    assert "asvpilot-sim sitl" in run.core.safety.reason
    assert run.stops and {code for _, code in run.stops} == {3}
    run = make()
    drive(run, Script(armed=False, mode=4), 0.0, 1.0)
    assert run.core.safety.state is ServiceState.READY
    assert run.core.safety.reason == "waiting: vehicle disarmed"
    assert run.of("RC_CHANNELS_OVERRIDE") == []  # READY sends no setpoints


def test_finish_sends_neutral_and_disarms_only_when_configured() -> None:
    for disarm in (False, True):
        run = make(config(safety={"disarm_on_exit": disarm}))
        drive(run, Script(), 0.0, 1.0)
        out = run.core.finish(1.0, "signal").messages
        types = [m.get_type() for m in out]
        assert "RC_CHANNELS_OVERRIDE" in types
        ovr = [m for m in out if m.get_type() == "RC_CHANNELS_OVERRIDE"]
        assert _neutral(ovr[-1])
        cmds = [m for m in out if m.get_type() == "COMMAND_LONG"]
        if disarm:
            assert [(c.command, c.param1) for c in cmds] == [
                (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
            ]
            assert types.index("COMMAND_LONG") > types.index("RC_CHANNELS_OVERRIDE")
        else:
            assert cmds == []
        assert run.core.safety.state is ServiceState.STOPPED


# ---------------------------------------------------------------- issue 10: trust


def _armed_run() -> tuple[Any, Script]:
    run = make(config(safety={"arm": True, "set_manual": True}))
    script = Script()
    drive(run, script, 0.0, 2.0)
    assert run.core.safety.state is ServiceState.TRACKING
    return run, script


def test_operator_disarm_latches_against_clock_jump_outage_and_reboot() -> None:
    run, script = _armed_run()
    script.armed = False
    script.next_hb = 2.0
    drive(run, script, 2.0, 4.0)
    assert run.core.vehicle.latch is Latch.LATCHED
    assert "latched" in run.core.safety.reason and "SIGUSR1" in run.core.safety.reason
    # (a) one packet with the vehicle's ids and time_boot_ms 0 (a "reboot")
    run.core.on_message(lp(0), 4.0)
    run.core.on_message(att(0), 4.0)
    drive(run, script, 4.001, 6.0)
    # (b) a 4 s radio outage
    script.silent = lambda t: 6.0 <= t < 10.0
    drive(run, script, 6.0, 12.0)
    # (c) a real reboot: silence, then the clock restarts
    script.silent = lambda t: 12.0 <= t < 14.0
    script.boot = 14.0
    drive(run, script, 12.0, 18.0)
    assert run.core.state.counters.reboots == 1
    assert run.arms(2.0) == []
    assert run.core.safety.state is not ServiceState.TRACKING
    # the operator arms from the GCS: an armed HEARTBEAT arrives on the link, which clears
    # nothing: still latched, no setpoints
    script.armed = True
    drive(run, script, 18.0, 20.0)
    assert run.core.safety.state is not ServiceState.TRACKING
    assert run.core.vehicle.latch is Latch.LATCHED
    assert all(_neutral(m) for _, m in _overrides(run, 4.0))
    # the operator's local action (SIGUSR1): tracking resumes, and nothing re-armed
    run.core.operator_resume()
    drive(run, script, 20.0, 21.0)
    assert run.core.safety.state is ServiceState.TRACKING and run.arms(2.0) == []
    assert any("operator resume (SIGUSR1): disarm latch cleared" in x for x in run.logs)


def test_an_inferred_reboot_never_re_runs_arm() -> None:
    run, script = _armed_run()  # armed in this run: the run's arming attempt is used
    script.silent = lambda t: 2.0 <= t < 3.5
    script.boot = 3.5
    script.armed = False
    drive(run, script, 2.0, 8.0)
    assert run.core.state.counters.reboots == 1
    assert run.arms(2.0) == []  # the vehicle came back disarmed: no ARM
    assert run.core.vehicle.latch is Latch.NONE
    assert run.core.safety.reason == "vehicle disarmed"
    run.core.operator_resume()  # the operator allows one more attempt
    drive(run, script, 8.0, 9.0)
    assert run.arms(8.0)[0] == pytest.approx(8.0, abs=0.021)  # a new attempt, at once


def test_arming_retries_with_backoff_shows_prearm_reasons_and_gives_up() -> None:
    run = make(config(safety={"arm": True, "set_manual": True, "arm_timeout_s": 20.0}))
    script = Script(armed=False)
    deny = mavlink.MAVLink_command_ack_message

    def autopilot(t: float) -> list[Any]:  # refuses every ARM, says why once a second
        out: list[Any] = []
        for tc, m in run.of("COMMAND_LONG", t - 1e-9):
            if tc == t and m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                out.append(deny(m.command, mavlink.MAV_RESULT_DENIED, 0, 0, 255, 191))
        if round(t * 1000) % 1000 == 500:
            out.append(mavlink.MAVLink_statustext_message(2, b"PreArm: Gyros inconsistent"))
        return out

    drive(run, script, 0.0, 40.0, extra=autopilot)
    arms = run.arms()
    gaps = [round(b - a, 3) for a, b in itertools.pairwise(arms)]
    assert gaps[:3] == [1.0, 2.0, 4.0] and set(gaps[3:]) == {4.0}  # backoff
    assert arms[-1] - arms[0] <= 20.0 + 4.0  # gave up after arm_timeout_s
    assert sum("refuses to arm: PreArm: Gyros inconsistent" in x for x in run.logs) == 1
    assert any("refused to arm for" in x and "PreArm: Gyros" in x for x in run.logs)
    assert run.arms(arms[-1] + 1e-6) == []  # never again in this run


def test_a_second_clock_on_the_pose_streams_is_a_failsafe_within_one_stale_timeout() -> None:
    run, script = _armed_run()
    stale = run.core.cfg.safety.stale_timeout_s
    t_fake = 2.0

    def fake(t: float) -> list[Any]:  # 10 Hz, 5 s ahead, 5 m off
        if t >= t_fake and round(t * 1000) % 100 == 0:
            ms = round(t * 1000) + 5000
            return [lp(ms, 6.0, -2.0), att(ms)]
        return []

    drive(run, script, 2.0, 3.0, extra=fake)
    fs = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    assert fs and fs[0][0] - t_fake <= stale
    assert "conflicting pose sources" in fs[0][3]
    assert all(_neutral(m) for _, m in _overrides(run, fs[0][0]))


def test_an_interleaved_pose_stream_with_a_plausible_clock_is_a_failsafe() -> None:
    """A second pose stream whose clock never goes back (genuine + 10 ms) but whose position
    is 5 m off: the values go back and forth, whatever the clocks and sequence numbers."""
    run, script = _armed_run()

    def fake(t: float) -> list[Any]:  # right after every genuine pose (50 Hz)
        if round(t * 1000) % 20 == 1:
            ms = round(t * 1000) + 9
            return [lp(ms, 6.0, -2.0), att(ms)]
        return []

    drive(run, script, 2.0, 3.0, extra=fake)
    fs = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    assert fs and fs[0][0] - 2.0 <= run.core.cfg.safety.stale_timeout_s
    assert "conflicting pose sources" in fs[0][3]
    assert all(abs(r[1] - 6.0) > 1.0 for r in run.rows)  # never tracked the fake position


def test_heartbeats_that_do_not_describe_a_vehicle_are_ignored() -> None:
    run, script = _armed_run()

    def fake_gcs(t: float) -> list[Any]:
        if round(t * 1000) % 500 == 0:
            return [
                heartbeat(False, 4, mav_type=mavlink.MAV_TYPE_GCS),
                heartbeat(False, 4, autopilot=mavlink.MAV_AUTOPILOT_INVALID),
            ]
        return []

    drive(run, script, 2.0, 4.0, extra=fake_gcs)
    assert run.core.safety.state is ServiceState.TRACKING
    assert run.core.rejected["heartbeat not from a vehicle"] >= 8


def test_acks_count_only_when_addressed_to_us_for_commands_we_sent() -> None:
    run = make()
    core = run.core
    ack = mavlink.MAVLink_command_ack_message
    core.on_message(ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 4, 0, 0, 200, 1), 0.0)
    core.on_message(ack(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 4, 0, 0, 255, 191), 0.0)
    for result in range(10_000):  # bounded keys whatever the results are
        core.on_message(ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, result % 256, 0, 0, 255, 1), 0)
    assert core.rejected["ack addressed to another system"] == 1
    assert core.rejected["ack for a command we did not send"] == 10_001
    core.commands.send(0.0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 2e4)
    for result in range(10_000):
        core.on_message(ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, result % 256, 0, 0, 255, 1), 0)
    assert len(core.rejected) <= 2 + 11


def test_time_boot_ms_wrap_is_time_going_on() -> None:
    run = make(config(control={"schedule": "on_state"}))
    script = Script(ms_offset=(1 << 32) - 1500)
    drive(run, script, 0.0, 4.0)
    assert run.core.state.counters.reboots == 0
    assert [tr[2] for tr in run.transitions()] == ["ready", "tracking"]
    ts = [r[0] for r in run.rows]
    assert all(0 < b - a < 0.03 for a, b in itertools.pairwise(ts))


def test_vehicle_ignoring_setpoints_is_a_failsafe_after_the_timeout() -> None:
    run, script = _armed_run()
    timeout = run.core.cfg.safety.ignored_timeout_s

    def rc_channels(t: float) -> list[Any]:  # the vehicle applies nothing: 1500 everywhere
        if round(t * 1000) % 200 == 0:
            return [mavlink.MAVLink_rc_channels_message(0, 18, *([1500] * 18), 255)]
        return []

    run2, script2 = _armed_run()
    drive(run, script, 2.0, 4.0, extra=rc_channels)
    fs = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    assert fs and "vehicle ignores setpoints" in fs[0][3]
    assert timeout < fs[0][0] - 2.0 <= timeout + 0.25

    def echo(t: float) -> list[Any]:  # the vehicle applies what it got
        if round(t * 1000) % 200 == 0 and run2.of("RC_CHANNELS_OVERRIDE"):
            m = run2.of("RC_CHANNELS_OVERRIDE")[-1][1]
            ch = [m.chan1_raw, m.chan2_raw, m.chan3_raw, m.chan4_raw] + [1500] * 14
            return [mavlink.MAVLink_rc_channels_message(0, 18, *ch, 255)]
        return []

    drive(run2, script2, 2.0, 4.0, extra=echo)
    assert run2.core.safety.state is ServiceState.TRACKING


def test_policy_is_a_pure_function_of_its_inputs() -> None:
    ok = PolicyInputs(
        heartbeat_age_s=0.1,
        heartbeat_timeout_s=3.0,
        pose_complete=True,
        pose_age_s=0.01,
        stale_timeout_s=0.5,
        armed=True,
    )
    T, F, R, W = (
        ServiceState.TRACKING,
        ServiceState.FAILSAFE,
        ServiceState.READY,
        ServiceState.WAITING_FOR_VEHICLE,
    )
    import dataclasses as dc

    def d(state: ServiceState, i: PolicyInputs) -> tuple[ServiceState, str]:
        out = decide(state, i)
        return out.state, out.reason

    assert d(R, ok) == (T, "vehicle armed and ready")
    assert d(T, ok) == (T, "")
    assert d(T, dc.replace(ok, pose_age_s=0.6)) == (F, "pose stale (0.60 s)")
    assert d(T, dc.replace(ok, fault="fault: x")) == (F, "fault: x")
    assert d(F, ok) == (T, "cause cleared")
    assert d(F, dc.replace(ok, heartbeat_age_s=31.0))[0] is W
    assert d(R, dc.replace(ok, armed=False)) == (R, "waiting: vehicle disarmed")
    assert d(W, dc.replace(ok, heartbeat_age_s=None, link_hint="hint"))[1].endswith("hint")
    assert d(W, ok)[0] is R


def test_the_policy_decides_exit_fresh_start_and_start_up_commands() -> None:
    """The rules that used to live outside ``decide``: exit 3 on no vehicle, the fresh-start
    rule, and when the start-up commands run."""
    import dataclasses as dc

    _, F, R, W = (
        ServiceState.TRACKING,
        ServiceState.FAILSAFE,
        ServiceState.READY,
        ServiceState.WAITING_FOR_VEHICLE,
    )
    none = PolicyInputs(
        heartbeat_age_s=None,
        heartbeat_timeout_s=3.0,
        pose_complete=False,
        pose_age_s=math.inf,
        stale_timeout_s=0.5,
        armed=False,
        vehicle_timeout_s=30.0,
    )
    assert decide(W, dc.replace(none, since_start_s=29.9)).exit_code is None
    assert decide(W, dc.replace(none, since_start_s=30.1)).exit_code == 3
    ok = dc.replace(none, heartbeat_age_s=0.1, pose_complete=True, pose_age_s=0.01, armed=True)
    assert decide(R, ok).fresh_start
    assert decide(F, ok).fresh_start
    assert not decide(F, dc.replace(ok, restart_on_resume=False)).fresh_start
    disarmed = dc.replace(ok, armed=False, wants_arm=True, wants_mode=True)
    assert decide(R, disarmed).arm and decide(R, disarmed).set_mode
    assert not decide(F, disarmed).set_mode  # a failsafe does not re-run MANUAL ...
    assert decide(F, disarmed).arm  # ARM only while the run's attempt is available
    assert not decide(F, dc.replace(disarmed, pose_age_s=0.6)).arm  # (and arming is all
    # that tracking waits for)
    used = dc.replace(disarmed, wants_arm=False, vehicle_restarted=True)
    rebooted = decide(F, used)  # after a reboot: the vehicle was armed, the attempt is used
    assert rebooted.set_mode and not rebooted.arm
    assert not decide(R, dc.replace(disarmed, disarm_latched=True)).arm
    gone = dc.replace(disarmed, vehicle_restarted=True, heartbeat_age_s=5.0)
    assert not decide(F, gone).arm  # not while the vehicle is away


@pytest.mark.parametrize("phase_ms", [0.0, 3.0, 7.5, 12.0, 19.5])
def test_phase_lock_puts_ticks_just_after_the_pose_arrivals_whatever_the_start_phase(
    phase_ms: float,
) -> None:
    """Poses every 20 ms at ``phase_ms`` after the tick grid, with 0-1 ms arrival jitter:
    the estimator's tick phase makes the pose used at a tick 0.5-1.5 ms old (p90)."""
    import random

    from asvpilot.service.scheduler import PhaseEstimator

    rng = random.Random(int(phase_ms * 10))
    period, margin, anchor = 0.02, 0.0005, 1000.0
    est = PhaseEstimator()
    arrivals = [anchor + k * period + phase_ms / 1e3 + rng.uniform(0, 0.001) for k in range(60)]
    for t in arrivals[:50]:
        est.add(t)
    target = est.target(anchor, period, margin)
    assert target is not None
    ages = []
    for k in range(50, 60):  # ticks on the new grid, each using the latest arrival before it
        tick = anchor + target + (k + (1 if target < (phase_ms / 1e3) % period else 0)) * period
        latest = max(t for t in arrivals if t <= tick)
        ages.append(tick - latest)
    ages.sort()
    assert ages[int(0.9 * len(ages)) - 1] <= margin + 0.001 + 1e-6
    assert min(ages) >= 0.0


def test_a_lone_straggler_from_a_loaded_link_is_dropped_not_a_conflict() -> None:
    run, script = _armed_run()
    drive(run, script, 2.0, 2.5)
    for _ in range(3):  # a burst of three pairs delayed by 0.7 s, as seen under load
        run.core.on_message(lp(1800), 2.5)
        run.core.on_message(att(1800), 2.5)
    drive(run, script, 2.501, 4.0)
    assert run.core.safety.state is ServiceState.TRACKING
    assert [tr[2] for tr in run.transitions()] == ["ready", "tracking"]
    assert run.core.state.counters.rejected["attitude: time_boot_ms jumped back (second clock)"]


def test_an_interleaved_fake_source_behind_in_time_is_a_failsafe() -> None:
    run, script = _armed_run()

    def fake(t: float) -> list[Any]:  # 10 Hz, 3 s behind, 5 m off
        if round(t * 1000) % 100 == 50:
            ms = round(t * 1000) - 3000
            return [lp(ms, 6.0, -2.0), att(ms)]
        return []

    drive(run, script, 2.0, 3.0, extra=fake)
    fs = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    assert fs and fs[0][0] - 2.0 <= run.core.cfg.safety.stale_timeout_s
    assert "back and forth" in fs[0][3]
    # the fake poses never reached the controller
    assert all(abs(r[1] - 6.0) > 1.0 for r in run.rows)


def test_with_an_allocation_the_controller_sees_the_delivered_tau() -> None:
    """encoder.allocation: the controller clips through the allocation model, so the tau it
    reports (and learns from) is what the autopilot's mixer delivers, with the clipped axes
    flagged; without one it is the plain box."""
    from asvpilot.allocation import AllocationConfig

    alloc = AllocationConfig(force_max=(8.1, 8.1, 4.3), curve_quadratic=1.0, reverse_ratio=1.1)
    run = make(config(safety={"arm": True, "set_manual": True}, encoder={"allocation": alloc}))
    script = Script(pose=(-5.0, -7.0, 0.8))  # far from the circle: large, mixed commands
    drive(run, script, 0.0, 3.0)
    assert run.core.safety.state is ServiceState.TRACKING
    rep, u = run.core.tracker.last_report, run.core.tracker.last_tau_norm
    assert rep is not None
    assert rep.tau == pytest.approx(run.core.tracker.encoder.delivered(u), abs=1e-6)
    assert any(rep.saturated)
    box = make(config(safety={"arm": True, "set_manual": True}))
    drive(box, Script(pose=(-5.0, -7.0, 0.8)), 0.0, 3.0)
    assert box.core.tracker.delivered_limits is None
    assert run.core.tracker.delivered_limits is not None


def _state_lines(logs: list[str]) -> list[str]:
    states = ("state ", "waiting-for-vehicle:", "ready:", "failsafe:", "tracking:")
    return [line for line in logs if line.startswith(states)]


def test_a_2_s_pose_outage_is_two_state_lines_enter_and_leave() -> None:
    """Issue 21: 77 "failsafe: pose stale (0.52 s)", "(0.54 s)", ... lines for a 2 s outage."""
    run = make()
    script = Script(silent=lambda t: 5.0 <= t < 7.0)
    drive(run, script, 0.0, 5.0)
    before = len(run.logs)
    drive(run, script, 5.0, 12.0)
    lines = _state_lines(run.logs[before:])
    assert len(lines) == 2, lines
    assert lines[0].startswith("state tracking -> failsafe: pose stale")
    assert lines[1].startswith("state failsafe -> tracking: cause cleared")
    texts = _reassembled([m for t, m in run.of("STATUSTEXT") if t >= 5.0])
    assert len(texts) == 2  # the GCS hears the same two


def test_a_45_s_vehicle_loss_is_at_most_5_state_lines_with_summaries() -> None:
    """Issue 21: 554 "vehicle heartbeat lost (3.1 s)", "(3.2 s)", ... lines in 45 s."""
    run = make(config(safety={"vehicle_timeout_s": 120.0}))
    script = Script(silent=lambda t: t >= 5.0)
    drive(run, script, 0.0, 5.0)
    before = len(run.logs)
    drive(run, script, 5.0, 50.0)
    lines = _state_lines(run.logs[before:])
    assert 2 <= len(lines) <= 5, lines
    assert any("for 10 s" in line for line in lines)  # a summary while the cause lasts
    assert any("-> waiting-for-vehicle" in line for line in lines)


def test_tracking_waits_until_both_pose_streams_come_fast_enough() -> None:
    """Found by the loopback test: LOCAL_POSITION_NED at 40 Hz while ATTITUDE was still at
    its 1 Hz default started tracking, and the pair went stale (a second segment)."""
    run = make()
    core = run.core
    core.streams.rates.hit("LOCAL_POSITION_NED", 0.0)
    core.streams.rates.hit("LOCAL_POSITION_NED", 0.025)  # 40 Hz
    core.streams.rates.hit("ATTITUDE", 0.0)
    core.streams.rates.hit("ATTITUDE", 1.0)  # 1 Hz
    assert (
        core.streams.below_minimum() == "waiting for the ATTITUDE rate: 1.0 Hz so far, asking 50 Hz"
    )


def test_attitude_without_position_says_it_waits_for_the_position_estimate() -> None:
    """ArduPilot sends LOCAL_POSITION_NED only once its EKF has an origin (issue 21)."""
    run = make()
    for k in range(100):  # 2 s: heartbeats and attitude, no position
        t = k * 0.02
        if k % 50 == 0:
            run.note(t, run.core.on_message(heartbeat(), t))
        run.note(t, run.core.on_message(att(round(t * 1000)), t))
        run.note(t, run.core.tick(t))
    reason = run.core.safety.reason
    assert "waiting for the autopilot's position estimate" in reason
    assert "LOCAL_POSITION_NED does not" in reason
    assert sum("position estimate" in line for line in run.logs) == 1  # said once


# --- diagnosis hints (issue 21) ----------------------------------------------------------


def _signed(msgs: list[Any]) -> list[Any]:
    for m in msgs:
        m._signed = True  # as pymavlink marks a packet that carried a signature
    return msgs


def test_a_signing_vehicle_and_an_unsigned_service_says_so_instead_of_just_disarmed() -> None:
    run = make(config(safety={"arm": True}))
    script = Script(armed=False)  # our ARM never lands: the vehicle rejects unsigned packets
    drive(run, script, 0.0, 3.0, extra=lambda t: [])
    plain = run.core.safety.reason
    assert plain.endswith("vehicle disarmed")  # unsigned vehicle: no signing hint
    run = make(config(safety={"arm": True}))
    script2 = Script(armed=False)
    orig = script2.due
    script2.due = lambda t: _signed(orig(t))  # type: ignore[method-assign]
    drive(run, script2, 0.0, 3.0)
    reason = run.core.safety.reason
    assert "the vehicle signs its packets and the service does not" in reason
    assert "link.signing_key_file" in reason


def test_a_signing_service_and_an_unsigned_vehicle_names_the_rejected_packets() -> None:
    run = make(config(link={"signing_key_file": "key.bin"}))
    run.core.diagnosis.unsigned_rejected = lambda: 42  # what the endpoint's signature check refused
    drive(run, Script(silent=lambda t: True), 0.0, 1.0)
    reason = run.core.safety.reason
    assert "no HEARTBEAT from sysid 1" in reason
    assert "42 packets with sysid 1's ids were unsigned or signed with another key" in reason


def test_a_gcs_sysid_the_autopilot_does_not_take_overrides_from_blocks_tracking() -> None:
    run = make()
    script = Script()

    def params(t: float) -> list[Any]:
        reqs = [m for tt, m in run.sent if m.get_type() == "PARAM_REQUEST_READ" and tt <= t]
        if reqs and not hasattr(params, "done"):
            params.done = True  # type: ignore[attr-defined]
            return [mavlink.MAVLink_param_value_message(b"SYSID_MYGCS", 42.0, 2, 20, 5)]
        return []

    drive(run, script, 0.0, 3.0, extra=params)
    names = {m.param_id for _, m in run.of("PARAM_REQUEST_READ")}
    assert names == {"MAV_GCS_SYSID", "SYSID_MYGCS"}  # current name and the older one
    reason = run.core.safety.reason
    assert "takes setpoints only from sysid 42 (SYSID_MYGCS), the service is sysid 255" in reason
    assert "tracking" not in [tr[2] for tr in run.transitions()]
    assert run.of("RC_CHANNELS_OVERRIDE") == []  # nothing sent that would be ignored
