"""A pymavlink ground station against the SITL process: identity, parameters, stream rates,
arming, modes, RC overrides from allowed and foreign sysids, and the setpoint failsafe."""

from __future__ import annotations

import math
import time

import pytest

from .helpers import (
    N_PARAMS,
    ROOT,
    command,
    drain,
    free_udp_port,
    gcs,
    latest,
    rate_of,
    sitl,
    wait_msg,
)

pytestmark = pytest.mark.sitl

PLANT = str(ROOT / "tests" / "sitl" / "plant-at-rest.yaml")


def _speed(conn) -> float:  # type: ignore[no-untyped-def]
    m = latest(conn, "LOCAL_POSITION_NED")
    assert m is not None
    return math.hypot(m.vx, m.vy)


def _override(conn, throttle: int, target: int = 1) -> None:  # type: ignore[no-untyped-def]
    ign = 65535
    conn.mav.rc_channels_override_send(target, 1, ign, ign, throttle, ign, ign, ign, ign, ign)


def test_ground_station_session() -> None:
    port, foreign_port = free_udp_port(), free_udp_port()
    with sitl(
        [
            "--config",
            PLANT,
            "--out",
            f"udpout:127.0.0.1:{port}",
            "--out",
            f"udpin:127.0.0.1:{foreign_port}",
            "--param",
            "RC_OVERRIDE_TIME=0.5",
        ]
    ) as proc:
        conn = gcs(f"udpin:127.0.0.1:{port}")
        hb = wait_msg(conn, "HEARTBEAT", 5.0, cond=lambda m: m.get_srcSystem() == 1)
        assert hb is not None, proc.errors
        assert hb.type == 11 and hb.autopilot == 3  # surface boat, ArduPilot
        assert hb.custom_mode == 0 and not hb.base_mode & 128  # MANUAL, disarmed
        assert hb.system_status == 3  # STANDBY
        assert hb.get_srcComponent() == 1

        # --- parameters: list, read, set, refuse a bad value
        conn.mav.param_request_list_send(1, 1)
        params: dict[str, float] = {}
        count = None
        end = time.monotonic() + 5
        while time.monotonic() < end and (count is None or len(params) < count):
            m = wait_msg(conn, "PARAM_VALUE", 1.0)
            if m is not None:
                params[m.param_id] = m.param_value
                count = m.param_count
        assert count == len(params) == N_PARAMS
        assert params["SYSID_MYGCS"] == 255 and params["RC_OVERRIDE_TIME"] == pytest.approx(0.5)
        conn.mav.param_set_send(1, 1, b"RC_OVERRIDE_TIME", 0.6, 9)
        m = wait_msg(conn, "PARAM_VALUE", 2.0, cond=lambda m: m.param_id == "RC_OVERRIDE_TIME")
        assert m is not None and m.param_value == pytest.approx(0.6)
        conn.mav.param_set_send(1, 1, b"RCMAP_THROTTLE", 99, 6)  # out of range: refused
        m = wait_msg(conn, "PARAM_VALUE", 2.0, cond=lambda m: m.param_id == "RCMAP_THROTTLE")
        assert m is not None and m.param_value == 3
        conn.mav.param_request_read_send(1, 1, b"ASV_FMAX_X", -1)
        m = wait_msg(conn, "PARAM_VALUE", 2.0, cond=lambda m: m.param_id == "ASV_FMAX_X")
        assert m is not None and m.param_value == pytest.approx(8.0)

        # --- stream rate: ArduPilot's default ~1 Hz, 50 Hz and 10 Hz after SET_MESSAGE_INTERVAL
        drain(conn)
        assert rate_of(conn, "ATTITUDE", 2.0) <= 1.5
        ack = command(conn, 511, 30, 20_000)  # ATTITUDE every 20 ms (SCHED_LOOP_RATE 400)
        assert ack is not None and ack.result == 0
        time.sleep(0.2)
        drain(conn)
        assert 40 < rate_of(conn, "ATTITUDE", 1.0) < 60
        ack = command(conn, 511, 30, 100_000)  # ATTITUDE every 100 ms
        assert ack is not None and ack.result == 0
        time.sleep(0.2)
        drain(conn)
        assert 7 < rate_of(conn, "ATTITUDE", 2.0) < 13
        ack = command(conn, 512, 148)  # REQUEST_MESSAGE AUTOPILOT_VERSION
        assert ack is not None and ack.result == 0
        ver = wait_msg(conn, "AUTOPILOT_VERSION", 2.0)
        assert ver is not None and ver.capabilities & 8192  # MAVLink 2
        ack = command(conn, 31000)  # something we do not implement
        assert ack is not None and ack.result == 3  # UNSUPPORTED

        # --- arming and modes
        ack = command(conn, 400, 1)
        assert ack is not None and ack.result == 0
        hb = wait_msg(conn, "HEARTBEAT", 3.0, cond=lambda m: m.base_mode & 128)
        assert hb is not None and hb.system_status == 4  # ACTIVE
        ack = command(conn, 176, 1, 4)  # DO_SET_MODE HOLD
        assert ack is not None and ack.result == 0
        assert wait_msg(conn, "HEARTBEAT", 3.0, cond=lambda m: m.custom_mode == 4) is not None
        ack = command(conn, 176, 1, 99)  # not a Rover mode we have
        assert ack is not None and ack.result == 2  # DENIED
        conn.mav.set_mode_send(1, 1, 0)  # legacy SET_MODE back to MANUAL
        assert wait_msg(conn, "HEARTBEAT", 3.0, cond=lambda m: m.custom_mode == 0) is not None

        # --- RC override from a foreign sysid: ignored
        foreign = gcs(f"udpout:127.0.0.1:{foreign_port}", sysid=42)
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            _override(foreign, 2000)
            time.sleep(0.05)
        assert _speed(conn) < 0.01

        # --- RC override from SYSID_MYGCS: full surge (8 N) moves the boat
        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            _override(conn, 2000)
            time.sleep(0.05)
        moving = _speed(conn)
        assert moving > 0.4  # 8 N for 2.5 s on ~26 kg with damping: ~0.6 m/s

        # --- stop sending: the failsafe zeroes the force within RC_OVERRIDE_TIME (0.6 s)
        t_last = time.monotonic()
        drain(conn)
        st = wait_msg(conn, "STATUSTEXT", 3.0, cond=lambda m: "Failsafe" in m.text)
        assert st is not None
        assert time.monotonic() - t_last < 0.6 + 0.3
        hb = wait_msg(conn, "HEARTBEAT", 2.0)
        assert hb is not None and hb.system_status == 5  # CRITICAL while in failsafe
        time.sleep(1.0)
        assert _speed(conn) < moving  # coasting down with zero force

        # --- counters on request: the foreign overrides were counted as rejected
        ack = command(conn, 512, 252)  # REQUEST_MESSAGE NAMED_VALUE_INT
        vals = {}
        end = time.monotonic() + 2
        while time.monotonic() < end and len(vals) < 6:
            m = wait_msg(conn, "NAMED_VALUE_INT", 1.0)
            if m is not None:
                vals[m.name] = m.value
        assert vals["rejected"] >= 20 and vals["setpoints"] >= 30 and vals["failsafes"] == 1
        conn.close()
        foreign.close()
    assert "rc_override: not from MAV_GCS_SYSID" in proc.output  # the final log line names it


def test_bad_url_and_busy_port_exit_2() -> None:
    with sitl([]) as _:
        pass  # a default start/stop works (exit 0 checked by the helper)
    from .helpers import Sitl

    bad = Sitl(["--out", "udpout:127.0.0.1:99999"])
    bad.proc.wait(timeout=20)
    assert bad.stop() == 2
    assert "port 99999 is outside 1-65535" in bad.errors
    port = free_udp_port()
    with sitl(["--out", f"udpin:127.0.0.1:{port}"]):
        busy = Sitl(["--out", f"udpin:127.0.0.1:{port}"])
        busy.proc.wait(timeout=20)
        assert busy.stop() == 2
        assert "address already in use" in busy.errors


def test_tcp_server_link() -> None:
    from .helpers import free_tcp_port

    port = free_tcp_port()
    with sitl(["--out", f"tcpin:127.0.0.1:{port}"]):
        conn = gcs(f"tcp:127.0.0.1:{port}")
        hb = wait_msg(conn, "HEARTBEAT", 5.0, cond=lambda m: m.get_srcSystem() == 1)
        assert hb is not None and hb.type == 11
        conn.mav.param_request_read_send(1, 1, b"SYSID_MYGCS", -1)
        m = wait_msg(conn, "PARAM_VALUE", 3.0, cond=lambda m: m.param_id == "SYSID_MYGCS")
        assert m is not None and m.param_value == 255
        conn.close()
