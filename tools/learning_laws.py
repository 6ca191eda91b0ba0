"""The NN's learning laws side by side on the presets of issue 18 (docs/results.md, "Does W
drift under noise?").

``python -m tools.learning_laws [--presets P1,P2,...] [--duration S] VARIANT...``

Each VARIANT is ``label=JSON`` (or bare JSON): keys added to the preset's default-NN entry
(for example ``dz=' {"dead_zone": [0.004, 0.004, 0.002]}'``; ``{}`` is the entry as shipped).
The preset's reference entries and every variant run one after another through the offline
runner (:func:`asvpilot_sim.scenario.run_controller`, the scenario's own seeded sensors and
estimator), as ``asvpilot-sim run`` runs them. (A batch of a few vessels costs more CPU than
the scalar runs: numpy's per-call overhead on arrays of 2-10 elements.)

Per vessel it prints the steady-state RMS [m], tau TV per axis, and where the preset asks:
||W|| at 500 / 1000 / 1500 / 2000 s and its growth from 1000 to 2000 s (``rtk-long``); tau TV
over the SMC's per axis and the RMS of tau's second difference in the steady state (the
limit-cycle measure of tests/test_realism.py, < 1e-3 without one) (``circle@HZ``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.config import load_dataclass, load_yaml_file
from asvpilot.control.nn import NNController
from asvpilot_sim.scenario import ScenarioConfig, metrics, run_controller, scenario_reference

SCENARIOS = Path(__file__).resolve().parents[1] / "config/scenarios"


@dataclass(frozen=True)
class Preset:
    """A shipped scenario, the NN entry the variants modify, the entries shown beside."""

    file: str
    nn: str
    references: tuple[str, ...]
    rate_hz: float | None = None


PRESETS: dict[str, Preset] = {
    "rtk": Preset("realism-circle-rtk", "nn", ()),
    "rtk-long": Preset("realism-circle-rtk-long", "nn", ()),
    **{
        f"circle@{r:g}": Preset("realistic-circle", "nn_default", ("smc",), r)
        for r in (10.0, 20.0, 50.0, 100.0)
    },
    "osv": Preset("osv-circle", "nn", ("nn_no_learning", "smc_tuned", "pid_tuned")),
    "osv-slow": Preset("osv-circle-slow-thrusters", "nn", ("nn_no_learning",)),
    "lawnmower": Preset("realistic-lawnmower", "nn_default", ("smc", "smc_bl01")),
    "square": Preset("realism-square", "nn", ("smc", "smc_bl01")),
}


def parse_variant(arg: str) -> tuple[str, dict[str, Any]]:
    """``label=JSON`` or ``JSON`` -> (label, keys)."""
    label, sep, text = arg.partition("=")
    if not sep or label.lstrip().startswith("{"):
        label, text = arg, arg
    keys = json.loads(text)
    if not isinstance(keys, dict):
        raise SystemExit(f"a variant must be a JSON object, got {text!r}")
    return label.strip(), keys


def run_preset(
    key: str, variants: list[tuple[str, dict[str, Any]]], duration: float | None = None
) -> list[dict[str, Any]]:
    """The preset ``key``: its reference entries, then every variant (the offline runner,
    :func:`asvpilot_sim.scenario.run_controller`, one controller at a time)."""
    pre = PRESETS[key]
    path = SCENARIOS / f"{pre.file}.yaml"
    data = load_yaml_file(path)
    entries = {c["name"]: c for c in data["controllers"]}
    base = entries[pre.nn]
    rows: list[tuple[str, dict[str, Any]]] = [(n, entries[n]) for n in pre.references]
    rows += [(label, {**base, **keys, "name": f"variant{i}"}) for i, (label, keys) in
             enumerate(variants)]  # fmt: skip
    data["controllers"] = [c for _, c in rows]
    cfg = load_dataclass(ScenarioConfig, data, source=str(path))
    if pre.rate_hz is not None:
        cfg = dataclasses.replace(cfg, control_rate_hz=pre.rate_hz)
    if duration is not None:
        cfg = dataclasses.replace(cfg, duration=duration)
    out = []
    for (label, _), ctl in zip(rows, cfg.controllers, strict=True):
        log = run_controller(cfg, ctl)
        m = metrics(log, cfg)
        t = log.column("t")
        fig: dict[str, Any] = {
            "label": label,
            "rms": float(m["rms_error_norm_ss"]),
            "tv": [float(x) for x in m["tau_tv"]],
            "diverged": bool(m["diverged"]),
        }
        ss = t >= cfg.duration / 3.0
        tau = np.column_stack([log.column(c) for c in ("tau_u", "tau_v", "tau_r")])[ss]
        fig["second_diff"] = np.sqrt(np.mean(np.diff(tau, n=2, axis=0) ** 2, axis=0)).tolist()
        w = log.column("w_norm")
        marks = [x for x in (500.0, 1000.0, 1500.0, 2000.0) if x <= cfg.duration]
        fig["w_at"] = [float(w[np.argmin(abs(t - x))]) for x in marks]
        out.append(fig)
        _print(key, fig, out[0] if pre.references[:1] == ("smc",) else None)
    return out


def _print(key: str, f: dict[str, Any], smc: dict[str, Any] | None) -> None:
    line = f"{key:10s} {f['label']:28s} rms {f['rms']:.5f}  tv " + ", ".join(
        f"{x:.3g}" for x in f["tv"]
    )
    if f["diverged"]:
        line += "  DIVERGED"
    if key.startswith("circle@"):
        if smc is not None and f is not smc:
            ratio = [x / s if s else math.inf for x, s in zip(f["tv"], smc["tv"], strict=True)]
            line += "  tv/smc " + ", ".join(f"{x:.2f}" for x in ratio)
        line += "  d2 " + ", ".join(f"{x:.1e}" for x in f["second_diff"])
    if len(f["w_at"]) == 4:
        w = f["w_at"]
        line += "  W " + " ".join(f"{x:.3f}" for x in w)
        line += f"  growth {100.0 * (w[3] - w[1]) / w[1]:+.1f} %"
    print(line, flush=True)


def ec_noise(key: str, duration: float = 60.0) -> None:
    """Mean and std per axis of the e_c the preset's NN sees, started on the reference at its
    speed (no approach transient), over the last two thirds of ``duration``: the noise a dead
    zone's threshold and e-modification's leak are placed on."""
    pre = PRESETS[key]
    cfg = load_dataclass(ScenarioConfig, load_yaml_file(SCENARIOS / f"{pre.file}.yaml"),
                         source=pre.file)  # fmt: skip
    ref = scenario_reference(cfg).reference(0.0)
    init = dataclasses.replace(
        cfg.initial, eta=(ref.x_d, ref.y_d, ref.psi_d), nu=(ref.u_d, 0.0, ref.r_d)
    )
    cfg = dataclasses.replace(cfg, initial=init, duration=duration)
    seen: list[tuple[float, float, float]] = []
    step = NNController.step

    def recording(self: NNController, eta: Any, nu: Any, ref: Any, dt: float) -> Any:
        rep = step(self, eta, nu, ref, dt)
        seen.append(rep.e_c)
        return rep

    NNController.step = recording  # type: ignore[method-assign]
    try:
        run_controller(cfg, next(c for c in cfg.controllers if c.name == pre.nn))
    finally:
        NNController.step = step  # type: ignore[method-assign]
    e = np.array(seen)[len(seen) // 3 :]
    print(f"{key}: e_c mean {np.round(e.mean(0), 5).tolist()} std {np.round(e.std(0), 5).tolist()}"
          f" ||e_c|| RMS {float(np.sqrt((e**2).sum(1).mean())):.4f}")  # fmt: skip


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.learning_laws", description=__doc__)
    ap.add_argument("--presets", default="rtk-long", help=",".join(PRESETS))
    ap.add_argument("--duration", type=float, default=None, help="override (quick checks)")
    ap.add_argument("--ec-noise", action="store_true", help="e_c's noise of each preset's NN")
    ap.add_argument("variants", nargs="*", default=["{}"])
    a = ap.parse_args(argv)
    if a.ec_noise:
        for key in a.presets.split(","):
            ec_noise(key)
        return 0
    variants = [parse_variant(v) for v in a.variants or ["{}"]]
    for key in a.presets.split(","):
        run_preset(key, variants, a.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
