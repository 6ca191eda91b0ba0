"""``load_with_overrides`` (strict dotted keys on a raw file) and the one metrics
definition shared by ``summary_metrics`` and the batch."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from asvpilot.config import ConfigError, load_dataclass, load_with_overrides, load_yaml_file
from asvpilot.control.factory import NNConfig, SMCConfig
from asvpilot.runlog import COLUMNS, summary_metrics
from asvpilot_sim.batch import run_batch
from asvpilot_sim.scenario import ScenarioConfig, metrics, run_controller

from ..conftest import SCENARIOS

RAW = load_yaml_file(SCENARIOS / "realistic-circle.yaml")


def test_overrides_set_keys_as_if_the_file_said_so() -> None:
    raw = copy.deepcopy(RAW)
    s = load_with_overrides(
        ScenarioConfig,
        raw,
        {
            "plant.mass_scale": 1.2,  # inside a section the file has
            "initial.eta[2]": 0.5,  # an item of a list the file has
            "current.velocity_ned": [0.05, -0.02],  # a section the file leaves out
            "disturbance[0].scale[1]": 0.4,  # into a list of tagged sections
            "sanity.max_speed": 7.0,  # a section left out: its defaults, one key set
        },
        source="f.yaml",
    )
    assert raw == RAW  # the caller's mapping is not modified
    base = load_dataclass(ScenarioConfig, RAW, source="f.yaml")
    assert s.plant.mass_scale == 1.2 and s.initial.eta == (-5.0, -7.0, 0.5)
    assert s.current is not None and s.current.velocity_ned == (0.05, -0.02)
    assert s.disturbance[0].scale == (0.3, 0.4, 0.09)  # type: ignore[union-attr]
    assert s.sanity.max_speed == 7.0
    assert s.sanity.max_yaw_rate == base.sanity.max_yaw_rate
    assert dataclasses.replace(
        s, plant=base.plant, initial=base.initial, current=None, disturbance=base.disturbance,
        sanity=base.sanity,
    ) == base  # fmt: skip


def test_an_item_of_a_list_the_file_leaves_out_or_writes_short() -> None:
    entry = {"type": "nn", "name": "nn", "k": [3.0, 3.0, 0.3], "K_c": 8.0}
    loaded = load_dataclass(NNConfig, entry, source="f")
    c = load_with_overrides(NNConfig, entry, {"K_c[1]": 5.0}, source="f")
    assert c.K_c == (8.0, 5.0, 8.0)
    with pytest.raises(ConfigError, match="nu_max: expected a list written out"):
        load_with_overrides(NNConfig, {**entry, "nu_max": None}, {"nu_max[0]": 0.7}, source="f")
    smc = load_with_overrides(SMCConfig, {"type": "smc"}, {"L[2]": 9.0}, source="f")
    assert smc.L == (1.0, 5.0, 9.0)
    assert loaded.K_c == (8.0, 8.0, 8.0)


@pytest.mark.parametrize(
    ("key", "value", "where"),
    [
        ("plant.mass_scael", 1.0, "plant.mass_scael"),
        ("initial.eta[3]", 1.0, "initial.eta[3]"),
        ("plant.mass_scale", -1.0, "plant.mass_scale"),
        ("plant.mass_scale", "heavy", "plant.mass_scale"),
        ("disturbance[4].scale", [1, 1, 1], "disturbance[4]"),
        ("plant..x", 1.0, "plant..x"),
        ("trajectory.radius.x", 1.0, "trajectory.radius"),
    ],
)
def test_overrides_are_strict(key: str, value: object, where: str) -> None:
    with pytest.raises(ConfigError) as exc:
        load_with_overrides(ScenarioConfig, RAW, {key: value}, source="f.yaml")
    assert str(exc.value).startswith("f.yaml: ") and where in str(exc.value)


def _independent(data: np.ndarray, dt: float, w: tuple[float, float]) -> dict[str, float]:
    """The figures written out here from their definitions, row by row."""
    t = data[:, 0]
    ex, ey, ep = (data[:, COLUMNS.index(c)] for c in ("e_x", "e_y", "e_psi"))
    en = [math.sqrt(a * a + b * b + c * c) for a, b, c in zip(ex, ey, ep, strict=True)]
    rows = [i for i in range(len(t)) if w[0] - 1e-9 <= t[i] <= w[1] + 1e-9]
    tau = data[:, COLUMNS.index("tau_u")]
    tv = sum(abs(tau[i + 1] - tau[i]) for i in rows[:-1]) / (t[rows[-1]] - t[rows[0]])
    return {
        "rms": math.sqrt(sum(en[i] ** 2 for i in rows) / len(rows)),
        "iae": sum(en[:-1]) * dt,
        "tv_u": tv,
        "peak": max(en),
    }


def test_summary_metrics_follow_their_definitions() -> None:
    rng = np.random.default_rng(3)
    data = rng.normal(size=(200, len(COLUMNS)))
    data[:, 0] = np.arange(200) * 0.1
    got = summary_metrics(data, 0.1, (5.0, 15.0))
    ref = _independent(data, 0.1, (5.0, 15.0))
    assert got["rms_error_norm_ss"] == pytest.approx(ref["rms"], rel=1e-13)
    assert got["iae"] == pytest.approx(ref["iae"], rel=1e-13)
    assert got["tau_tv"][0] == pytest.approx(ref["tv_u"], rel=1e-13)
    assert got["peak_error_norm"] == pytest.approx(ref["peak"], rel=1e-15)


def test_batch_tau_effort_equals_the_scalar_runs() -> None:
    cfg = load_dataclass(ScenarioConfig, RAW, source="f")
    cfg = dataclasses.replace(cfg, duration=10.0)
    ctls = [c for c in cfg.controllers if c.name in ("smc", "pid")]
    res = run_batch([cfg] * len(ctls), ctls)
    for i, c in enumerate(ctls):
        m = metrics(run_controller(cfg, c), cfg)
        for a, axis in enumerate("uvr"):
            assert abs(res.metrics[f"tau_tv_{axis}"][i] - m["tau_tv"][a]) <= 1e-9, (c.name, axis)
            assert abs(res.metrics[f"tau_rms_{axis}"][i] - m["tau_rms"][a]) <= 1e-9
        assert max(m["tau_tv"]) > 0.0  # not trivially zero (surge, sway saturate early on)
