"""||W|| at 500 / 1000 / 1500 / 2000 s of realism-circle-rtk-long, per learning variant.

``python -m tools.realism_wdrift '{}' '{"box": "none"}' '{"normalised": true}'``: each argument
is a JSON object of keys added to the preset's ``nn`` entry (docs/results.md, issue 18).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from asvpilot.config import load_dataclass, load_yaml_file
from asvpilot_sim.scenario import ScenarioConfig, metrics, run_controller

PRESET = Path(__file__).resolve().parents[1] / "config/scenarios/realism-circle-rtk-long.yaml"


def main(argv: list[str]) -> int:
    for arg in argv or ["{}"]:
        data = load_yaml_file(PRESET)
        entry = {"type": "nn", "name": "nn", **json.loads(arg)}
        data["controllers"] = [entry]
        cfg = load_dataclass(ScenarioConfig, data, source=str(PRESET))
        log = run_controller(cfg, cfg.controllers[0])
        m = metrics(log, cfg)
        t, w = log.column("t"), log.column("w_norm")
        at = [float(w[np.argmin(abs(t - x))]) for x in (500.0, 1000.0, 1500.0, 2000.0)]
        growth = 100.0 * (at[3] - at[1]) / at[1]
        print(arg, [round(x, 4) for x in at], f"growth {growth:+.2f} %",
              f"rms {m['rms_error_norm_ss']:.5f}", "tv", m["tau_tv"])  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
