"""MAVProxy (from PyPI), driven headless through pexpect, treats the SITL as a vehicle."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from .helpers import N_PARAMS, free_udp_port, mavproxy_exe, sitl

pytestmark = pytest.mark.sitl

pexpect = pytest.importorskip("pexpect")


def test_mavproxy_sees_mode_arming_and_parameters(tmp_path: Path) -> None:
    exe = mavproxy_exe()
    port = free_udp_port()
    with sitl(["--out", f"udpout:127.0.0.1:{port}"]):
        child = pexpect.spawn(
            sys.executable,
            [
                exe,
                f"--master=udpin:127.0.0.1:{port}",
                "--default-modules=cmdlong,param,mode,arm,fence",
            ],
            cwd=str(tmp_path),
            encoding="utf-8",
            timeout=20,
        )
        seen = io.StringIO()
        child.logfile_read = seen
        try:
            child.expect(r"Detected vehicle 1:1")
            child.expect(r"Mode MANUAL")  # MAVProxy decoded the Rover custom mode
            child.expect(r"Received (\d+) parameters")
            assert int(child.match.group(1)) == N_PARAMS
            child.sendline("param show RC_OVERRIDE_TIME")
            child.expect(r"RC_OVERRIDE_TIME\s+([0-9.]+)")
            assert float(child.match.group(1)) == pytest.approx(1.0)
            child.sendline("param set RC_OVERRIDE_TIME 2.5")
            child.sendline("param show RC_OVERRIDE_TIME")
            child.expect(r"RC_OVERRIDE_TIME\s+2\.5")
            child.sendline("arm throttle")
            child.expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
            child.expect(r"ARMED")
            child.sendline("mode HOLD")
            child.expect(r"DO_SET_MODE: ACCEPTED")
            child.expect(r"HOLD>")
        finally:
            child.sendline("exit")
            child.close(force=True)
    assert (tmp_path / "mav.parm").exists()  # MAVProxy saved the parameters it loaded
    # SYS_STATUS reads healthy: MAVProxy's fence module warns on a clear GEOFENCE health bit
    assert "fence breach" not in seen.getvalue(), seen.getvalue()[-2000:]
