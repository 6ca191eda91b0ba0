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


class ServiceProc:
    """``asvpilot`` as a subprocess (plain log lines)."""

    def __init__(self, args: list[str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "asvpilot.cli", "--no-dashboard", *args],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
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
