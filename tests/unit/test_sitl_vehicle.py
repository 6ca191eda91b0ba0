"""The SITL vehicle's message handling, without sockets (a capturing link)."""

from __future__ import annotations

import struct
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.clock import ManualClock
from asvpilot_sim.sitl.params import FAST_BOOT
from asvpilot_sim.sitl.plantfile import load_sitl_file
from asvpilot_sim.sitl.vehicle import MODE_HOLD, SitlLink, SitlVehicle

IGN = 65535


class Capture:
    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.rx = MavCodec(sysid=255, compid=190)

    def __call__(self, data: bytes) -> bool:
        self.sent.append(data)
        return True

    def messages(self) -> list[Any]:
        out = []
        for d in self.sent:
            out += self.rx.feed(d, datagram=True)
        self.sent.clear()
        return out


def _vehicle(
    clock: ManualClock | None = None, **params: float
) -> tuple[SitlVehicle, SitlLink, Capture, MavCodec]:
    cfg = load_sitl_file(None)
    v = SitlVehicle(
        build_plant(cfg),
        cfg.sitl,
        (8.0, 4.0, 2.5),
        log=lambda s: None,
        clock=clock or ManualClock(),
        params=FAST_BOOT,
    )
    cap = Capture()
    link = SitlLink("test", MavCodec(sysid=1, compid=1), cap)
    v.add_link(link)
    for k, val in params.items():
        assert v.params.set(k, val) is None
    return v, link, cap, MavCodec(sysid=255, compid=190)


def _deliver(v: SitlVehicle, link: SitlLink, gcs: MavCodec, msg: Any, t: float = 0.0) -> None:
    for m in link.codec.feed(gcs.pack(msg), datagram=True):
        v.on_message(link, m, t)


def _arm(v: SitlVehicle, link: SitlLink, gcs: MavCodec) -> None:
    _deliver(v, link, gcs, mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert v.armed


def test_rc_override_mapping_and_ignore_release() -> None:
    v, link, _cap, gcs = _vehicle()
    _arm(v, link, gcs)
    # throttle ch3 = surge, lateral ch4 = sway, steering ch1 = yaw
    _deliver(
        v,
        link,
        gcs,
        mavlink.MAVLink_rc_channels_override_message(
            1, 1, 1250, IGN, 2000, 1750, IGN, IGN, IGN, IGN
        ),
    )
    assert v.tau() == pytest.approx((8.0, 2.0, -1.25))
    _deliver(
        v,
        link,
        gcs,
        mavlink.MAVLink_rc_channels_override_message(1, 1, IGN, IGN, 1500, IGN, IGN, IGN, IGN, IGN),
    )  # only surge changes
    assert v.tau() == pytest.approx((0.0, 2.0, -1.25))
    _deliver(
        v,
        link,
        gcs,
        mavlink.MAVLink_rc_channels_override_message(1, 1, 0, IGN, IGN, 0, IGN, IGN, IGN, IGN),
    )  # release -> neutral
    assert v.tau() == pytest.approx((0.0, 0.0, 0.0))


def test_rc_override_remapped_to_high_channel() -> None:
    v, link, _cap, gcs = _vehicle(RCMAP_THROTTLE=10)
    _arm(v, link, gcs)
    chans = [IGN] * 8 + [0] * 10
    chans[9] = 1900  # channel 10
    _deliver(v, link, gcs, mavlink.MAVLink_rc_channels_override_message(1, 1, *chans))
    assert v.tau()[0] == pytest.approx(0.8 * 8.0)
    chans[9] = 0  # 0 on ch9-18 means "ignore"
    _deliver(v, link, gcs, mavlink.MAVLink_rc_channels_override_message(1, 1, *chans))
    assert v.tau()[0] == pytest.approx(0.8 * 8.0)


def test_rc_override_needs_manual_armed_and_gcs_sysid() -> None:
    v, link, _cap, gcs = _vehicle()
    sp = mavlink.MAVLink_rc_channels_override_message(1, 1, IGN, IGN, 2000, IGN, IGN, IGN, IGN, IGN)
    _deliver(v, link, gcs, sp)
    assert v.counters.rejected == {"rc_override: disarmed": 1}
    _arm(v, link, gcs)
    _deliver(v, link, MavCodec(sysid=42, compid=1), sp)
    assert v.counters.rejected["rc_override: not from MAV_GCS_SYSID"] == 1
    v.set_mode(MODE_HOLD, "test")
    _deliver(v, link, gcs, sp)
    assert v.counters.rejected["rc_override: not in MANUAL"] == 1
    assert v.tau() == (0.0, 0.0, 0.0)


def test_manual_control_spec_axes() -> None:
    v, link, _cap, gcs = _vehicle()
    _arm(v, link, gcs)
    _deliver(v, link, gcs, mavlink.MAVLink_manual_control_message(1, 500, -1000, 0, 250, 0))
    assert v.tau() == pytest.approx((4.0, -4.0, 0.625))
    _deliver(v, link, gcs, mavlink.MAVLink_manual_control_message(1, 32767, 32767, 0, -1000, 0))
    assert v.tau() == pytest.approx((4.0, -4.0, -2.5))  # INT16_MAX leaves an axis unchanged


def test_actuator_control_slots() -> None:
    v, link, _cap, gcs = _vehicle(ASV_ACT_SWAY=5)
    _arm(v, link, gcs)
    controls = [0.0] * 8
    controls[3], controls[5], controls[2] = 0.25, -0.5, 1.5
    _deliver(
        v, link, gcs, mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, controls)
    )
    assert v.tau() == pytest.approx((2.0, -2.0, 2.5))


@pytest.mark.parametrize("action", [1, 2])  # ArduPilot Rover: 1 RTL, 2 Hold (the SITL holds)
def test_failsafe_after_timeout_and_recovery(action: int) -> None:
    v, link, cap, gcs = _vehicle(RC_OVERRIDE_TIME=0.5, FS_ACTION=action)
    _arm(v, link, gcs)
    sp = mavlink.MAVLink_rc_channels_override_message(1, 1, IGN, IGN, 1800, IGN, IGN, IGN, IGN, IGN)
    _deliver(v, link, gcs, sp, t=10.0)
    v.tick(10.4)
    assert not v.in_failsafe and v.tau()[0] > 0
    v.tick(10.6)
    assert v.in_failsafe and v.tau() == (0.0, 0.0, 0.0) and v.counters.failsafes == 1
    assert v.mode == MODE_HOLD  # FS_ACTION >= 1
    texts = [m.text for m in cap.messages() if m.get_type() == "STATUSTEXT"]
    assert any("Failsafe: no setpoint for 0.5 s" in t for t in texts)


def test_ftp_gets_a_nak() -> None:
    v, link, cap, gcs = _vehicle()
    payload = bytearray(251)
    struct.pack_into("<HBBBBBBI", payload, 0, 7, 0, 3, 0, 0, 0, 0, 0)  # seq 7, ListDirectory
    _deliver(v, link, gcs, mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload)))
    ftp = [m for m in cap.messages() if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    assert len(ftp) == 1
    seq, _session, opcode, size, req = struct.unpack_from("<HBBBB", bytes(ftp[0].payload), 0)
    assert (seq, opcode, size, req) == (8, 129, 1, 3)


def test_param_validation() -> None:
    v, *_ = _vehicle()
    assert v.params.set("SYSID_THISMAV", 3) == "SYSID_THISMAV is read-only"
    assert "integer" in (v.params.set("RCMAP_ROLL", 1.5) or "")
    assert "already carries" in (v.params.set("RCMAP_ROLL", 3) or "")
    assert v.params.set("ASV_FMAX_X", 10.0) is None and v.force_max[0] == 10.0


def test_timesync_answered() -> None:
    v, link, cap, gcs = _vehicle()
    _deliver(v, link, gcs, mavlink.MAVLink_timesync_message(0, 123456789))
    (ts,) = [m for m in cap.messages() if m.get_type() == "TIMESYNC"]
    assert ts.ts1 == 123456789 and ts.tc1 > 0
    _deliver(v, link, gcs, mavlink.MAVLink_timesync_message(5, 1))  # a reply: not answered
    assert not [m for m in cap.messages() if m.get_type() == "TIMESYNC"]


# ---------------------------------------------------------------- trust on the link (issue 10)


def _cmd(gcs_cmd: int, p1: float, p2: float = 0.0) -> Any:
    return mavlink.MAVLink_command_long_message(1, 1, gcs_cmd, 0, p1, p2, 0, 0, 0, 0, 0)


def _acks(cap: Capture) -> list[int]:
    return [m.result for m in cap.messages() if m.get_type() == "COMMAND_ACK"]


@pytest.mark.parametrize("p1", [0.7, 2.0, 1e6, -1.0, 0.5, 1.0000001, 1e-6])
def test_arm_disarm_takes_exactly_1_and_0(p1: float) -> None:
    """ArduPilot (GCS_Common): is_equal(param1, 1) arms, is_zero(param1) disarms, else
    MAV_RESULT_UNSUPPORTED and nothing changes."""
    v, link, cap, gcs = _vehicle()
    _deliver(v, link, gcs, _cmd(400, p1))
    assert not v.armed and _acks(cap) == [mavlink.MAV_RESULT_UNSUPPORTED]
    _arm(v, link, gcs)
    cap.messages()
    _deliver(v, link, gcs, _cmd(400, p1))  # not a disarm either
    assert v.armed and _acks(cap) == [mavlink.MAV_RESULT_UNSUPPORTED]
    assert v.counters.rejected["arm: param1 not 0 or 1"] == 2
    _deliver(v, link, gcs, _cmd(400, -0.0))
    assert not v.armed and _acks(cap) == [mavlink.MAV_RESULT_ACCEPTED]


def _param_values(cap: Capture) -> int:
    return sum(1 for m in cap.messages() if m.get_type() == "PARAM_VALUE")


def test_param_request_list_is_rate_limited_per_link() -> None:
    clock = ManualClock()
    v, link, cap, gcs = _vehicle(clock)
    n = len(v.params)
    req = mavlink.MAVLink_param_request_list_message(1, 1)
    data = b"".join(gcs.pack(req) for _ in range(100))  # a flood in one datagram
    for m in link.codec.feed(data, datagram=True):
        v.on_message(link, m, 0.0)
    assert _param_values(cap) == n  # one list, not 100
    assert v.counters.rejected["param_request_list: rate limited"] == 99
    clock.now += 0.5
    v.tick(0.5, streams=False)
    assert _param_values(cap) == 0  # still within the interval
    clock.now += 0.5
    v.tick(1.0, streams=False)
    assert _param_values(cap) == n  # the requests in between get one more list
    clock.now += 5.0
    v.tick(6.0, streams=False)
    assert _param_values(cap) == 0  # and nothing after that
    _deliver(v, link, gcs, req)
    assert _param_values(cap) == n  # a request after the interval is answered at once


def test_param_list_limit_is_per_link() -> None:
    v, link, cap, gcs = _vehicle()
    cap2 = Capture()
    link2 = SitlLink("second", MavCodec(sysid=1, compid=1), cap2)
    v.add_link(link2)
    req = mavlink.MAVLink_param_request_list_message(1, 1)
    _deliver(v, link, gcs, req)
    _deliver(v, link2, MavCodec(sysid=255, compid=190), req)
    assert _param_values(cap) == len(v.params) == _param_values(cap2)


def test_rejection_keys_come_from_a_bounded_set() -> None:
    from asvpilot_sim.sitl.status import MAX_OTHER_REASONS, REJECT_REASONS

    v, link, _cap, gcs = _vehicle()
    _arm(v, link, gcs)
    for mode in range(16, 3016):  # distinct unknown modes
        _deliver(v, link, gcs, mavlink.MAVLink_set_mode_message(1, 1, mode))
    sp = mavlink.MAVLink_rc_channels_override_message(1, 1, IGN, IGN, 1800, IGN, IGN, IGN, IGN, IGN)
    for sysid in range(1, 255):  # every stranger's sysid
        _deliver(v, link, MavCodec(sysid=sysid, compid=1), sp)
    for target in range(2, 256):
        sp.target_system = target
        _deliver(v, link, gcs, sp)
    for group in range(1, 256):
        _deliver(
            v,
            link,
            gcs,
            mavlink.MAVLink_set_actuator_control_target_message(0, group, 1, 1, [0] * 8),
        )
    for cmd in range(1000, 1500):  # unknown commands
        _deliver(v, link, gcs, _cmd(cmd, 0.0))
    assert set(v.counters.rejected) <= REJECT_REASONS
    assert v.counters.rejected["set_mode: unknown mode"] == 3000
    assert v.counters.rejected["rc_override: not from MAV_GCS_SYSID"] == 254
    assert v.counters.rejected["rc_override: not addressed to us"] == 254
    assert v.counters.rejected["command: unsupported"] == 500
    for i in range(1000):  # reasons from elsewhere (the runner's handler errors)
        v.counters.reject(f"handler error: E{i}")
    others = set(v.counters.rejected) - REJECT_REASONS
    assert len(others) == MAX_OTHER_REASONS + 1 and "other" in others
    assert v.counters.rejected["other"] == 1000 - MAX_OTHER_REASONS


def _latest(cap: Capture, mtype: str) -> Any:
    found = [m for m in cap.messages() if m.get_type() == mtype]
    return found[-1] if found else None


def _rc_and_servo(v: SitlVehicle, t: float) -> tuple[list[int], list[int]]:
    rc = v.message_for(mavlink.MAVLINK_MSG_ID_RC_CHANNELS, t)
    servo = v.message_for(mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, t)
    return (
        [getattr(rc, f"chan{i}_raw") for i in range(1, 19)],
        [getattr(servo, f"servo{i}_raw") for i in range(1, 17)],
    )


def test_rc_channels_and_servo_outputs_show_what_is_applied() -> None:
    v, link, _cap, gcs = _vehicle(RC_OVERRIDE_TIME=0.5)
    _arm(v, link, gcs)
    rc, servo = _rc_and_servo(v, 0.0)
    assert rc == [0] * 18 and servo[2] == servo[0] == servo[3] == 1500  # no input, neutral
    # throttle ch3 = surge, steering ch1 = yaw, lateral ch4 = sway, ch7 = something else
    sp = mavlink.MAVLink_rc_channels_override_message(
        1, 1, 1400, IGN, 1800, 1600, IGN, IGN, 1900, 0
    )
    _deliver(v, link, gcs, sp, t=1.0)
    rc, servo = _rc_and_servo(v, 1.0)
    assert rc[:8] == [1400, 0, 1800, 1600, 0, 0, 1900, 0]
    assert (servo[2], servo[3], servo[0]) == (1800, 1600, 1400)
    # the vehicle stops listening to us: what we send is no longer what it shows
    assert v.params.set("SYSID_MYGCS", 254) is None
    sp2 = mavlink.MAVLink_rc_channels_override_message(
        1, 1, 1500, IGN, 1200, 1500, IGN, IGN, IGN, IGN
    )
    _deliver(v, link, gcs, sp2, t=1.2)
    rc, servo = _rc_and_servo(v, 1.2)
    assert rc[2] == 1800 and servo[2] == 1800  # not the 1200 that was sent
    v.tick(1.6, streams=False)  # RC_OVERRIDE_TIME after the last accepted override
    rc, servo = _rc_and_servo(v, 1.6)
    assert v.in_failsafe and rc == [0] * 18 and servo[2] == 1500
    # disarmed: outputs neutral even when an input was accepted before
    assert v.params.set("SYSID_MYGCS", 255) is None
    _deliver(v, link, gcs, sp, t=2.0)
    assert _rc_and_servo(v, 2.0)[1][2] == 1800
    _deliver(v, link, gcs, _cmd(400, 0.0))
    assert _rc_and_servo(v, 2.0) == ([0] * 18, _rc_and_servo(v, 2.0)[1])
    assert _rc_and_servo(v, 2.0)[1][2] == 1500


def test_servo_outputs_follow_manual_control_too() -> None:
    v, link, _cap, gcs = _vehicle()
    _arm(v, link, gcs)
    _deliver(v, link, gcs, mavlink.MAVLink_manual_control_message(1, 500, -1000, 0, 250, 0))
    _rc, servo = _rc_and_servo(v, 0.0)
    assert (servo[2], servo[3], servo[0]) == (1750, 1000, 1625)


def test_rc_streams_are_settable_per_link() -> None:
    v, link, cap, gcs = _vehicle()
    _deliver(v, link, gcs, _cmd(511, mavlink.MAVLINK_MSG_ID_RC_CHANNELS, 100_000))  # 10 Hz
    assert _acks(cap) == [mavlink.MAV_RESULT_ACCEPTED]
    for k in range(101):
        v.tick(k * 0.01)
    kinds = [m.get_type() for m in cap.messages()]
    assert 10 <= kinds.count("RC_CHANNELS") <= 11
    assert 1 <= kinds.count("SERVO_OUTPUT_RAW") <= 2  # the 1 Hz default
    req = mavlink.MAVLink_request_data_stream_message(
        1, 1, mavlink.MAV_DATA_STREAM_RC_CHANNELS, 5, 1
    )
    _deliver(v, link, gcs, req, t=1.0)
    for k in range(101, 201):
        v.tick(k * 0.01)
    kinds = [m.get_type() for m in cap.messages()]
    assert 5 <= kinds.count("RC_CHANNELS") <= 6 and 5 <= kinds.count("SERVO_OUTPUT_RAW") <= 6


def test_sys_status_reads_healthy_in_mavproxy_terms() -> None:
    """MAVProxy's fence module says "fence breach" when the GEOFENCE health bit is clear;
    its console shows each sensor green only when present, enabled and healthy."""
    v, *_ = _vehicle()
    m = v.message_for(mavlink.MAVLINK_MSG_ID_SYS_STATUS, 0.0)
    present, enabled, health = (
        m.onboard_control_sensors_present,
        m.onboard_control_sensors_enabled,
        m.onboard_control_sensors_health,
    )
    assert health & mavlink.MAV_SYS_STATUS_GEOFENCE
    assert not present & mavlink.MAV_SYS_STATUS_GEOFENCE  # no fence: not "fence enabled"
    assert present == enabled and health & present == present
    for bits in (
        mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL | mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO,
        mavlink.MAV_SYS_STATUS_AHRS,
        mavlink.MAV_SYS_STATUS_PREARM_CHECK,
        mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,  # clear reads as "safety on"
    ):
        assert present & bits == bits
    assert m.errors_count1 == m.errors_count2 == 0 and 0 <= m.drop_rate_comm <= 10000


def test_start_line_names_the_plant(tmp_path: Any) -> None:
    assert load_sitl_file(None).name == "cybership2"
    f = tmp_path / "harbour.yaml"
    f.write_text("plant: {mass_scale: 1.0}\n")
    assert load_sitl_file(f).name == "harbour"


# ---------------------------------------------------------------- what is applied, every path


def test_manual_control_shows_as_rc_input_and_servo_outputs_like_ardupilot() -> None:
    """ArduPilot turns MANUAL_CONTROL into RC overrides: RC_CHANNELS shows the axes it set on
    their RCMAP channels; SERVO_OUTPUT_RAW what is applied; a refused one changes neither."""
    v, link, _cap, gcs = _vehicle(RC_OVERRIDE_TIME=0.5)
    _arm(v, link, gcs)
    _deliver(v, link, gcs, mavlink.MAVLink_manual_control_message(1, 500, 32767, 0, -250, 0))
    rc, servo = _rc_and_servo(v, 0.0)
    assert (rc[2], rc[3], rc[0]) == (1750, 0, 1375)  # sway left alone (INT16_MAX)
    assert (servo[2], servo[3], servo[0]) == (1750, 1500, 1375)
    assert v.params.set("MAV_GCS_SYSID", 254) is None  # the service is no longer obeyed
    _deliver(v, link, gcs, mavlink.MAVLink_manual_control_message(1, -1000, 0, 0, 0, 0), t=0.1)
    rc, servo = _rc_and_servo(v, 0.1)
    assert rc[2] == 1750 and servo[2] == 1750  # not the 1000 that was sent
    v.tick(0.7, streams=False)
    rc, servo = _rc_and_servo(v, 0.7)
    assert v.in_failsafe and rc == [0] * 18 and servo[2] == 1500


def test_actuator_control_shows_in_servo_outputs_only() -> None:
    v, link, _cap, gcs = _vehicle()
    _arm(v, link, gcs)
    controls = [0.0] * 8
    controls[3], controls[4], controls[2] = 0.5, -0.5, 1.0  # surge, sway, yaw slots
    _deliver(
        v, link, gcs, mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, controls)
    )
    rc, servo = _rc_and_servo(v, 0.0)
    assert rc == [0] * 18  # not RC input
    assert (servo[2], servo[3], servo[0]) == (1750, 1250, 2000)


def _plant_vehicle(scenario: str) -> tuple[SitlVehicle, SitlLink, MavCodec]:
    cfg = load_sitl_file(scenario)
    v = SitlVehicle(
        build_plant(cfg, actuator_input="channels"),
        cfg.sitl,
        (8.0, 4.0, 2.5),
        log=lambda s: None,
        clock=ManualClock(),
        params=FAST_BOOT,
    )
    link = SitlLink("test", MavCodec(sysid=1, compid=1), Capture())
    v.add_link(link)
    gcs = MavCodec(sysid=255, compid=190)
    _arm(v, link, gcs)
    return v, link, gcs


SCENARIOS = __import__("pathlib").Path(__file__).resolve().parents[2] / "config" / "scenarios"


def test_servo_outputs_of_a_mixer_plant_are_the_channels_it_applies() -> None:
    """On main SERVO_OUTPUT_RAW divided the (already normalised) channels by ASV_FMAX again:
    full throttle showed as 1562 us."""
    v, link, gcs = _plant_vehicle(str(SCENARIOS / "realistic-circle-thrusters.yaml"))
    chans = [IGN] * 8 + [0] * 10
    chans[2], chans[0] = 2000, 1250  # full throttle, steering -0.5
    _deliver(v, link, gcs, mavlink.MAVLink_rc_channels_override_message(1, 1, *chans))
    _rc, servo = _rc_and_servo(v, 0.0)
    assert (servo[2], servo[0]) == (2000, 1250)


def test_servo_outputs_of_a_thruster_plant_are_the_five_thruster_commands() -> None:
    v, link, gcs = _plant_vehicle(str(SCENARIOS / "realistic-circle-cybership2.yaml"))
    controls = [0.5, 0.4, -0.2, 0.3, -1.0, 0.9, 0.9, 0.9]
    _deliver(
        v, link, gcs, mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, controls)
    )
    _rc, servo = _rc_and_servo(v, 0.0)
    assert servo[:6] == [1750, 1700, 1400, 1650, 1000, 0]


# ---------------------------------------------------------------- like a default ArduPilot (21)


def _default_vehicle(**params: float) -> tuple[SitlVehicle, SitlLink, Capture, MavCodec]:
    """The SITL as shipped: no FAST_BOOT."""
    cfg = load_sitl_file(None)
    v = SitlVehicle(
        build_plant(cfg), cfg.sitl, (8.0, 4.0, 2.5), log=lambda s: None, clock=ManualClock()
    )
    cap = Capture()
    link = SitlLink("test", MavCodec(sysid=1, compid=1), cap)
    v.add_link(link)
    for k, val in params.items():
        assert v.params.set(k, val) is None
    return v, link, cap, MavCodec(sysid=255, compid=190)


def _types(cap: Capture) -> list[str]:
    return [m.get_type() for m in cap.messages()]


def test_streams_are_capped_at_0_8_of_sched_loop_rate() -> None:
    v, link, cap, gcs = _default_vehicle()
    assert v.params["SCHED_LOOP_RATE"] == 50
    _deliver(v, link, gcs, _cmd(511, mavlink.MAVLINK_MSG_ID_ATTITUDE, 20_000))  # 50 Hz
    assert _acks(cap) == [mavlink.MAV_RESULT_DENIED]
    assert v.counters.rejected["stream: faster than the loop rate allows"] == 1
    _deliver(v, link, gcs, _cmd(511, mavlink.MAVLINK_MSG_ID_ATTITUDE, 25_000))  # 40 Hz
    assert _acks(cap) == [mavlink.MAV_RESULT_ACCEPTED]
    assert v.params.set("SCHED_LOOP_RATE", 100) is None
    _deliver(v, link, gcs, _cmd(511, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20_000))
    assert _acks(cap) == [mavlink.MAV_RESULT_ACCEPTED]
    req = mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 90, 1)
    _deliver(v, link, gcs, req)  # no ACK: capped at 80 Hz silently
    assert link.intervals[mavlink.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(1 / 80.0)


def test_streams_run_at_about_1_hz_without_a_request() -> None:
    v, _link, cap, _gcs = _default_vehicle(ASV_EKF_ORIGIN_S=0)
    for k in range(1001):
        v.tick(k * 0.01)
    kinds = _types(cap)
    assert 10 <= kinds.count("ATTITUDE") <= 11 and 10 <= kinds.count("LOCAL_POSITION_NED") <= 11


def test_arm_is_refused_with_a_prearm_reason_until_the_checks_pass() -> None:
    v, link, cap, gcs = _default_vehicle()
    assert v.params["ASV_PREARM_S"] == 15
    sys_status = v.message_for(mavlink.MAVLINK_MSG_ID_SYS_STATUS, 1.0)
    assert not sys_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    _deliver(v, link, gcs, _cmd(400, 1.0), t=5.0)
    msgs = cap.messages()
    assert [m.result for m in msgs if m.get_type() == "COMMAND_ACK"] == [mavlink.MAV_RESULT_FAILED]
    assert any(m.get_type() == "STATUSTEXT" and m.text.startswith("PreArm: ") for m in msgs)
    assert not v.armed and v.counters.rejected["arm: pre-arm checks failing"] == 1
    v.tick(14.9, streams=False)
    _deliver(v, link, gcs, _cmd(400, 1.0), t=15.0)
    assert _acks(cap) == [mavlink.MAV_RESULT_ACCEPTED] and v.armed
    sys_status = v.message_for(mavlink.MAVLINK_MSG_ID_SYS_STATUS, 15.0)
    assert sys_status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK


def test_prearm_reasons_are_repeated_while_disarmed() -> None:
    v, _link, cap, _gcs = _default_vehicle(ASV_PREARM_S=100)
    for k in range(0, 7000, 10):
        v.tick(k * 0.01, streams=False)
    texts = [m.text for m in cap.messages() if m.get_type() == "STATUSTEXT"]
    assert sum(t.startswith("PreArm: ") for t in texts) == 3  # at 0, 30 and 60 s


def test_both_gcs_sysid_names_are_one_value() -> None:
    v, link, cap, gcs = _default_vehicle(ASV_PREARM_S=0)
    assert v.params.set("SYSID_MYGCS", 42) is None
    assert v.params["MAV_GCS_SYSID"] == 42
    _deliver(v, link, gcs, mavlink.MAVLink_param_request_read_message(1, 1, b"MAV_GCS_SYSID", -1))
    _deliver(v, link, gcs, mavlink.MAVLink_param_request_read_message(1, 1, b"SYSID_MYGCS", -1))
    values = {m.param_id: m.param_value for m in cap.messages() if m.get_type() == "PARAM_VALUE"}
    assert values == {"MAV_GCS_SYSID": 42.0, "SYSID_MYGCS": 42.0}
    _arm(v, link, gcs)
    sp = mavlink.MAVLink_manual_control_message(1, 500, 0, 0, 0, 0)
    _deliver(v, link, gcs, sp)  # from 255: no longer the GCS
    assert v.counters.rejected["manual_control: not from MAV_GCS_SYSID"] == 1
    _deliver(v, link, gcs, mavlink.MAVLink_param_set_message(1, 1, b"MAV_GCS_SYSID", 255, 6))
    _deliver(v, link, gcs, sp)
    assert v.tau()[0] == pytest.approx(4.0) and v.params["SYSID_MYGCS"] == 255


def test_local_position_only_after_the_ekf_origin_delay() -> None:
    v, link, cap, gcs = _default_vehicle()
    assert v.params["ASV_EKF_ORIGIN_S"] == 11
    for k in range(0, 1100):
        v.tick(k * 0.01)
    kinds = _types(cap)
    assert "LOCAL_POSITION_NED" not in kinds and kinds.count("ATTITUDE") >= 10
    _deliver(v, link, gcs, _cmd(512, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED), t=10.99)
    assert _acks(cap) == [mavlink.MAV_RESULT_DENIED]
    assert v.state_messages(10.99)[0].get_type() == "ATTITUDE"  # lockstep sends no pose yet
    for k in range(1100, 1300):
        v.tick(k * 0.01)
    msgs = cap.messages()
    assert any(m.get_type() == "LOCAL_POSITION_NED" for m in msgs)
    assert any(m.get_type() == "STATUSTEXT" and m.text == "EKF3 IMU0 origin set" for m in msgs)


def test_boot_text_only_with_a_gyro_period() -> None:
    v, _link, cap, _gcs = _default_vehicle()
    v.write_boot_text()
    assert cap.sent == [b"Init Gyro**\n"]
    fast, _l, fast_cap, _g = _vehicle()
    fast.write_boot_text()
    assert fast_cap.sent == []
