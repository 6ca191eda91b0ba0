"""The lockstep SITL of this checkout beside another's (e.g. main), runs alternating.

    python -m tools.lockstep_compare --other /path/to/main-checkout [--runs 3] [--duration 300]

Each run: the SITL of a checkout (``python -m asvpilot_sim.cli sitl --lockstep``, that
checkout's code, ``tests/sitl/plant-at-rest.yaml``) driven by this checkout's scripted client
(``tools/lockstep_client.py``) over loopback UDP. Reports the SITL process's CPU per step
(user + sys, minus a one-step run's start-up: robust on a shared machine) and the wall
speed-up (which on a shared machine mostly measures the neighbours), per run and median.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from asvpilot_sim.sitl.params import FAST_BOOT_ARGS
from tools.lockstep_client import run_client

ROOT = Path(__file__).resolve().parents[1]


def _one(tree: Path, seconds: float) -> tuple[float, int, float | None]:
    """(SITL CPU [s], steps, speed-up) of one lockstep run of ``tree``'s SITL."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # a checkout from before the boot parameters (issue 21) boots fast anyway
    params = (tree / "sim/asvpilot_sim/sitl/params.py").read_text()
    boot = list(FAST_BOOT_ARGS) if "ASV_PREARM_S" in params else []
    env = dict(os.environ, PYTHONPATH=f"{tree}:{tree / 'sim'}")
    procs: list[subprocess.Popen[bytes]] = []

    def start() -> None:
        cmd = [sys.executable, "-m", "asvpilot_sim.cli", "sitl", *boot, "--lockstep", "--quiet"]
        cmd += ["--config", str(tree / "tests/sitl/plant-at-rest.yaml")]
        cmd += ["--out", f"udpout:127.0.0.1:{port}", "--duration", str(seconds)]
        procs.append(subprocess.Popen(cmd, cwd=tree, env=env))

    res = run_client(port, ready=start)
    _pid, _status, usage = os.wait4(procs[0].pid, 0)
    return usage.ru_utime + usage.ru_stime, int(res["steps"]), res["speedup"]


def measure(tree: Path, duration: float) -> dict[str, Any]:
    cpu0, n0, _ = _one(tree, 0.04)
    cpu, n, speedup = _one(tree, duration)
    return {"sitl_cpu_us_per_step": (cpu - cpu0) / (n - n0) * 1e6, "speedup": speedup}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--other", type=Path, required=True, help="the other checkout")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=300.0, help="simulated seconds per run")
    args = ap.parse_args(argv)
    trees = {"this": ROOT, "other": args.other.resolve()}
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in trees}
    for _ in range(args.runs):
        for name, tree in trees.items():
            runs[name].append(measure(tree, args.duration))
    out = {}
    for name, rs in runs.items():
        cpu = [r["sitl_cpu_us_per_step"] for r in rs]
        sp = [r["speedup"] for r in rs if r["speedup"] is not None]
        out[name] = {
            "tree": str(trees[name]),
            "sitl_cpu_us_per_step": [round(x) for x in cpu],
            "sitl_cpu_us_per_step_median": round(statistics.median(cpu)),
            "speedup": [round(x, 1) for x in sp],
            "speedup_median": round(statistics.median(sp), 1) if sp else None,
        }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
