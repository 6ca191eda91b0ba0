"""A hostile client on the SITL's UDP link (loopback, bounded): what it can no longer do.

One real ``asvpilot-sim sitl`` process and a pymavlink client: ARM with a param1 that is
neither 1 nor 0 is refused, a PARAM_REQUEST_LIST flood draws at most two lists, RC_CHANNELS /
SERVO_OUTPUT_RAW show what the vehicle applies (not what was sent once SYSID_MYGCS moved
away), and thousands of distinct SET_MODE modes land under one counter key.
"""

from __future__ import annotations

import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .helpers import N_PARAMS, command, drain, free_udp_port, gcs, latest, sitl, wait_msg

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

IGN = 65535


def _count(conn: Any, mtype: str, seconds: float) -> int:
    n = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if wait_msg(conn, mtype, end - time.monotonic()) is not None:
            n += 1
    return n


def _override(conn: Any, surge_pwm: int, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        conn.mav.rc_channels_override_send(1, 1, IGN, IGN, surge_pwm, IGN, IGN, IGN, IGN, IGN)
        time.sleep(0.05)


def test_hostile_client_on_udp() -> None:
    port = free_udp_port()
    with sitl(["--out", f"udpin:127.0.0.1:{port}", "--param", "RC_OVERRIDE_TIME=0.5"]) as proc:
        conn = gcs(f"udpout:127.0.0.1:{port}")
        try:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert wait_msg(conn, "HEARTBEAT", 5.0) is not None

            # ARM is exactly param1 == 1 (ArduPilot): 0.7, 2 and 1e6 do not arm
            for p1 in (0.7, 2.0, 1e6):
                ack = command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, p1)
                assert ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED
            hb = latest(conn, "HEARTBEAT", 2.5)
            assert hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED

            # 200 PARAM_REQUEST_LISTs: one list now, one when the 1 s interval is over
            drain(conn)
            for _ in range(200):
                conn.mav.param_request_list_send(1, 1)
            n = _count(conn, "PARAM_VALUE", 1.6)
            assert N_PARAMS <= n <= 2 * N_PARAMS, (
                n
            )  # one list now, one later; 200 without the limit

            # RC_CHANNELS / SERVO_OUTPUT_RAW at 20 Hz show the override in use
            ack = command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            for msgid in (
                mavlink.MAVLINK_MSG_ID_RC_CHANNELS,
                mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
            ):
                ack = command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 50_000)
                assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
            _override(conn, 1800, 0.3)
            rc, servo = latest(conn, "RC_CHANNELS"), latest(conn, "SERVO_OUTPUT_RAW")
            assert rc is not None and rc.chan3_raw == 1800
            assert servo is not None and servo.servo3_raw == 1800

            # the operator moves SYSID_MYGCS away: our overrides are refused, and it shows
            conn.mav.param_set_send(1, 1, b"SYSID_MYGCS", 254, mavlink.MAV_PARAM_TYPE_INT32)
            pv = wait_msg(conn, "PARAM_VALUE", 2.0, cond=lambda m: m.param_id == "SYSID_MYGCS")
            assert pv is not None and pv.param_value == 254
            _override(conn, 1200, 1.0)  # longer than RC_OVERRIDE_TIME
            rc, servo = latest(conn, "RC_CHANNELS"), latest(conn, "SERVO_OUTPUT_RAW")
            assert rc is not None and rc.chan3_raw == 0  # no override in use, not 1200
            assert servo is not None and servo.servo3_raw == 1500  # neutral

            # 2,000 distinct unknown modes: one counter key
            for mode in range(100, 2100):
                conn.mav.set_mode_send(1, 1, mode)
            time.sleep(0.5)
        finally:
            conn.close()
    final = proc.output.strip().splitlines()[-1]
    assert "set_mode: unknown mode: 2000" in final, final
    assert "unknown mode 1" not in final
