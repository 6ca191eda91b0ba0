"""Reproduce, with a number each, the causes issue 13 found for the NN controller's deficit.

    python -m tools.nn_causes [--json out.json] [--only NAME ...]

Each entry runs offline scenarios with the paper-only options (``PAPER``: whole-command tanh
bound, regressor (18), no box) and the variant that isolates one cause, and prints the
steady-state RMS of the error norm (41) or the figure named:

- ``command_bias``: along-track lag predicted by ``(nu_max atanh(u_d/nu_max) - u_d)/k1`` and
  measured (mean body-frame e_x over the steady state), at 0.5 m/s (realistic-circle) and
  0.8 m/s (realistic-circle-fast); RMS with ``saturate`` vs ``feedback`` shaping.
- ``anti_windup``: realistic-circle with the paper options, ``off`` vs ``freeze``; and with
  the defaults, ``off`` / ``auxiliary`` / ``freeze``.
- ``no_bias_channel``: learning on / off with the paper regressor in a current and in
  station keeping, beside the default (bias columns).
- ``drift`` is in the 2000 s presets (``realistic-circle-long``, ...): see docs/results.md.
- ``sampled_data``: paper-circle at 100 Hz, literal vs normalised (diverged_at / RMS).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.control.factory import AS_SPECIFIED, NNConfig
from asvpilot_sim.scenario import ScenarioConfig, load_scenario, metrics, run_controller

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "config" / "scenarios"

PAPER: dict[str, Any] = AS_SPECIFIED  # the as-specified type's values, from the one place


def _nn(nu_max: tuple[float, float, float], **over: Any) -> NNConfig:
    return NNConfig(
        type="nn",
        name=str(over.pop("name", "nn")),
        k=(3.0, 3.0, 0.3),
        K_c=(8.0, 8.0, 8.0),
        Gamma=(1.0,) * 9,
        nu_max=nu_max,
        **over,
    )


def _run(cfg: ScenarioConfig, ctl: NNConfig) -> dict[str, Any]:
    log = run_controller(cfg, ctl)
    m = metrics(log, cfg)
    out: dict[str, Any] = {"rms": m["rms_error_norm_ss"], "diverged_at": log.diverged_at}
    if not log.diverged:
        t = log.column("t")
        sel = t >= m["ss_window"][0]
        psi = log.column("psi")[sel]
        ex, ey = log.column("e_x")[sel], log.column("e_y")[sel]
        out["mean_body_e_x"] = float(np.mean(np.cos(psi) * ex + np.sin(psi) * ey))
        out["tau_tv"] = m["tau_tv"]
    return out


def command_bias() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, u_d in (("realistic-circle", 0.5), ("realistic-circle-fast", 0.8)):
        cfg = load_scenario(SCENARIOS / f"{name}.yaml")
        predicted = (math.atanh(u_d) - u_d) / 3.0
        sat = _run(cfg, _nn((1.0, 0.5, 0.4), **PAPER))
        fb = _run(cfg, _nn((1.0, 0.5, 0.4), **{**PAPER, "command_shaping": "feedback"}))
        out[name] = {
            "u_d": u_d,
            "predicted_lag_m": predicted,
            "saturate": sat,
            "feedback": fb,
        }
    return out


def anti_windup() -> dict[str, Any]:
    cfg = load_scenario(SCENARIOS / "realistic-circle.yaml")
    out: dict[str, Any] = {}
    for aw in ("off", "freeze"):
        out[f"paper_{aw}"] = _run(cfg, _nn((1.0, 0.5, 0.4), **PAPER, anti_windup=aw))
    for aw in ("off", "auxiliary", "freeze"):
        out[f"default_{aw}"] = _run(cfg, _nn((1.0, 0.5, 0.4), anti_windup=aw))
    return out


def no_bias_channel() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, nu_max in (
        ("realistic-circle-current", (1.0, 0.5, 0.4)),
        ("realistic-station-keeping", (0.5, 0.3, 0.3)),
    ):
        cfg = load_scenario(SCENARIOS / f"{name}.yaml")
        out[name] = {
            "paper_learning": _run(cfg, _nn(nu_max, **PAPER)),
            "paper_no_learning": _run(cfg, _nn(nu_max, **PAPER, learning=False)),
            "default_learning": _run(cfg, _nn(nu_max)),
            "default_no_learning": _run(cfg, _nn(nu_max, learning=False)),
        }
    return out


def sampled_data() -> dict[str, Any]:
    cfg = load_scenario(SCENARIOS / "paper-circle.yaml")
    cfg = dataclasses.replace(cfg, control_rate_hz=100.0)
    by = {c.name: c for c in cfg.controllers}
    out: dict[str, Any] = {}
    for name in ("nn", "nn_normalised"):
        c = by[name]
        assert isinstance(c, NNConfig)
        out[f"{name}_100Hz"] = _run(cfg, c)
    return out


STUDIES = {
    "command_bias": command_bias,
    "anti_windup": anti_windup,
    "no_bias_channel": no_bias_channel,
    "sampled_data": sampled_data,
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.nn_causes", description=__doc__)
    p.add_argument("--json", type=Path, default=None, help="also write the results here")
    p.add_argument("--only", action="append", choices=sorted(STUDIES), default=None)
    args = p.parse_args(argv)
    res = {k: fn() for k, fn in STUDIES.items() if not args.only or k in args.only}
    text = json.dumps(res, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    sys.stdout.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
