"""The batch accepts ``sensors:`` and ``estimator:``: each vessel equals its scalar run to 1e-9.

Same seeds give the same noise: every vessel of the batch has its own seeded sensor model, and
the vessels that estimate run behind the stacked scalar estimator. The vessels differ in
everything the sensor model and the estimator have (noise, bias, rates, latency, dropouts,
jumps, lag, seeds, estimator on and off, its noise levels).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from asvpilot.estimation import EstimatorConfig, JumpConfig, SensorsConfig, StreamConfig
from asvpilot.runlog import COLUMNS
from asvpilot_sim.batch import check_scenario, run_batch
from asvpilot_sim.scenario import ScenarioConfig, load_scenario, metrics, run_controller

from ..conftest import SCENARIOS

TOL = 1e-9


def _base() -> ScenarioConfig:
    cfg = load_scenario(SCENARIOS / "realism-circle-rtk.yaml")
    return dataclasses.replace(cfg, duration=4.0, control_rate_hz=50.0, physics_rate_hz=500.0)


def _vessels() -> list[tuple[ScenarioConfig, Any]]:
    base = _base()
    assert base.sensors is not None
    rtk = base.sensors
    nn, smc, pid = base.controllers
    slow = dataclasses.replace(
        rtk,
        seed=7,
        position=StreamConfig(sigma=0.05, bias=0.02, rate_hz=10.0, latency=0.04, dropout=0.1),
        heading=StreamConfig(sigma=0.01, rate_hz=25.0, dropout=0.05),
        jumps=JumpConfig(rate_per_s=0.5, size=1.5, duration=1.0),
        lag=0.1,
    )
    out = [
        (base, nn),
        (dataclasses.replace(base, sensors=dataclasses.replace(rtk, seed=19)), nn),
        (dataclasses.replace(base, sensors=slow), nn),
        (base, smc),
        (dataclasses.replace(base, sensors=slow), smc),
        (dataclasses.replace(base, estimator=EstimatorConfig(type="none")), pid),
        (
            dataclasses.replace(
                base,
                sensors=slow,
                estimator=EstimatorConfig(sigma_position=0.1, sigma_a=(0.01, 0.01, 0.005)),
            ),
            pid,
        ),
        (dataclasses.replace(base, sensors=None, estimator=EstimatorConfig(type="kalman")), pid),
    ]
    return out


def _close(a: Any, b: Any) -> bool:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= TOL * (1.0 + np.abs(b))))


@pytest.mark.slow
def test_batch_with_sensors_and_estimator_equals_the_scalar_runs() -> None:
    vessels = _vessels()
    for cfg, _ in vessels:
        check_scenario(cfg)  # sensors and estimator are accepted
    res = run_batch([v[0] for v in vessels], [v[1] for v in vessels], trace=range(len(vessels)))
    for i, (cfg, ctl) in enumerate(vessels):
        log = run_controller(cfg, ctl)
        assert _close(res.traces[i], log.data), (i, ctl.name)
        ref = metrics(log, cfg)
        assert _close(res.metrics["rms_error_norm_ss"][i], ref["rms_error_norm_ss"]), i
        for a, axis in enumerate("uvr"):
            assert _close(res.metrics[f"tau_tv_{axis}"][i], ref["tau_tv"][a]), (i, axis)
    # the sensors act: another seed, or no noise, is another run
    cmd = slice(COLUMNS.index("tau_cmd_u"), COLUMNS.index("tau_cmd_r") + 1)
    assert not _close(res.traces[0][:, cmd], res.traces[1][:, cmd])
    plain = run_batch([dataclasses.replace(_base(), sensors=None)], [vessels[0][1]], trace=[0])
    assert not _close(plain.traces[0][:, cmd], res.traces[0][:, cmd])


def test_a_preset_with_sensors_runs_in_the_batch_as_offline() -> None:
    """realism-circle-rtk (estimator: auto, on) as a batch of its three controllers, 1 s."""
    cfg = dataclasses.replace(_base(), duration=1.0)
    res = run_batch([cfg] * 3, list(cfg.controllers), trace=range(3))
    for i, ctl in enumerate(cfg.controllers):
        assert _close(res.traces[i], run_controller(cfg, ctl).data), ctl.name


def test_the_vectorised_sensor_model_is_the_scalar_one_bit_for_bit() -> None:
    """SensorBank (the batch's) and SensorModel (the runner's and the SITL's) are the two
    bindings of the one kernel (``asvpilot_sim.sensors._measure``, numpy and floats): every
    vessel of a bank gives exactly its scalar model's samples, with every feature on (noise,
    bias, rates, latency, dropouts, jumps, lag), and keeps doing so after vessels leave the
    bank (the block draws per vessel and the holders' ``keep`` are the bank's plumbing)."""
    import math

    from asvpilot_sim.sensors import SensorBank, SensorModel

    base = _base().sensors
    assert base is not None
    cfgs = [
        base,
        dataclasses.replace(base, seed=5, lag=0.2, jumps=JumpConfig(rate_per_s=1.0, size=2.0)),
        SensorsConfig(
            seed=9,
            position=StreamConfig(sigma=0.05, bias=0.02, rate_hz=10.0, latency=0.06, dropout=0.3),
            heading=StreamConfig(sigma=0.01, rate_hz=25.0, latency=0.02, dropout=0.1),
            velocity=StreamConfig(sigma=0.02, bias=0.01, dropout=0.2),
            yaw_rate=StreamConfig(sigma=0.003, latency=0.04, dropout=0.5),
            jumps=JumpConfig(rate_per_s=0.5, size=1.5, duration=1.0),
            lag=0.1,
        ),
        SensorsConfig(),
    ]
    dt = 0.02
    bank = SensorBank(cfgs, dt)
    singles = [SensorModel(c, dt) for c in cfgs]
    alive = list(range(len(cfgs)))
    for k in range(1500):
        if k == 700:  # vessel 1 leaves the batch
            alive = [0, 2, 3]
            bank.keep(np.array([0, 2, 3]))
        t = k * dt
        states = [
            (10 * math.cos(0.05 * t) + i, 10 * math.sin(0.05 * t), 0.05 * t + 1.0, 0.5, 0.01, 0.05)
            for i in alive
        ]
        got = bank.measure_arrays(*(np.array([s[j] for s in states]) for j in range(6)))
        for row, i in enumerate(alive):
            eta, nu = singles[i].measure(states[row][:3], states[row][3:])
            assert [float(g[row]) for g in got] == [*eta, *nu], (k, i)


def test_batch_with_latency_compensation_equals_the_scalar_runs() -> None:
    """estimator.compensate_latency in the batch: the stacked kernel with its histories of
    measurements and forces gives each vessel's scalar run (latency preset, 2 s at 50 Hz;
    position, heading and velocity 150 ms late, the yaw rate 20 ms)."""
    cfg = load_scenario(SCENARIOS / "realism-circle-latency.yaml")
    cfg = dataclasses.replace(cfg, duration=2.0, control_rate_hz=50.0, physics_rate_hz=500.0)
    on = dataclasses.replace(cfg, estimator=EstimatorConfig(compensate_latency=True))
    assert on.sensors is not None
    seed = dataclasses.replace(on, sensors=dataclasses.replace(on.sensors, seed=3))
    nn, smc, _pid = cfg.controllers
    vessels = [(on, nn), (seed, nn), (on, smc)]
    res = run_batch([v[0] for v in vessels], [v[1] for v in vessels], trace=range(3))
    for i, (c, ctl) in enumerate(vessels):
        assert _close(res.traces[i], run_controller(c, ctl).data), (i, ctl.name)
    # the compensation acts: without it the same vessel is another run
    off = run_batch([cfg], [nn], trace=[0])
    cmd = slice(COLUMNS.index("tau_cmd_u"), COLUMNS.index("tau_cmd_r") + 1)
    assert not _close(off.traces[0][:, cmd], res.traces[0][:, cmd])
    # vessels with different delays cannot share the stacked kernel: a clear error
    other = dataclasses.replace(
        on, estimator=EstimatorConfig(compensate_latency=True, latency_s=(0.1, 0.1, 0.1, 0.1))
    )
    with pytest.raises(ValueError, match="same estimator delays"):
        run_batch([on, other], [nn, nn])


def test_batch_with_the_wave_filter_equals_the_scalar_runs() -> None:
    """estimator.waves on the out-of-class hull (osv-circle, its waves; 3 s): the stacked
    WaveFilter gives each vessel's scalar run."""
    from asvpilot.estimation import WaveModelConfig

    cfg = load_scenario(SCENARIOS / "osv-circle.yaml")
    est = EstimatorConfig(type="kalman", waves=WaveModelConfig(omega=5.4, sigma=(5e-4, 5e-4, 2e-4)))
    on = dataclasses.replace(cfg, duration=3.0, estimator=est)
    ctls = [c for c in cfg.controllers if c.name in ("nn", "smc_tuned")]
    res = run_batch([on] * 2, ctls, trace=range(2))
    for i, ctl in enumerate(ctls):
        assert _close(res.traces[i], run_controller(on, ctl).data), ctl.name
