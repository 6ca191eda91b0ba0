"""``asvpilot-sim tune``: equal budgets, the preset among the first candidates (so the
tuned entry is never worse on the training set), tuned entries that load, training on
scenarios and a sweep, named held-out sets (one the batch cannot run is skipped and
named), the cross-track objective, the README's table from the shipped study, resume."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from asvpilot.config import load_dataclass
from asvpilot.control.factory import PIDConfig
from asvpilot_sim import cli, tune
from asvpilot_sim.batch import UnsupportedOptionError, check_scenario
from asvpilot_sim.scenario import ScenarioConfig, load_scenario, run_controller
from asvpilot_sim.tune import render_table, run_tune
from asvpilot_sim.underactuated_run import run_figures

from ..conftest import SCENARIOS

pytest.importorskip("cma")

HERE = Path(__file__).resolve().parent
TUNE = HERE / "tiny-tune.yaml"
ROOT = HERE.parents[1]


def test_tune_writes_entries_that_load_and_beat_or_equal_the_presets(tmp_path: Path) -> None:
    assert cli.main(["tune", str(TUNE), "--out", str(tmp_path)]) == 0
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["budget"] == {"generations": 2, "population": 4, "evaluations_per_controller": 8}
    # training: the scenario file, the sweep's first sample (x 2 grid points), the 25 Hz run
    assert rep["sets"] == {"training": 4, "mismatched": 4, "circle": 1}
    hist = [json.loads(x) for x in (tmp_path / "history.jsonl").read_text().splitlines()]
    assert [h["generation"] for h in hist] == [1, 2]
    # every controller's generation is one batch: controllers x candidates x training runs
    assert all(h["vessels"] == 4 * 4 * 4 for h in hist)
    tuned = yaml.safe_load((tmp_path / "tuned.yaml").read_text())["controllers"]
    assert [c["name"] for c in tuned] == ["smc_tuned", "pid_tuned", "pid_pp_tuned", "nn_tuned"]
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
        assert e["mismatched"]["tuned"]["runs"] == 2 * 2  # samples x grid
        assert e["circle"]["preset"]["runs"] == 1
    # the pole-placement PID's tuned poles are what its run used: its gains follow them
    pp = scen.controllers[2]
    assert isinstance(pp, PIDConfig)
    assert pp.tuning == "pole_placement" and pp.bandwidth[0] != 0.5
    # every gain is a column of the stacked batch controller (K's kernels): no group apart
    assert rep["separate_groups"] == {}
    assert rep["skipped_sets"] == {}
    table = (tmp_path / "table.md").read_text()
    assert table == render_table(rep)
    for name in ("smc", "pid", "pid_pp", "nn"):
        assert f"| {name} | preset |" in table and f"| {name} | tuned |" in table


def test_a_held_out_set_the_batch_cannot_run_is_skipped_and_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse_circle(s: ScenarioConfig) -> None:
        if s.current is None and s.control_rate_hz == 50.0:  # the 'circle' set only
            raise UnsupportedOptionError("scenario.sensors = ...: not supported")
        check_scenario(s)

    monkeypatch.setattr("asvpilot_sim.tune.check_scenario", refuse_circle)
    rep = run_tune(TUNE, tmp_path, log=lambda s: None)
    assert rep["skipped_sets"] == {"circle": "scenario.sensors: not supported"}
    assert list(rep["sets"]) == ["training", "mismatched"]
    assert "Skipped (the batch cannot run them): circle" in (tmp_path / "table.md").read_text()


def test_training_set_the_batch_cannot_run_is_a_config_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def refuse(s: ScenarioConfig) -> None:
        raise UnsupportedOptionError("scenario.sensors = ...: not supported")

    monkeypatch.setattr("asvpilot_sim.tune.check_scenario", refuse)
    assert cli.main(["tune", str(TUNE), "--out", str(tmp_path)]) == 2


def test_cross_track_objective_matches_the_scalar_path_figures() -> None:
    """The batch part's cross-track RMS (trace at ~10 Hz) against docs/underactuated.md's
    figure of the scalar run (every row), on a short Otter run off the path."""
    cfg = load_scenario(SCENARIOS / "otter-circle-current.yaml")
    act = dataclasses.replace(
        cfg.actuators, twin=dataclasses.replace(cfg.actuators.twin, tau_n_s=0.0)
    )
    cfg = dataclasses.replace(cfg, duration=12.0, actuators=act)
    ctls = [c for c in cfg.controllers if c.name in ("una_nn", "los_pid")]
    got = tune._batch_part([cfg] * len(ctls), ctls, True)
    for i, c in enumerate(ctls):
        want = run_figures(cfg, run_controller(cfg, c))["cross_track_rms"]
        assert want > 0.05  # started 2 m off: a figure that can be wrong
        assert got["cross_track_rms"][i] == pytest.approx(want, rel=0.03)
        assert np.isfinite(got["tau_tv_u"][i]) and got["tau_tv_v"][i] == 0.0


def _readme_table() -> str:
    text = (ROOT / "README.md").read_text()
    a = text.index("<!-- tune-table:start -->") + len("<!-- tune-table:start -->\n")
    return text[a : text.index("<!-- tune-table:end -->")]


def test_readme_results_table_is_the_shipped_study() -> None:
    rep: dict[str, Any] = json.loads(
        (ROOT / "docs" / "tune-realistic-noisy-report.json").read_text()
    )
    assert _readme_table() == render_table(rep)
    # the study it reports is the shipped tune file's, every held-out set evaluated
    cfg, _ = tune.load_tune(ROOT / "config" / "tune" / "realistic-noisy.yaml")
    assert rep["study"] == cfg.name
    assert rep["budget"]["evaluations_per_controller"] == cfg.generations * cfg.population
    assert set(rep["controllers"]) == {c.entry.name for c in cfg.controllers}
    assert list(rep["sets"]) == ["training", *(s.name for s in cfg.evaluation)]
    assert rep["skipped_sets"] == {}


def test_noisy_study_trains_with_noise_and_holds_out_what_it_trains_on() -> None:
    """config/tune/realistic-noisy.yaml: RTK-noise runs (behind the estimator) beside
    noise-free ones at 100 and 50 Hz in training; no held-out run is a training run, and no
    noisy training run shares a held-out noisy run's seed; the lawnmower, the square and a
    noisy reference no run trains on are held out."""
    path = ROOT / "config" / "tune" / "realistic-noisy.yaml"
    cfg, _ = tune.load_tune(path)
    train = [s for ts in cfg.training for s in tune._scenarios(ts, path, "training")]
    held = {e.name: tune._scenarios(e, path, "evaluation") for e in cfg.evaluation}
    noisy = [s for s in train if s.sensors is not None]
    assert noisy and all(s.estimating for s in noisy)
    assert {s.control_rate_hz for s in noisy} == {s.control_rate_hz for s in train} == {50.0, 100.0}
    assert len(noisy) < len(train)  # noise-free runs too
    held_seeds = {s.sensors.seed for runs in held.values() for s in runs if s.sensors}
    assert held_seeds and not held_seeds & {s.sensors.seed for s in noisy if s.sensors}
    for runs in held.values():
        for s in runs:
            assert all(s != t for t in train)
    assert {"lawnmower", "square", "rtk-lawnmower"} <= set(held)
    assert held["square"][0].trajectory.blend_time == 2.0  # type: ignore[union-attr]
    trained_refs = {repr(s.trajectory) for s in noisy}
    assert repr(held["rtk-lawnmower"][0].trajectory) not in trained_refs
    assert held["rtk-lawnmower"][0].sensors is not None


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
