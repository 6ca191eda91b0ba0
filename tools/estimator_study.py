"""A preset's controllers with and without estimator options: error and effort side by side.

``python -m tools.estimator_study realism-circle-latency '{}' '{"compensate_latency": true}'``:
the first argument is a shipped preset (or a YAML path), each further one a JSON object of
``estimator:`` keys that replace the preset's (``{}``: as shipped); ``--only NAME[,NAME]``
keeps those controllers. Every (variant, controller) runs with the offline runner
(``run_controller``; for a few vessels it is faster than the batch, which gives the same
figures to 1e-9, tests/sweep/test_batch_sensors.py); printed: true-state error norm (41) RMS
over the steady-state window and the applied tau's total variation per second per axis
(docs/sensors.md, "The estimator").
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from asvpilot.config import load_dataclass
from asvpilot.estimation import EstimatorConfig
from asvpilot_sim.scenario import ScenarioConfig, load_scenario, metrics, run_controller

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"


def variant(cfg: ScenarioConfig, keys: dict[str, object]) -> ScenarioConfig:
    """``cfg`` with the estimator keys ``keys`` replaced (loaded and checked as in a file)."""
    base = {f.name: getattr(cfg.estimator, f.name) for f in dataclasses.fields(EstimatorConfig)}
    base["model"] = dataclasses.asdict(cfg.estimator.model)
    est = load_dataclass(EstimatorConfig, {**base, **keys}, source="estimator_study")
    return dataclasses.replace(cfg, estimator=est)


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    only: set[str] | None = None
    if "--only" in argv:
        i = argv.index("--only")
        only = set(argv[i + 1].split(","))
        argv = argv[:i] + argv[i + 2 :]
    name, *variants = argv
    path = Path(name) if name.endswith(".yaml") else SCENARIOS / f"{name}.yaml"
    cfg = load_scenario(path)
    print(f"{cfg.name}: {cfg.duration:g} s at {cfg.control_rate_hz:g} Hz")
    print("| estimator | controller | RMS [m] | tau TV u, v [N/s] | tau TV r [N m/s] |")
    print("| --- | --- | --- | --- | --- |")
    for arg in variants or ["{}"]:
        v = variant(cfg, json.loads(arg))
        for c in v.controllers:
            if only is not None and c.name not in only:
                continue
            m = metrics(run_controller(v, c), v)
            tv = m["tau_tv"]
            print(
                f"| `{arg}` | {c.name} | {m['rms_error_norm_ss']:.5f} | "
                f"{tv[0]:.3f}, {tv[1]:.3f} | {tv[2]:.3f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
