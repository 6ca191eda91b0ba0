"""The NN's learning laws side by side on the presets of issue 18 (docs/results.md, "Does W
drift under noise?").

``python -m tools.learning_laws [--presets P1,P2,...] [--duration S] VARIANT...``

Each VARIANT is ``label=JSON`` (or bare JSON): keys added to the preset's default-NN entry
(for example ``dz=' {"dead_zone": [0.004, 0.004, 0.002]}'``; ``{}`` is the entry as shipped).
Every variant and the preset's reference entries run as vessels of one batch per preset
(:func:`asvpilot_sim.batch.runner.run_batch`: the scalar controllers and the scenario's own
seeded sensors and estimator, stepped on arrays). Variants that differ only in numbers share
one stacked controller, so a gain scan costs little more than one run.

Per vessel it prints the steady-state RMS [m], tau TV per axis, and where the preset asks:
||W|| at 500 / 1000 / 1500 / 2000 s and its growth from 1000 to 2000 s (``rtk-long``); tau TV
over the SMC's per axis and the RMS of tau's second difference in the steady state (the
limit-cycle measure of tests/test_realism.py, < 1e-3 without one) (``circle@HZ``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.config import load_dataclass, load_yaml_file
from asvpilot.runlog import COLUMNS
from asvpilot_sim.batch.runner import run_batch
from asvpilot_sim.scenario import ScenarioConfig

SCENARIOS = Path(__file__).resolve().parents[1] / "config/scenarios"


@dataclass(frozen=True)
class Preset:
    """A shipped scenario, the NN entry the variants modify, the entries shown beside."""

    file: str
    nn: str
    references: tuple[str, ...]
    rate_hz: float | None = None


PRESETS: dict[str, Preset] = {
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
_COL = {c: i for i, c in enumerate(COLUMNS)}


def parse_variant(arg: str) -> tuple[str, dict[str, Any]]:
    """``label=JSON`` or ``JSON`` -> (label, keys)."""
    label, sep, text = arg.partition("=")
    if not sep or label.lstrip().startswith("{"):
        label, text = arg, arg
    keys = json.loads(text)
    if not isinstance(keys, dict):
        raise SystemExit(f"a variant must be a JSON object, got {text!r}")
    return label.strip(), keys


def _group(keys: dict[str, Any]) -> str:
    """The batch group of a variant: the keys it sets and every non-numeric value (variants
    that differ only in numbers stack into one controller)."""

    def shape(v: Any) -> Any:
        if isinstance(v, bool | str) or v is None:
            return v
        if isinstance(v, int | float):
            return "#"
        if isinstance(v, list):
            return [shape(x) for x in v]
        return {k: shape(x) for k, x in sorted(v.items())}

    return "v:" + json.dumps({k: shape(v) for k, v in sorted(keys.items())})


def run_preset(
    key: str, variants: list[tuple[str, dict[str, Any]]], duration: float | None = None
) -> list[dict[str, Any]]:
    """One batch of the preset ``key``: its reference entries, then every variant."""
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
    groups = [n for n in pre.references] + [_group(keys) for _, keys in variants]
    ctls = [dataclasses.replace(c, name=g) for c, g in zip(cfg.controllers, groups, strict=True)]
    if pre.rate_hz is not None:
        cfg = dataclasses.replace(cfg, control_rate_hz=pre.rate_hz)
    if duration is not None:
        cfg = dataclasses.replace(cfg, duration=duration)
    res = run_batch([cfg] * len(rows), ctls, trace=range(len(rows)))
    out = []
    ss0 = cfg.duration / 3.0
    for i, (label, _) in enumerate(rows):
        m = res.metrics
        tr = res.traces[i]
        t = tr[:, _COL["t"]]
        fig: dict[str, Any] = {
            "label": label,
            "rms": float(m["rms_error_norm_ss"][i]),
            "tv": [float(m[f"tau_tv_{a}"][i]) for a in "uvr"],
            "diverged": bool(res.diverged[i]),
        }
        ss = t >= ss0
        tau = tr[ss][:, [_COL["tau_u"], _COL["tau_v"], _COL["tau_r"]]]
        fig["second_diff"] = np.sqrt(np.mean(np.diff(tau, n=2, axis=0) ** 2, axis=0)).tolist()
        w = tr[:, _COL["w_norm"]]
        marks = [x for x in (500.0, 1000.0, 1500.0, 2000.0) if x <= cfg.duration]
        fig["w_at"] = [float(w[np.argmin(abs(t - x))]) for x in marks]
        out.append(fig)
    return out


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.learning_laws", description=__doc__)
    ap.add_argument("--presets", default="rtk-long", help=",".join(PRESETS))
    ap.add_argument("--duration", type=float, default=None, help="override (quick checks)")
    ap.add_argument("variants", nargs="*", default=["{}"])
    a = ap.parse_args(argv)
    variants = [parse_variant(v) for v in a.variants or ["{}"]]
    for key in a.presets.split(","):
        figs = run_preset(key, variants, a.duration)
        smc = next((f for f in figs if f["label"] == "smc"), None)
        print(f"== {key}")
        for f in figs:
            line = f"{f['label']:40s} rms {f['rms']:.5f}  tv " + ", ".join(
                f"{x:.3g}" for x in f["tv"]
            )
            if f["diverged"]:
                line += "  DIVERGED"
            if key.startswith("circle@"):
                if smc is not None and f is not smc:
                    ratio = [x / s for x, s in zip(f["tv"], smc["tv"], strict=True)]
                    line += "  tv/smc " + ", ".join(f"{x:.2f}" for x in ratio)
                line += "  d2 " + ", ".join(f"{x:.1e}" for x in f["second_diff"])
            if len(f["w_at"]) == 4:
                w = f["w_at"]
                line += "  W " + " ".join(f"{x:.3f}" for x in w)
                line += f"  growth {100.0 * (w[3] - w[1]) / w[1]:+.1f} %"
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
