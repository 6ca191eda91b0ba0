"""Every bad argument of ``asvpilot-sim`` (the subcommands this file lists) and
``asvpilot-calibrate`` ends in one line on stderr and exit code 2, never a traceback
(issue 17). ``asvpilot`` itself and ``asvpilot-sim sitl`` / ``sweep`` options have their own
tests beside their code."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from .conftest import ROOT

SIM = [sys.executable, "-m", "asvpilot_sim.cli"]
CAL = [sys.executable, "-m", "asvpilot.calibrate"]
TLOG = "tests-no-such.tlog"

CASES = [
    # asvpilot-calibrate
    (CAL, [TLOG], "no such file"),
    (CAL, ["."], "not a file"),
    (CAL, [], "required: tlog"),
    (CAL, ["{empty}", "--model", "nope"], "--model: one of"),
    (CAL, ["{empty}", "--frame-type", "9"], "--frame-type"),
    (CAL, ["{empty}", "--settle", "-1"], "--settle"),
    (CAL, ["{empty}", "--settle", "x"], "invalid float value"),
    (CAL, ["{empty}", "--thst-expo", "nan"], "--thst-expo"),
    (CAL, ["{empty}", "--rc-channels", "1", "1", "2"], "--rc-channels"),
    (CAL, ["{empty}", "--rc-channels", "1", "2"], "expected 3 arguments"),
    (CAL, ["{empty}"], "too few state samples"),
    # asvpilot-sim
    (SIM, [], "required"),
    (SIM, ["nope"], "invalid choice"),
    (SIM, ["run", "no-such-scenario"], "no-such-scenario"),
    (SIM, ["run", "realistic-circle", "--duration", "-1"], "duration"),
    (SIM, ["run", "realistic-circle", "--control-rate", "0"], "control_rate_hz"),
    (SIM, ["run", "realistic-circle", "--only", "nope"], "--only"),
    (SIM, ["run", "realistic-circle", "--duration", "x"], "invalid float value"),
    (SIM, ["plot", "{missing}"], "run_dir"),
    (SIM, ["demo", "--scenario", "no-such-scenario"], "no-such-scenario"),
    (SIM, ["demo", "--duration", "abc"], "invalid float value"),
    (SIM, ["proxy", "--vehicle-port", "70000", "--service-port", "5"], "a port 1-65535"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "0"], "a port 1-65535"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "5"], "other than --vehicle-port"),
    (SIM, ["proxy", "--vehicle-port", "x", "--service-port", "5"], "invalid int value"),
    (SIM, ["proxy", "--vehicle-port", "5"], "required: --service-port"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--loss", "2"], "[0, 1]"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--bitflip", "-0.1"], "[0, 1]"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--delay-ms", "nan"], "delay"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--garbage-hz", "1e9"], "10000"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--outage", "1:-2"], "outage"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--outage", "x"], "outage"),
    (SIM, ["proxy", "--vehicle-port", "{busy}", "--service-port", "6"], "in use"),
    (SIM, ["proxy", "--vehicle-port", "5", "--service-port", "6", "--only", "x"], "invalid choice"),
    (SIM, ["presets", "--nope"], "unrecognized arguments"),
]


@pytest.fixture
def busy_port() -> Iterator[int]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        yield s.getsockname()[1]


@pytest.mark.parametrize(("cmd", "args", "says"), CASES, ids=[" ".join(c[1]) for c in CASES])
def test_a_bad_argument_is_one_line_and_exit_2(
    cmd: list[str], args: list[str], says: str, tmp_path: Path, busy_port: int
) -> None:
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    subst = {
        "{empty}": str(empty),
        "{missing}": str(tmp_path / "missing"),
        "{busy}": str(busy_port),
    }
    argv = [subst.get(a, a) for a in args]
    proc = subprocess.run(
        cmd + argv, cwd=ROOT, capture_output=True, text=True, timeout=60, check=False
    )
    out = proc.stdout + proc.stderr
    assert "Traceback" not in out, out
    assert proc.returncode == 2, out
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert says in lines[0], lines[0]
    assert list(tmp_path.iterdir()) == [empty]  # nothing written


@pytest.mark.slow
def test_an_unreachable_dask_scheduler_is_one_line(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nobody listens there
    proc = subprocess.run(
        [*SIM, "sweep", str(ROOT / "tests/sweep/tiny.yaml"), "--out", str(tmp_path / "o"),
         "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"],
        cwd=ROOT, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    # exit 3: the scheduler is unreachable (docs/sweep.md), not a bad option
    assert proc.returncode == 3 and "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0]  # names the address
