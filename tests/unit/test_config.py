"""Strict loading: every bad input names the file, the key and what was expected."""

from pathlib import Path

import pytest

from asvpilot.config import ConfigError, load_dataclass
from asvpilot.control.factory import NNConfig
from asvpilot_sim.scenario import ScenarioConfig, load_scenario

from ..conftest import SCENARIOS

GOOD = """
name: t
duration: 10.0
trajectory: {type: circle, radius: 5.0, omega: 0.1}
controllers:
  - {type: nn, name: a}
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_scenarios_load(path: Path) -> None:
    cfg = load_scenario(path)
    assert cfg.controllers and cfg.duration > 0


def test_minimal_scenario_gets_defaults(tmp_path: Path) -> None:
    cfg = load_scenario(_write(tmp_path, GOOD))
    assert cfg.control_rate_hz == 100.0 and cfg.plant.parameters == "skjetne2004"
    nn = cfg.controllers[0]
    assert isinstance(nn, NNConfig) and nn.K_c == (8.0, 8.0, 8.0) and nn.robust == "tanh"


D = "duration: 10.0"


@pytest.mark.parametrize(
    ("new", "key", "expected"),
    [
        ("duration: -1.0", "duration", "a number > 0"),
        (D + "\nbogus: 1", "bogus", "unknown key"),
        (D + "\ncontrol_rate_hz: fast", "control_rate_hz", "a number"),
        (D + "\ncontrol_rate_hz: true", "control_rate_hz", "a number"),
        (D + "\nplant: {parameters: titanic}", "plant.parameters", "one of"),
        (D + "\nplant: {mass_scale: -1}", "plant.mass_scale", "> 0"),
        (D + "\nplant: {overrides: {m99: 1}}", "plant.overrides.m99", "known parameter"),
        (D + "\ninitial: {eta: [1, 2]}", "initial.eta", "list of 3"),
        (D + "\nactuator_limits: {tau_max: [8, 4]}", "actuator_limits.tau_max", "list of 3"),
        (
            D + "\nactuator_limits: {tau_max: [8, 4, 2], tau_min: [9, -4, -2]}",
            "actuator_limits",
            "tau_min < tau_max",
        ),
        (D + "\ndisturbance: [{type: hurricane}]", "disturbance[0].type", "one of"),
        (D + "\ncurrent: {velocity_ned: [0.1, 0], period: 0}", "current.period", "> 0"),
        (D + "\nmetrics: {ss_window: [5, 50]}", "", "ss_window"),
        (D + "\ncontrol_rate_hz: .nan", "control_rate_hz", "finite"),
    ],
)
def test_bad_scenarios_name_file_and_key(tmp_path: Path, new: str, key: str, expected: str) -> None:
    path = _write(tmp_path, GOOD.replace(D, new))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert info.value.key == key
    assert expected in msg


@pytest.mark.parametrize(
    ("ctl", "key", "expected"),
    [
        ("{type: nn, K_c: -1}", "controllers[0].K_c[0]", "> 0"),
        ("{type: nn, k: [1, 2]}", "controllers[0].k", "list of 3"),
        ("{type: nn, Gamma: [1, 2]}", "controllers[0].Gamma", "9 diagonal"),
        ("{type: nn, learning_law: sigma}", "controllers[0]", "sigma > 0"),
        ("{type: nn, eps: 0}", "controllers[0].eps", "> 0"),
        ("{type: nn, robust: fuzzy}", "controllers[0].robust", "one of"),
        ("{type: lqr}", "controllers[0].type", "one of 'nn', 'pid', 'smc'"),
        ("{type: pid, K_P: [1, 1, -1]}", "controllers[0].K_P[2]", ">= 0"),
        ("{type: smc, nominal: {parameters: nope}}", "controllers[0].nominal.parameters", "one of"),
        ("{type: nn, gains: 3}", "controllers[0].gains", "unknown key"),
    ],
)
def test_bad_controllers(tmp_path: Path, ctl: str, key: str, expected: str) -> None:
    path = _write(tmp_path, GOOD.replace("{type: nn, name: a}", ctl))
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == key
    assert expected in str(info.value)
    assert str(path) in str(info.value)


def test_duplicate_keys_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD + "duration: 20.0\n")
    with pytest.raises(ConfigError, match="duplicate key 'duration'"):
        load_scenario(path)


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match=r"valid YAML \(line 2"):
        load_scenario(_write(tmp_path, "name: x\n  bad: [\n"))


def test_required_key_missing(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as info:
        load_scenario(_write(tmp_path, "name: t\nduration: 5\ncontrollers: [{type: nn}]\n"))
    assert info.value.key == "trajectory" and "required" in str(info.value)


def test_gamma_forms() -> None:
    diag = load_dataclass(NNConfig, {"type": "nn", "Gamma": 2}, source="x")
    assert diag.Gamma == (2.0,) * 9
    full = load_dataclass(
        NNConfig,
        {"type": "nn", "Gamma": [[float(i == j) for j in range(9)] for i in range(9)]},
        source="x",
    )
    assert len(full.Gamma) == 9 and full.Gamma[0][0] == 1.0
    with pytest.raises(ConfigError, match="symmetric"):
        bad = [[float(i == j) for j in range(9)] for i in range(9)]
        bad[0][1] = 3.0
        load_dataclass(NNConfig, {"type": "nn", "Gamma": bad}, source="x")


def test_docs_schema_is_current(root: Path) -> None:
    """docs/config.md is generated from the dataclasses: regenerate with tools/gen_docs.py."""
    from tools.gen_docs import render

    assert (root / "docs" / "config.md").read_text() == render()


def test_scenario_config_is_frozen(tmp_path: Path) -> None:
    cfg = load_scenario(_write(tmp_path, GOOD))
    with pytest.raises(AttributeError):
        cfg.duration = 3.0  # type: ignore[misc]
    assert isinstance(cfg, ScenarioConfig)
