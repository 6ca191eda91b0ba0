"""Start the asvpilot service as a real process."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

from ..sitl.helpers import ROOT, wait_for_line


def service_config(tmp: Path, **sections: Any) -> Path:
    """Write a service YAML: config/service.yaml with ``sections`` merged in (one level)."""
    base = yaml.safe_load((ROOT / "config" / "service.yaml").read_text())
    for key, val in sections.items():
        if isinstance(val, dict) and isinstance(base.get(key), dict):
            base[key].update(val)
        else:
            base[key] = val
    path = tmp / "service.yaml"
    path.write_text(yaml.safe_dump(base))
    return path


def nn_entry(nn: Any, anti_windup: str) -> dict[str, Any]:
    """The service YAML entry of a scenario's as-specified NN controller ``nn``."""
    return {
        "type": "nn_as_specified",
        "name": "nn",
        "nu_max": list(nn.nu_max),
        "anti_windup": anti_windup,
        "K_c": list(nn.K_c),
        "k": list(nn.k),
        "K_d": list(nn.K_d),
        "eps": nn.eps,
        "robust": "tanh",
    }


_RUNNING: list[ServiceProc] = []
"""Every service started since the last :func:`reap_services` (strong references: a test that
failed has dropped its own)."""


def reap_services() -> int:
    """Kill every service a test started and left running (a failed assertion or a timeout
    before its ``stop()``); the number killed. Without a vehicle the service's ``--duration``
    (tracking time) never ends, so such a process would run until the machine stops."""
    n = 0
    while _RUNNING:
        svc = _RUNNING.pop()
        if svc.proc.poll() is None:
            svc.proc.kill()
            n += 1
        svc.proc.communicate(timeout=5)  # reaps it and closes its pipes
    return n


class ServiceProc:
    """``asvpilot`` as a subprocess (plain log lines); reaped after its test by
    :func:`reap_services` (tests/conftest.py) whatever the test's outcome."""

    def __init__(self, args: list[str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "asvpilot.cli", "--no-dashboard", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        _RUNNING.append(self)
        self.output = ""
        self.errors = ""

    def wait_ready(self, timeout: float = 20.0) -> None:
        """Block until the service printed its start line (its link is open)."""
        self.output += wait_for_line(self.proc, "asvpilot: link", timeout)

    def wait(self, timeout: float) -> int:
        out, err = self.proc.communicate(timeout=timeout)
        self.output += out
        self.errors += err
        return int(self.proc.returncode)

    def stop(self, timeout: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.wait(5)
            return -9
