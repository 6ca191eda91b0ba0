"""``asvpilot-sim tune``: equal budgets, the preset among the first candidates (so the
tuned entry is never worse on the training set), tuned entries that load, resume."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from asvpilot.config import load_dataclass
from asvpilot_sim import cli
from asvpilot_sim.scenario import ScenarioConfig
from asvpilot_sim.tune import run_tune

pytest.importorskip("cma")

HERE = Path(__file__).resolve().parent
TUNE = HERE / "tiny-tune.yaml"


def test_tune_writes_entries_that_load_and_beat_or_equal_the_presets(tmp_path: Path) -> None:
    assert cli.main(["tune", str(TUNE), "--out", str(tmp_path)]) == 0
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["budget"] == {"generations": 2, "population": 4, "evaluations_per_controller": 8}
    hist = [json.loads(x) for x in (tmp_path / "history.jsonl").read_text().splitlines()]
    assert [h["generation"] for h in hist] == [1, 2]
    # every controller's generation is one batch: candidates x training scenarios
    assert all(h["vessels"] == 3 * 4 * 1 for h in hist)
    tuned = yaml.safe_load((tmp_path / "tuned.yaml").read_text())["controllers"]
    assert [c["name"] for c in tuned] == ["smc_tuned", "pid_tuned", "nn_tuned"]
    base = yaml.safe_load((HERE / "tiny-circle.yaml").read_text())
    scen = load_dataclass(ScenarioConfig, {**base, "controllers": tuned}, source="tuned.yaml")
    for c, (name, e) in zip(scen.controllers, rep["controllers"].items(), strict=True):
        assert c.name == f"{name}_tuned"
        for key, value in e["tuned_values"].items():
            field, _, idx = key.partition("[")
            got = getattr(c, field)
            assert (got[int(idx[:-1])] if idx else got) == value
        tr = e["training"]
        assert tr["tuned"]["objective"] <= tr["preset"]["objective"]
        assert tr["tuned"]["objective"] == pytest.approx(e["best_training_objective"], rel=1e-12)
        assert "held_out" in e and e["held_out"]["tuned"]["runs"] == 2 * 2  # samples x grid
    # every gain is a column of the stacked batch controller (K's kernels): no group apart
    assert rep["separate_groups"] == {}


def test_interrupted_study_resumes_to_the_same_result(tmp_path: Path) -> None:
    run_tune(TUNE, tmp_path / "straight", log=lambda s: None)

    def stop(line: str) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_tune(TUNE, tmp_path / "cut", log=stop)
    assert len((tmp_path / "cut" / "history.jsonl").read_text().splitlines()) == 1
    assert cli.main(["tune", str(TUNE), "--out", str(tmp_path / "cut")]) == 2  # no --resume
    run_tune(TUNE, tmp_path / "cut", resume=True, log=lambda s: None)
    a = json.loads((tmp_path / "straight" / "report.json").read_text())
    b = json.loads((tmp_path / "cut" / "report.json").read_text())
    for name in a["controllers"]:
        assert a["controllers"][name]["tuned_values"] == b["controllers"][name]["tuned_values"]
    assert (tmp_path / "straight" / "tuned.yaml").read_text() == (
        tmp_path / "cut" / "tuned.yaml"
    ).read_text()
