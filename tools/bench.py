"""Benchmarks of the control core, with machine-readable output.

    python -m tools.bench [--quick] [--json out.json]

Reports medians of repeated timing blocks, measured side by side in one run (the machines
are shared and noisy: compare within a run, not across days):

- ``controller_step_us``: the NN controller step (:class:`asvpilot.control.nn.NNController`),
  its composed-from-pieces variant, and a straightforward numpy implementation of the same
  step (:class:`asvpilot.control.reference.NumpyNNController`), with the ratio.
- ``rk4_step_us``: one Cybership II RK4 sub-step (four derivative evaluations).
- ``paper_circle_run_s``: wall time of the 300 s ``paper-circle`` scenario (all controllers,
  one after the other, in this process).
- ``sitl_lockstep``: a 300 s lockstep SITL run at 50 Hz exchanged over loopback UDP with the
  scripted client of ``tools/lockstep_client.py``, as a multiple of real time.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.control.factory import NNConfig, build_controller
from asvpilot.control.nn import NNController
from asvpilot.control.reference import NumpyNNController
from asvpilot.trajectory import build_trajectory
from asvpilot_sim.scenario import build_plant, load_scenario, run_controller

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "config" / "scenarios"


def _median_us(fn: Callable[[], object], *, number: int, repeat: int) -> float:
    """Median over ``repeat`` blocks of the mean time of one call, in microseconds."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number * 1e6)
    return statistics.median(samples)


def bench_controller(number: int, repeat: int) -> dict[str, Any]:
    cfg = load_scenario(SCENARIOS / "realistic-circle.yaml")
    nn_cfg = cfg.controllers[0]
    assert isinstance(nn_cfg, NNConfig)
    fast = build_controller(nn_cfg, cfg.saturation)
    assert isinstance(fast, NNController)
    ref_impl = NumpyNNController(
        k=nn_cfg.k,
        K_c=nn_cfg.K_c,
        gamma=np.array(nn_cfg.Gamma),
        k_d=nn_cfg.K_d,
        robust=nn_cfg.robust,
        eps=nn_cfg.eps,
        nu_max=nn_cfg.nu_max,
        saturation=cfg.saturation,
        anti_windup=nn_cfg.anti_windup == "freeze",
    )
    ref = build_trajectory(cfg.trajectory).reference(37.0)
    eta, nu = (1.2, 9.1, -0.4), (0.45, 0.02, -0.05)
    eta_a, nu_a = np.array(eta), np.array(nu)
    # interleave the three so that machine noise hits them alike
    fast_s, comp_s, np_s = [], [], []
    for _ in range(repeat):
        fast_s.append(_median_us(lambda: fast.step(eta, nu, ref, 0.01), number=number, repeat=1))
        comp_s.append(
            _median_us(lambda: fast.step_composed(eta, nu, ref, 0.01), number=number, repeat=1)
        )
        np_s.append(
            _median_us(lambda: ref_impl.step(eta_a, nu_a, ref, 0.01), number=number // 4, repeat=1)
        )
    f, c, n = statistics.median(fast_s), statistics.median(comp_s), statistics.median(np_s)
    return {
        "fast_median_us": f,
        "composed_median_us": c,
        "numpy_median_us": n,
        "speedup_vs_numpy": n / f,
        "speedup_vs_composed": c / f,
    }


def bench_rk4(number: int, repeat: int) -> dict[str, Any]:
    cfg = load_scenario(SCENARIOS / "realistic-circle.yaml")
    plant = build_plant(cfg)
    start = (0.0, 1.0, 9.0, 0.3, 0.45, 0.02, -0.05)
    # one call integrates `steps` sub-steps; divide to get the cost of one RK4 step
    steps = 100
    per_call = _median_us(
        lambda: plant._integrate(start, 2.0, 0.5, 0.1, 0.1, steps),
        number=max(1, number // steps),
        repeat=repeat,
    )
    return {"rk4_step_median_us": per_call / steps, "with_disturbance": "paper_circle x 0.3"}


def bench_paper_circle() -> dict[str, Any]:
    cfg = load_scenario(SCENARIOS / "paper-circle.yaml")
    out: dict[str, Any] = {"controllers": {}}
    t0 = time.perf_counter()
    for ctl in cfg.controllers:
        log = run_controller(cfg, ctl)
        out["controllers"][ctl.name] = {
            "wall_s": log.wall_time_s,
            "diverged": log.diverged,
            "simulated_s": float(log.column("t")[-1]),
            "rk4_substeps": log.substeps,
        }
    out["total_wall_s"] = time.perf_counter() - t0
    return out


def bench_sitl_lockstep(duration: float = 300.0) -> dict[str, Any]:
    """Wall time of a lockstep SITL run driven by the scripted client over loopback UDP."""
    import socket
    import subprocess

    from tools.lockstep_client import run_client

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    procs: list[subprocess.Popen[bytes]] = []

    def start() -> None:
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "asvpilot_sim.cli",
                    "sitl",
                    "--lockstep",
                    "--quiet",
                    "--config",
                    str(ROOT / "tests" / "sitl" / "plant-at-rest.yaml"),
                    "--out",
                    f"udpout:127.0.0.1:{port}",
                    "--duration",
                    str(duration),
                ],
                cwd=ROOT,
            )
        )

    res = run_client(port, ready=start)
    procs[0].wait(timeout=120)
    return {
        "sim_s": res["sim_s"],
        "wall_s": res["wall_s"],
        "steps": res["steps"],
        "speedup_vs_real_time": res["speedup"],
        "control_rate_hz": 50,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    ap.add_argument("--json", type=Path, default=None, help="also write the result here")
    args = ap.parse_args(argv)
    number, repeat = (2000, 5) if args.quick else (20000, 15)
    result = {
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "numpy": np.__version__,
        },
        "controller_step_us": bench_controller(number, repeat),
        "rk4_step_us": bench_rk4(number * 5, repeat),
        "paper_circle_run_s": None if args.quick else bench_paper_circle(),
        "sitl_lockstep": bench_sitl_lockstep(20.0 if args.quick else 300.0),
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
