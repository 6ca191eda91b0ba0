"""The state estimator (asvpilot/estimation.py) and the sensor model (asvpilot_sim/sensors.py)."""

from __future__ import annotations

import math
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from asvpilot.config import load_dataclass
from asvpilot.control.factory import NNConfig, build_controller
from asvpilot.control.robust import RobustTerm
from asvpilot.control.xp import NUMPY
from asvpilot.estimation import (
    EstimatorConfig,
    StateEstimator,
    bandwidth,
    behind_estimator,
    build_estimator,
)
from asvpilot.frames import wrap_pi
from asvpilot.model import ModelConfig, build_params
from asvpilot_sim.sensors import JumpConfig, SensorModel, SensorsConfig, StreamConfig, is_imperfect

from ..conftest import SCENARIOS

PARAMS = build_params(ModelConfig())


def _truth(
    n: int, dt: float
) -> list[tuple[tuple[float, float, float], tuple[float, ...], tuple[float, ...]]]:
    """(eta, nu, tau) of the nominal model under a smooth force, integrated finely."""
    eta = [0.0, 0.0, 0.3]
    nu = [0.2, 0.0, 0.0]
    out = []
    for k in range(n):
        t = k * dt
        tau = (4.0 + math.sin(0.3 * t), 0.5 * math.cos(0.2 * t), 0.2 * math.sin(0.5 * t))
        out.append(((eta[0], eta[1], wrap_pi(eta[2])), (nu[0], nu[1], nu[2]), tau))
        h = dt / 20
        for _ in range(20):
            a = PARAMS.acceleration((nu[0], nu[1], nu[2]), tau)
            c, s = math.cos(eta[2]), math.sin(eta[2])
            eta = [
                eta[0] + h * (c * nu[0] - s * nu[1]),
                eta[1] + h * (s * nu[0] + c * nu[1]),
                eta[2] + h * nu[2],
            ]
            nu = [nu[i] + h * a[i] for i in range(3)]
    return out


def _est(**kw: float) -> StateEstimator:
    return build_estimator(EstimatorConfig(type="kalman"), **kw)


def test_estimate_follows_exact_measurements() -> None:
    """With exact measurements and the exact model the estimate stays within the small
    discretisation error of the truth (no lag, no bias)."""
    dt = 0.05
    est = _est()
    for eta, nu, tau in _truth(600, dt):
        e_hat, n_hat = est.step(eta, nu, tau, dt)
    assert np.allclose(e_hat, eta, atol=1e-3)
    assert np.allclose(n_hat, nu, atol=2e-3)


def _noisy_run(est: StateEstimator) -> tuple[np.ndarray, np.ndarray]:
    dt = 0.02
    rng = random.Random(3)
    errs, raw = [], []
    for k, (eta, nu, tau) in enumerate(_truth(5000, dt)):
        z_eta = (
            eta[0] + rng.gauss(0, 0.02),
            eta[1] + rng.gauss(0, 0.02),
            eta[2] + rng.gauss(0, 0.01),
        )
        z_nu = (nu[0] + rng.gauss(0, 0.02), nu[1] + rng.gauss(0, 0.02), nu[2] + rng.gauss(0, 0.005))
        # the estimator is told 0.5 N less than the plant got: an unmodelled force
        e_hat, n_hat = est.step(z_eta, z_nu, (tau[0] - 0.5, tau[1], tau[2]), dt)
        if k > 2500:
            errs.append([e_hat[0] - eta[0], n_hat[0] - nu[0]])
            raw.append([z_eta[0] - eta[0], z_nu[0] - nu[0]])
    return np.array(errs), np.array(raw)


def test_estimate_filters_noise_and_learns_an_unmodelled_force() -> None:
    """Noisy position/velocity, and 0.5 N of surge the model does not know: the estimate is
    several times closer to the truth than the measurements, and the unmodelled-acceleration
    state removes most of the velocity bias a filter without it has."""
    noise = {"sigma_position": 0.02, "sigma_velocity": 0.02, "sigma_heading": 0.01,
             "sigma_yaw_rate": 0.005}  # fmt: skip
    errs, raw = _noisy_run(_est(**noise))
    rms = np.sqrt(np.mean(errs**2, axis=0))
    assert np.all(rms < np.sqrt(np.mean(raw**2, axis=0)) / 3.0), rms
    frozen = EstimatorConfig(type="kalman", sigma_b=(1e-9, 1e-9, 1e-9), b0=1e-12)
    errs0, _ = _noisy_run(build_estimator(frozen, **noise))
    assert abs(errs[:, 1].mean()) < 0.3 * abs(errs0[:, 1].mean())


def test_a_held_sample_is_not_used_twice_and_a_jump_is_gated() -> None:
    dt = 0.1
    data = _truth(300, dt)
    est = _est()
    for eta, nu, tau in data[:200]:
        est.step(eta, nu, tau, dt)
    p_before = est.P[0][0]
    # the same measurement again: no update, so the position variance grows by the prediction
    eta, nu, tau = data[199]
    est.step(eta, nu, tau, dt)
    assert est.P[0][0] > p_before
    # a 3 m jump on the next fresh sample is rejected ...
    eta, nu, tau = data[200]
    e_hat, _ = est.step((eta[0] + 3.0, eta[1], eta[2]), nu, tau, dt)
    assert abs(e_hat[0] - eta[0]) < 0.05
    # ... and after gate_reset rejections in a row the filter accepts it
    for eta, nu, tau in data[201:260]:
        e_hat, _ = est.step((eta[0] + 3.0, eta[1], eta[2]), nu, tau, dt)
    assert abs(e_hat[0] - (eta[0] + 3.0)) < 0.2


def test_numpy_binding_equals_the_scalar_one() -> None:
    """The estimator is one kernel: bound to (N,) arrays it computes each vessel as the scalar
    estimator does."""
    dt = 0.05
    data = _truth(200, dt)
    scalars = [_est() for _ in range(3)]
    batch = _est()
    batch.xp = NUMPY
    offs = np.array([0.0, 0.5, -1.0])
    rng = random.Random(5)
    for eta, nu, tau in data:
        noise = [rng.gauss(0, 0.01) for _ in range(3)]
        outs = [
            s.step((eta[0] + o + n, eta[1], eta[2]), nu, tau, dt)
            for s, o, n in zip(scalars, offs, noise, strict=True)
        ]
        b = batch.step(
            (eta[0] + offs + np.array(noise), np.full(3, eta[1]), np.full(3, eta[2])),
            tuple(np.full(3, x) for x in nu),
            tuple(np.full(3, x) for x in tau),
            dt,
        )
        for i in range(3):
            assert b[0][0][i] == pytest.approx(outs[i][0][0], abs=1e-12)
            assert b[1][0][i] == pytest.approx(outs[i][1][0], abs=1e-12)


# ------------------------------------------------------------------ latency compensation


def _delayed_run(
    delays: tuple[int, int, int, int], assumed: tuple[int, int, int, int] | None
) -> np.ndarray:
    """Exact measurements, each stream ``delays`` steps late (x y, psi, u v, r), the filter
    compensating ``assumed`` (None: no compensation); RMS of the estimate's error against
    the truth now (x, y, psi, u, r), after the start."""
    dt = 0.02
    data = _truth(1200, dt)
    if assumed is None:
        cfg = EstimatorConfig(type="kalman")
    else:
        ages = (assumed[0] * dt, assumed[1] * dt, assumed[2] * dt, assumed[3] * dt)
        cfg = EstimatorConfig(type="kalman", compensate_latency=True, latency_s=ages)
    est = build_estimator(cfg, dt=dt)
    p, h, v, r = delays
    errs = []
    for k, (eta, nu, _tau) in enumerate(data):
        lp, lh, lv, lr = (data[max(0, k - d)] for d in (p, h, v, r))
        z_eta = (lp[0][0], lp[0][1], lh[0][2])
        z_nu = (lv[1][0], lv[1][1], lr[1][2])
        tau = data[k - 1][2] if k else data[0][2]  # the force applied since the last step
        e_hat, n_hat = est.step(z_eta, z_nu, tau, dt)
        if k > 400:
            errs.append([e_hat[0] - eta[0], e_hat[1] - eta[1], wrap_pi(e_hat[2] - eta[2]),
                         n_hat[0] - nu[0], n_hat[2] - nu[2]])  # fmt: skip
    return np.sqrt(np.mean(np.array(errs) ** 2, axis=0))


def test_latency_compensation_removes_the_lag_of_late_measurements() -> None:
    """Measurements 100 ms (position, velocity), 40 ms (heading) and 0 ms (yaw rate) late:
    the filter without compensation lags the truth by what the boat moved meanwhile; with it
    (each stream taken at the step it describes, then predicted to now with the forces
    applied since) the lag is gone, down to the discretisation error."""
    delays = (5, 2, 5, 0)
    lagged = _delayed_run(delays, None)
    fixed = _delayed_run(delays, delays)
    assert lagged[0] > 0.02 and lagged[2] > 0.005  # ~0.2 m/s x 0.1 s, ~0.1 rad/s x 0.04 s
    assert np.all(fixed[:3] < 1e-3) and np.all(fixed[:4] < lagged[:4] / 10.0), (fixed, lagged)
    assert fixed[4] < lagged[4]
    # the per-stream delays matter: the heading and yaw rate taken as 100 ms late too
    wrong = _delayed_run(delays, (5, 5, 5, 5))
    assert wrong[2] > 10.0 * fixed[2] and wrong[4] > 10.0 * fixed[4], (wrong, fixed)


def test_measurement_delays_resolve_from_the_configuration_or_the_sensors() -> None:
    from asvpilot.estimation import measurement_delays, sensor_latency

    sensors = SensorsConfig(
        position=StreamConfig(latency=0.15), yaw_rate=StreamConfig(latency=0.02)
    )
    lat = sensor_latency(sensors)
    assert lat == (0.15, 0.0, 0.0, 0.02)
    assert measurement_delays(EstimatorConfig(), 0.01, lat) == (0, 0, 0, 0)  # off by default
    on = EstimatorConfig(compensate_latency=True)
    assert measurement_delays(on, 0.01, lat) == (15, 0, 0, 2)  # rounded as the sensors round
    given = EstimatorConfig(compensate_latency=True, latency_s=(0.1, 0.1, 0.05, 0.0))
    assert measurement_delays(given, 0.02, lat) == (5, 5, 2, 0)
    with pytest.raises(ValueError, match="control period"):
        measurement_delays(on, None, lat)
    # off, or without latency: the filter is the one without compensation, bit for bit
    assert build_estimator(on, dt=0.01).delay == 0


def _step_both(
    batch: Any,
    scalars: list[Any],
    zs: list[float],
    eta: Any,
    nu: Any,
    tau: Any,
    dt: float,
    k: int = -1,
) -> None:
    """One step of three scalar filters (their x measurement ``zs``) and of the batch filter
    of the same three: bit for bit equal."""
    outs = [s.step((z, eta[1], eta[2]), nu, tau, dt) for s, z in zip(scalars, zs, strict=True)]
    b = batch.step(
        (np.array(zs), np.full(3, eta[1]), np.full(3, eta[2])),
        tuple(np.full(3, x) for x in nu),
        tuple(np.full(3, x) for x in tau),
        dt,
    )
    for i in range(3):
        for j in range(3):
            assert b[0][j][i] == outs[i][0][j] and b[1][j][i] == outs[i][1][j], (k, i, j)


def test_the_compensated_kernel_on_arrays_is_the_scalar_one_bit_for_bit() -> None:
    """One kernel: with delays (and fresh detection, held samples, a gated jump) the (N,)
    binding computes each vessel exactly as the scalar estimator does."""
    dt = 0.05
    data = _truth(240, dt)
    cfg = EstimatorConfig(type="kalman", compensate_latency=True, latency_s=(0.2, 0.1, 0.15, 0.0))
    scalars = [build_estimator(cfg, dt=dt) for _ in range(3)]
    batch = build_estimator(cfg, dt=dt)
    batch.xp = NUMPY
    offs = np.array([0.0, 0.5, -1.0])
    rng = random.Random(7)
    prev: list[float] = []
    for k, (eta, nu, tau) in enumerate(data):
        noise = [rng.gauss(0, 0.01) for _ in range(3)]
        jump = 3.0 if 100 <= k < 104 else 0.0  # a short GNSS jump (gated)
        held = k % 4 == 1  # every 4th sample a held value (no new sample)
        zs = [eta[0] + o + n + jump for o, n in zip(offs, noise, strict=True)]
        if held and prev:
            zs = prev
        prev = zs
        _step_both(batch, scalars, zs, eta, nu, tau, dt, k)
    assert scalars[0].delay == 4


def test_the_service_compensates_the_configured_latency_at_its_rate() -> None:
    est = _service(
        sensors=RTK, estimator=EstimatorConfig(compensate_latency=True, latency_s=(0.1,) * 4)
    ).core.tracker.estimator
    assert est is not None and est.estimator.delays == (5,) * 6  # 100 ms at 50 Hz
    late = SensorsConfig(position=StreamConfig(sigma=0.02, latency=0.06))
    est = _service(sensors=late, estimator=EstimatorConfig(compensate_latency=True))
    assert est.core.tracker.estimator.estimator.delays[:2] == (3, 3)  # type: ignore[union-attr]


# ------------------------------------------------------------------ wave filtering


def _wave_run(waves: Any, xp_batch: bool = False) -> np.ndarray:
    """Good measurements of the low-frequency motion plus a wave-frequency motion (5 mm,
    3.5 mm, 2 mrad at 5.4 rad/s, its velocity in the velocity streams); RMS of the estimate
    against the low-frequency truth (x, y, psi, u, r)."""
    from asvpilot.estimation import WaveModelConfig

    dt, w = 0.01, 5.4
    data = _truth(5000, dt)
    wm = None if waves is None else WaveModelConfig(omega=w, sigma=waves)
    cfg = EstimatorConfig(type="kalman", waves=wm)
    est = build_estimator(cfg, dt=dt, sigma_position=0.002, sigma_velocity=0.002,
                          sigma_heading=0.001, sigma_yaw_rate=0.001)  # fmt: skip
    errs = []
    for k, (eta, nu, tau) in enumerate(data):
        t = k * dt
        a, ad = 0.005 * math.sin(w * t), 0.005 * w * math.cos(w * t)
        z_eta = (eta[0] + a, eta[1] + 0.7 * a, eta[2] + 0.002 * math.sin(w * t + 1.0))
        c, s = math.cos(eta[2]), math.sin(eta[2])
        vx, vy = c * nu[0] - s * nu[1] + ad, s * nu[0] + c * nu[1] + 0.7 * ad
        z_nu = (c * vx + s * vy, -s * vx + c * vy, nu[2] + 0.002 * w * math.cos(w * t + 1.0))
        e_hat, n_hat = est.step(z_eta, z_nu, data[k - 1][2] if k else tau, dt)
        if k > 2000:
            errs.append([e_hat[0] - eta[0], e_hat[1] - eta[1], e_hat[2] - eta[2],
                         n_hat[0] - nu[0], n_hat[2] - nu[2]])  # fmt: skip
    return np.sqrt(np.mean(np.array(errs) ** 2, axis=0))


def test_the_wave_filter_keeps_the_wave_motion_out_of_the_low_frequency_estimate() -> None:
    """The plain filter follows good measurements, waves included; with the wave model the
    estimate the controller sees is the low-frequency motion (several times closer to it)."""
    plain = _wave_run(None)
    waves = _wave_run((0.005, 0.005, 0.002))
    assert plain[0] > 0.002 and plain[3] > 0.01  # the waves pass through the plain filter
    assert np.all(waves < plain / 4.0), (waves, plain)


def test_the_wave_filter_on_arrays_is_the_scalar_one_bit_for_bit() -> None:
    from asvpilot.estimation import WaveFilter, WaveModelConfig

    dt = 0.05
    data = _truth(200, dt)
    cfg = EstimatorConfig(
        type="kalman",
        waves=WaveModelConfig(omega=3.0, damping=0.15, sigma=(0.01, 0.02, 0.005)),
        compensate_latency=True,
        latency_s=(0.1, 0.0, 0.1, 0.0),
    )
    scalars = [build_estimator(cfg, dt=dt) for _ in range(3)]
    assert isinstance(scalars[0], WaveFilter)
    batch = build_estimator(cfg, dt=dt)
    batch.xp = NUMPY
    offs = np.array([0.0, 0.3, -0.2])
    rng = random.Random(11)
    for eta, nu, tau in data:
        noise = [rng.gauss(0, 0.01) for _ in range(3)]
        zs = [eta[0] + o + n for o, n in zip(offs, noise, strict=True)]
        _step_both(batch, scalars, zs, eta, nu, tau, dt)


def test_bandwidth_grows_as_the_position_gets_better() -> None:
    """The position measurement's -3 dB frequency: the more precise it is, the longer the
    filter follows it before integrating the velocity instead."""
    bw = [bandwidth(_est(sigma_position=s), 0.01) for s in (0.2, 0.02, 0.002)]
    assert 0.0 < bw[0] < bw[1] < bw[2]


def test_behind_the_estimator_the_nn_boundary_layer_is_widened() -> None:
    nn = load_dataclass(NNConfig, {"type": "nn", "k": [3, 3, 0.3]}, source="t")
    cfg = EstimatorConfig(nn_eps=0.2)
    assert behind_estimator(nn, cfg).eps == 0.2
    wide = load_dataclass(NNConfig, {"type": "nn", "eps": 0.5}, source="t")
    assert behind_estimator(wide, cfg).eps == 0.5


# ------------------------------------------------------------------ the discrete limit


def test_robust_slope_is_capped_by_the_discrete_limit() -> None:
    """(K_c + 1 + K_d / eps) dt / m + k dt <= rho, by hand for one axis."""
    rt = RobustTerm(
        mode="tanh",
        k_d=(1.5, 1.5, 1.5),
        eps=0.01,
        inertia=(25.8, 33.8, 2.76),
        rho=0.5,
        k=(3.0, 3.0, 0.3),
        K_c=(8.0, 8.0, 8.0),
    )
    s = rt.slopes(0.1)
    want_yaw = (0.5 * 2.76 / 0.1 - 2.76 * 0.3 - 9.0) / 1.5
    assert s[2] == pytest.approx(want_yaw, rel=1e-12)
    assert (8.0 + 1.0 + 1.5 * s[2]) * 0.1 / 2.76 + 0.3 * 0.1 == pytest.approx(0.5, rel=1e-12)
    # where the rate allows it, the configured eps: 1 / 0.01
    assert rt.slopes(0.001)[0] == 100.0
    # a period too long for the feedback gain alone: no in-layer slope at all
    assert rt.slopes(10.0) == (0.0, 0.0, 0.0)


def test_discrete_limit_zero_keeps_the_configured_layer() -> None:
    on = build_controller(load_dataclass(NNConfig, {"type": "nn"}, source="t"))
    off = build_controller(
        load_dataclass(NNConfig, {"type": "nn", "discrete_limit": 0}, source="t")
    )
    assert on.robust.slopes(0.1)[2] < 100.0  # type: ignore[attr-defined]
    assert off.robust.slopes(0.1) == (100.0, 100.0, 100.0)  # type: ignore[attr-defined]


# ------------------------------------------------------------------ sensors


def _sensors(**kw: object) -> SensorsConfig:
    return SensorsConfig(**kw)  # type: ignore[arg-type]


def test_sensor_model_is_deterministic_and_noisy_as_configured() -> None:
    cfg = _sensors(seed=4, position=StreamConfig(sigma=0.02), heading=StreamConfig(sigma=0.01))
    a, b = SensorModel(cfg, 0.01), SensorModel(cfg, 0.01)
    xs = []
    for _ in range(4000):
        ea, na = a.measure((1.0, 2.0, 0.5), (0.3, 0.0, 0.0))
        eb, nb = b.measure((1.0, 2.0, 0.5), (0.3, 0.0, 0.0))
        assert ea == eb and na == nb
        xs.append(ea[0] - 1.0)
    assert np.std(xs) == pytest.approx(0.02, rel=0.1)
    # velocity stream noise-free: body velocity rebuilt with the noisy heading
    assert na[0] != 0.3


def test_sensor_rates_latency_and_dropouts() -> None:
    dt = 0.01
    cfg = _sensors(
        position=StreamConfig(rate_hz=10.0),
        heading=StreamConfig(latency=0.05),
        yaw_rate=StreamConfig(dropout=0.5),
    )
    m = SensorModel(cfg, dt)
    seen = []
    for k in range(100):
        eta = (k * 0.01, 0.0, k * 0.001)
        nu = (0.0, 0.0, float(k))
        seen.append(m.measure(eta, nu))
    xs = [s[0][0] for s in seen]
    assert len(set(xs)) == 10  # 10 Hz out of 100 Hz: held for 10 steps
    assert xs[15] == pytest.approx(0.10)
    assert seen[40][0][2] == pytest.approx(0.035)  # heading 5 steps late
    rs = [s[1][2] for s in seen]
    held = sum(1 for i in range(1, 100) if rs[i] == rs[i - 1])
    assert 30 < held < 70  # about half the yaw-rate samples lost


def test_gnss_jumps_move_the_position_by_their_size() -> None:
    cfg = _sensors(seed=1, jumps=JumpConfig(rate_per_s=0.5, size=2.0, duration=1.0))
    m = SensorModel(cfg, 0.1)
    offs = [math.hypot(*m.measure((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))[0][:2]) for _ in range(400)]
    assert any(o == pytest.approx(2.0) for o in offs)
    assert any(o == 0.0 for o in offs)


def test_imperfect_sensors_turn_the_estimator_on() -> None:
    assert not is_imperfect(None, 100.0)
    assert not is_imperfect(_sensors(), 100.0)
    assert is_imperfect(_sensors(position=StreamConfig(rate_hz=10.0)), 100.0)
    assert is_imperfect(_sensors(velocity=StreamConfig(sigma=0.01)), 100.0)


def test_sensor_model_on_the_sitls_clock_follows_its_time() -> None:
    """The SITL steps the model once per frame with its sim time: a 10 Hz stream gives a new
    sample every 0.1 s of that time whatever the frames' lengths."""
    m = SensorModel(_sensors(position=StreamConfig(rate_hz=10.0)), 0.002)
    t, xs = 0.0, []
    rng = random.Random(3)
    while t < 1.0:
        xs.append(m.measure((t, 0.0, 0.0), (0.0, 0.0, 0.0), t)[0][0])
        t += rng.choice((0.001, 0.002, 0.005))
    assert len(set(xs)) == 10


def test_the_sensor_model_reproduces_its_golden_outputs_bit_for_bit() -> None:
    """tests/golden/sensors.json was recorded from the sensor model before its scalar and its
    vectorised implementation were folded into one kernel (tools/gen_sensor_golden.py): the
    offline path, the SITL's per-frame time (irregular frames, a repeated time) and the bank
    (vessels leaving it), every feature on, give the same bits."""
    import json

    from tools.gen_sensor_golden import GOLDEN, cases

    want = json.loads(GOLDEN.read_text())["cases"]
    got = cases()
    assert sorted(got) == sorted(want)
    for name, rec in want.items():
        assert got[name]["rows"] == rec["rows"], name  # the readable rows first
        assert got[name] == rec, name


# ------------------------------------------------------------------ the SITL


def _prepared(tmp_path: Path, sensors: bool) -> tuple[Any, Any]:
    import yaml

    from asvpilot_sim.sitl.runner import SitlOptions, prepare

    data = yaml.safe_load((SCENARIOS / "realism-circle-rtk.yaml").read_text())
    if not sensors:
        del data["sensors"]
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    opts = SitlOptions(config=str(path), outs=("udpout:127.0.0.1:9",), params=FAST)
    cfg, vehicle, _tr, _clock = prepare(opts)
    return cfg, vehicle


FAST = (("ASV_EKF_ORIGIN_S", 0.0), ("ASV_PREARM_S", 0.0))


def test_sitl_publishes_the_sensor_model_and_never_the_truth(tmp_path: Path) -> None:
    """With the scenario's sensors the SITL's LOCAL_POSITION_NED / ATTITUDE carry exactly the
    offline sensor model's output (same seed, same truth); the plant is untouched."""
    from asvpilot_sim.sitl.runner import FRAME_S

    cfg, v = _prepared(tmp_path, sensors=True)
    ref = SensorModel(cfg.sensors, FRAME_S)
    errs = []
    for k in range(500):
        t = k * FRAME_S
        v.telemetry.sense(t)
        eta, nu = ref.measure(v.plant.eta, v.plant.nu, t)
        lpn, att = v.state_messages(t)
        assert lpn.x == np.float32(eta[0]) and lpn.y == np.float32(eta[1])
        assert att.yaw == np.float32(eta[2]) and att.yawspeed == np.float32(nu[2])
        errs.append(lpn.x - v.plant.x)
    assert v.plant.eta == tuple(cfg.initial.eta)  # the truth is the plant's, unchanged
    assert np.std(errs) == pytest.approx(cfg.sensors.position.sigma, rel=0.15)
    _cfg, plain = _prepared(tmp_path, sensors=False)
    plain.telemetry.sense(0.0)
    lpn, _att = plain.state_messages(0.0)
    assert lpn.x == np.float32(plain.plant.x)  # without sensors: the plant's state


# ------------------------------------------------------------------ the service


RTK = SensorsConfig(
    position=StreamConfig(sigma=0.02),
    heading=StreamConfig(sigma=0.0087),
    velocity=StreamConfig(sigma=0.02),
    yaw_rate=StreamConfig(sigma=0.0035),
)


def _service(**control: Any) -> Any:
    from ..service.virtual import config, make

    return make(config(control=control, safety={"stale_timeout_s": 0.3}))


def test_the_service_runs_behind_the_estimator_when_its_sensors_say_so() -> None:
    """control.sensors / control.estimator: the scenario's rule, and the NN's widened layer."""
    on = _service(sensors=RTK).core.tracker
    assert on.estimator is not None and on.controller is on.estimator
    assert on.estimator.inner.robust.eps >= EstimatorConfig().nn_eps  # type: ignore[attr-defined]
    assert _service().core.tracker.estimator is None  # exact measurements: no filter
    assert (
        _service(sensors=RTK, estimator=EstimatorConfig(type="none")).core.tracker.estimator is None
    )
    assert _service(estimator=EstimatorConfig(type="kalman")).core.tracker.estimator is not None
    slow = SensorsConfig(position=StreamConfig(rate_hz=10.0))
    assert _service(sensors=slow).core.tracker.estimator is not None  # slower than 50 Hz


def test_a_lost_pose_is_neutral_within_the_stale_timeout_behind_the_estimator() -> None:
    """The filter could predict on; the service does not let it: staleness is judged on the
    poses received, neutral after one stale timeout, and the filter starts again (from the
    new position at once, no gating of a boat that moved) when the poses come back."""
    from asvpilot.service.safety import ServiceState

    from ..service.virtual import Script, drive

    run = _service(sensors=RTK)
    est = run.core.tracker.estimator
    assert est is not None
    script = Script(pose=(1.0, -2.0, 0.3))
    drive(run, script, 0.0, 2.0)
    assert run.core.safety.state is ServiceState.TRACKING
    script.poses = False
    drive(run, script, 2.001, 3.0)
    (fs,) = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    assert 0.3 < fs[0] - 2.0 <= 0.3 + 0.02 + 1e-9
    after = run.of("RC_CHANNELS_OVERRIDE", fs[0])
    assert after and all((m.chan1_raw, m.chan3_raw, m.chan4_raw) == (1500,) * 3 for _, m in after)
    assert est.tau == [0.0, 0.0, 0.0]  # what the next prediction would use: what went out
    script.poses, script.next_pose, script.pose = True, 3.0, (4.0, -2.0, 0.3)  # moved 3 m
    drive(run, script, 3.0, 3.1)  # 5 poses: fewer than gate_reset
    assert run.core.safety.state is ServiceState.TRACKING
    assert est.estimator.output()[0][0] == pytest.approx(4.0, abs=0.05)


def test_the_estimator_predicts_with_the_force_the_service_sent() -> None:
    from ..service.virtual import Script, drive

    run = _service(sensors=RTK)
    est = run.core.tracker.estimator
    assert est is not None
    drive(run, Script(pose=(9.0, 1.0, 1.6)), 0.0, 1.0)
    fmax = run.core.cfg.encoder.force_max
    sent = run.core.tracker.last_tau_norm
    assert est.tau == pytest.approx([sent[i] * fmax[i] for i in range(3)], abs=1e-12)
    assert any(abs(x) > 0.01 for x in est.tau)


def test_a_short_gnss_jump_is_gated_in_the_service() -> None:
    """A few position samples 2 m off (fewer than gate_reset) do not move the estimate."""
    from ..service.virtual import Script, drive

    run = _service(sensors=RTK)
    est = run.core.tracker.estimator
    assert est is not None
    script = Script(pose=(1.0, -2.0, 0.3))
    drive(run, script, 0.0, 2.0)
    script.pose = (3.0, -2.0, 0.3)
    drive(run, script, 2.001, 2.2)  # 10 samples at 50 Hz
    assert est.estimator.output()[0][0] == pytest.approx(1.0, abs=0.05)
    drive(run, script, 2.201, 3.0)  # it stays: after gate_reset rejections it is taken
    assert est.estimator.output()[0][0] == pytest.approx(3.0, abs=0.05)


def test_a_non_finite_estimate_is_a_fault_neutral_then_a_fresh_filter() -> None:
    """If the filter ever went non-finite the controller's output would too: the guard's
    fault (neutral at once), and tracking resumes with a reset filter after fault_hold_s."""
    from asvpilot.service.safety import ServiceState

    from ..service.virtual import Script, drive

    run = _service(sensors=RTK)
    est = run.core.tracker.estimator
    assert est is not None
    script = Script(pose=(1.0, -2.0, 0.3))
    drive(run, script, 0.0, 1.0)
    est.estimator.xhat[1] = math.nan  # the north velocity estimate
    drive(run, script, 1.001, 1.1)
    fs = [tr for tr in run.transitions() if tr[2] == "failsafe"]
    assert fs and "non-finite" in fs[0][3] and fs[0][0] <= 1.0 + 0.02 + 1e-9
    after = run.of("RC_CHANNELS_OVERRIDE", fs[0][0])
    assert after and all((m.chan1_raw, m.chan3_raw, m.chan4_raw) == (1500,) * 3 for _, m in after)
    drive(run, script, 1.101, 1.0 + run.core.cfg.safety.fault_hold_s + 0.5)
    assert run.core.safety.state is ServiceState.TRACKING
    assert all(math.isfinite(x) for x in est.estimator.xhat)


# ------------------------------------------------------------------ what the logs hold


class _Recording:
    """A controller that records the state it is given (and otherwise is ``inner``)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.given: list[tuple[float, ...]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def step(self, eta: Any, nu: Any, ref: Any, dt: float) -> Any:
        self.given.append((*eta, *nu))
        return self.inner.step(eta, nu, ref, dt)


def _service_csv(tmp_path: Path, **control: Any) -> tuple[list[str], np.ndarray, Any]:
    """service.csv of 1.5 s of the shell over the memory link (virtual time, noisy poses)."""
    import csv

    from ..service.test_shell import Loop
    from ..service.virtual import config

    loop = Loop(config(control=control, log={"run_dir": str(tmp_path)}))
    svc = loop.svc
    svc._open_run_dir()
    est = svc.core.tracker.estimator
    rec = None
    if est is not None:
        rec = est.inner = _Recording(est.inner)
    rng = random.Random(2)
    base = loop.script.pose

    def noisy(t: float) -> bool:  # a new noisy pose for every pair the script sends
        loop.script.pose = (base[0] + rng.gauss(0, 0.02), base[1] + rng.gauss(0, 0.02), base[2])
        return False

    loop.script.silent = noisy
    loop.run(1.5)
    svc.outputs.close("nn", {})
    assert svc.run_dir is not None
    with open(svc.run_dir / "service.csv", newline="") as fh:
        header, *rows = list(csv.reader(fh))
    return header, np.array(rows, dtype=float), rec


def test_service_csv_logs_the_estimate_beside_the_pose_it_received(tmp_path: Path) -> None:
    """Behind the estimator each row holds the pose received (x..r, as without it) and the
    estimate the controller was given (x_hat..r_hat), read back from the file."""
    from asvpilot.runlog import ESTIMATE_COLUMNS, SEGMENT_COLUMNS

    header, data, rec = _service_csv(tmp_path / "on", sensors=RTK)
    assert tuple(header) == SEGMENT_COLUMNS
    assert rec is not None and len(rec.given) == len(data) > 50
    col = header.index
    hat = data[:, [col(c) for c in ESTIMATE_COLUMNS]]
    np.testing.assert_allclose(hat, np.array(rec.given), rtol=1e-11, atol=1e-12)
    # the pose columns are the noisy measurement, the estimate is smoother than it
    x, x_hat = data[:, col("x")], data[:, col("x_hat")]
    assert np.std(np.diff(x)) > 3.0 * np.std(np.diff(x_hat))
    assert x_hat[0] == x[0] and np.all(x[1:] != x_hat[1:])  # the filter starts at the pose
    # without the estimator: the same columns, the estimate's empty (nan), the pose as before
    header0, data0, rec0 = _service_csv(tmp_path / "off")
    assert tuple(header0) == SEGMENT_COLUMNS and rec0 is None
    assert np.all(np.isnan(data0[:, [col(c) for c in ESTIMATE_COLUMNS]]))
    assert np.all(np.isfinite(data0[:, : col("segment") + 1]))


def test_offline_csv_logs_truth_measurement_and_estimate(tmp_path: Path) -> None:
    """asvpilot-sim run's <controller>.csv: the truth in x..r (and the errors), what the
    sensors reported in x_meas..r_meas, the estimate in x_hat..r_hat; no sensors: the truth
    only, as before."""
    import csv
    import dataclasses

    from asvpilot.runlog import COLUMNS, ESTIMATE_COLUMNS, MEASURED_COLUMNS
    from asvpilot_sim.scenario import load_scenario, run_controller, write_outputs

    cfg = load_scenario(SCENARIOS / "realism-circle-rtk.yaml")
    cfg = dataclasses.replace(cfg, duration=20.0, control_rate_hz=50.0, physics_rate_hz=500.0)
    nn = cfg.controllers[0]
    write_outputs(tmp_path / "noisy", [run_controller(cfg, nn)], cfg)
    with open(tmp_path / "noisy" / "nn.csv", newline="") as fh:
        header, *rows = list(csv.reader(fh))
    assert tuple(header) == (*COLUMNS, *MEASURED_COLUMNS, *ESTIMATE_COLUMNS)
    data = np.array(rows, dtype=float)[250:]  # after the filter has settled
    col = header.index
    truth, meas, hat = (data[:, col(c)] for c in ("x", "x_meas", "x_hat"))
    assert np.std(meas - truth) == pytest.approx(0.02, rel=0.15)  # the sensors' sigma
    assert np.sqrt(np.mean((hat - truth) ** 2)) < 0.5 * np.sqrt(np.mean((meas - truth) ** 2))
    plain = dataclasses.replace(cfg, sensors=None)
    write_outputs(tmp_path / "plain", [run_controller(plain, nn)], plain)
    with open(tmp_path / "plain" / "nn.csv", newline="") as fh:
        assert tuple(next(csv.reader(fh))) == COLUMNS
