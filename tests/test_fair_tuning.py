"""Issue 18, abrupt references against the fairly tuned SMC: on realistic-lawnmower and on
the square with 2 s corner blends (realism-square), the default ``type: nn`` (no key but its
type) is within 1.5x of the RMS of the SMC tuned by the fair study with realistic sensing
(config/tune/realistic-noisy.yaml, its tuned entry shipped in docs/tune-realistic-noisy-tuned
.yaml) with <= 1.2x its tau total variation on every axis.

Both presets run as shipped (the scalar runner, behind their reference model); the figures
and the command that reproduces them are in docs/results.md ("Tuning").
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from asvpilot.config import load_dataclass
from asvpilot.control.factory import NNConfig, SMCConfig
from asvpilot_sim.scenario import ScenarioConfig, metrics, run_controller

from .conftest import SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "docs" / "tune-realistic-noisy-tuned.yaml"


def _tuned_smc() -> dict[str, Any]:
    entries = yaml.safe_load(TUNED.read_text())["controllers"]
    smc: dict[str, Any] = next(e for e in entries if e["name"] == "smc_tuned")
    return smc


def test_the_shipped_tuned_smc_is_the_studys() -> None:
    """The entry the criterion runs is the noise-trained study's tuned SMC (its report's
    values), not the preset: a stale or hand-edited file fails here."""
    rep = json.loads((ROOT / "docs" / "tune-realistic-noisy-report.json").read_text())
    assert rep["study"] == "realistic-noisy"
    smc = _tuned_smc()
    vals = rep["controllers"]["smc"]["tuned_values"]
    assert smc["boundary_layer"] == vals["boundary_layer"]
    assert smc["K"] == vals["K"]
    assert smc["L"] == [vals["L[0]"], vals["L[1]"], vals["L[2]"]]
    assert smc["boundary_layer"] != 0.05  # tuned, not the preset's layer


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["realistic-lawnmower", "realism-square"])
def test_default_nn_against_the_fairly_tuned_smc(preset: str) -> None:
    raw = yaml.safe_load((SCENARIOS / f"{preset}.yaml").read_text())
    raw["controllers"] = [{"type": "nn", "name": "nn_default"}, _tuned_smc()]
    cfg = load_dataclass(ScenarioConfig, raw, source=f"{preset} with {TUNED.name}")
    nn_cfg, smc_cfg = cfg.controllers
    assert isinstance(nn_cfg, NNConfig) and isinstance(smc_cfg, SMCConfig)
    assert cfg.reference.type == "auto"  # behind the reference model, as shipped
    nn = metrics(run_controller(cfg, nn_cfg), cfg)
    smc = metrics(run_controller(cfg, smc_cfg), cfg)
    assert not nn["diverged"] and not smc["diverged"]
    assert nn["rms_error_norm_ss"] <= 1.5 * smc["rms_error_norm_ss"]
    for axis in range(3):
        assert nn["tau_tv"][axis] <= 1.2 * smc["tau_tv"][axis], axis
