"""The batch simulator equals the scalar offline runner, vessel by vessel, to 1e-9.

Every controller entry of every shipped scenario preset is run as a batch of one and
compared with :func:`asvpilot_sim.scenario.run_controller` (full trace, metrics, divergence),
or must be refused cleanly as "not supported". A batch of many different vessels (plant
parameters, limits, currents, disturbances, initial states, trajectories, gains, every
learning law and option) is compared member by member, with a diverging member that must
not disturb the others; so is a batch of issue 13's NN options (shaping, extended regressor,
physical box, normalised law, auxiliary anti-windup) on saturating vessels.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from asvpilot.control.factory import NNConfig, PIDConfig, ProjectionConfig, SMCConfig
from asvpilot.model import ModelConfig
from asvpilot.trajectory import CircleConfig
from asvpilot_sim.batch import UnsupportedOptionError, check_controller, check_scenario, run_batch
from asvpilot_sim.batch.controllers import BatchController
from asvpilot_sim.disturbance import (
    ConstantDisturbanceConfig,
    CurrentConfig,
    PaperEllipseDisturbanceConfig,
    RandomDisturbanceConfig,
)
from asvpilot_sim.scenario import (
    ActuatorLimitsConfig,
    InitialConfig,
    SanityConfig,
    ScenarioConfig,
    load_scenario,
    metrics,
    run_controller,
)

from ..conftest import SCENARIOS

TOL = 1e-9
PRESETS = sorted(SCENARIOS.glob("*.yaml"))


def _close(a: Any, b: Any) -> bool:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= TOL * (1.0 + np.abs(b))))


def _assert_same(res: Any, i: int, cfg: ScenarioConfig, ctl: Any) -> None:
    log = run_controller(cfg, ctl)
    ref = metrics(log, cfg)
    assert bool(res.diverged[i]) == log.diverged, ctl.name
    if log.diverged:
        assert log.diverged_at is not None
        assert math.isclose(res.diverged_at[i], log.diverged_at, rel_tol=TOL, abs_tol=TOL)
    else:
        for key in ("rms_error_norm_ss", "max_error_norm_ss", "peak_error_norm", "iae"):
            assert _close(res.metrics[key][i], ref[key]), (ctl.name, key)
        tau = [res.metrics[f"max_abs_tau_{a}"][i] for a in "uvr"]
        assert _close(tau, ref["max_abs_tau"]), ctl.name
    assert int(res.substeps[i]) == log.substeps, ctl.name
    trace = res.traces[i]
    rows = log.data.shape[0]
    assert _close(trace[:rows], log.data), ctl.name
    assert np.all(np.isnan(trace[rows:])), "rows after a divergence must stay empty"


@pytest.mark.parametrize("path", PRESETS, ids=[p.stem for p in PRESETS])
def test_every_preset_controller_batch_of_one_equals_scalar(path: Path) -> None:
    cfg = load_scenario(path)
    # at most 1 s and 1000 control steps: the literal law's violent transient (paper presets at
    # 1-5 kHz) amplifies the last-bit difference between numpy's and libm's tanh past 1e-9
    # beyond that, without any difference in the arithmetic
    duration = min(cfg.duration, 1.0, 1000.0 / cfg.control_rate_hz)
    cfg = dataclasses.replace(
        cfg, duration=duration, metrics=dataclasses.replace(cfg.metrics, ss_window=None)
    )
    supported = []
    for ctl in cfg.controllers:
        try:
            check_controller(ctl)
            check_scenario(cfg)
        except UnsupportedOptionError as exc:
            assert "not supported" in str(exc)
            with pytest.raises(UnsupportedOptionError):
                run_batch([cfg], [ctl])
            continue
        supported.append(ctl)
    if not supported:  # every controller (or the scenario itself) refused cleanly, above
        return
    # a batch of one for the first, and all of them side by side in one batch
    one = run_batch([cfg], supported[:1], trace=[0])
    _assert_same(one, 0, cfg, supported[0])
    res = run_batch([cfg] * len(supported), supported, trace=range(len(supported)))
    for i, ctl in enumerate(supported):
        _assert_same(res, i, cfg, ctl)


def _variants() -> list[tuple[ScenarioConfig, Any]]:
    """Vessels that differ in everything a batch allows to differ, two per controller name."""
    base = load_scenario(SCENARIOS / "realistic-figure-eight.yaml")
    base = dataclasses.replace(base, duration=0.6, control_rate_hz=50.0, physics_rate_hz=500.0)
    out: list[tuple[ScenarioConfig, Any]] = []
    nn = base.controllers[0]
    assert isinstance(nn, NNConfig)
    ctls: list[Any] = [
        nn,
        dataclasses.replace(
            nn,
            name="nn_paper",
            learning_law="paper38",
            sigma=0.0,
            robust="paper",
            K_d=(0.3, 0.2, 0.1),
            anti_windup="off",
        ),
        dataclasses.replace(nn, name="nn_numeric", nu_c_dot="numeric", robust="sign"),
        dataclasses.replace(
            nn,
            name="nn_full_gamma",
            learning_law="paper38",
            sigma=0.0,
            Gamma=tuple(
                tuple(1.0 if i == j else (0.1 if abs(i - j) == 1 else 0.0) for j in range(9))
                for i in range(9)
            ),
        ),
        dataclasses.replace(
            nn,
            name="nn_projection",
            learning_law="projection",
            sigma=0.0,
            nu_max=None,
            projection=ProjectionConfig(w_min=(-5.0,) * 9, w_max=(40.0,) * 9, radius=30.0),
            w0=(20.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0),
            learning=True,
        ),
        dataclasses.replace(nn, name="nn_frozen", learning=False, w0=(1.0,) * 9),
        PIDConfig(type="pid", name="pid"),
        PIDConfig(type="pid", name="pid_no_aw", K_P=(20.0, 20.0, 5.0), anti_windup=False),
        SMCConfig(type="smc", name="smc_sgn"),
        SMCConfig(
            type="smc",
            name="smc_bl",
            boundary_layer=0.05,
            nominal=ModelConfig(mass_scale=1.2, damping_scale=0.8),
        ),
    ]
    rng = np.random.default_rng(1)
    for k, ctl in enumerate(ctls):
        for j in (0, 1) if k == 0 else (k % 2,):
            ms, ds = (float(x) for x in rng.uniform(0.7, 1.3, 2))
            cur = CurrentConfig(
                velocity_ned=(float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1))),
                magnitude_variation=0.3 * j,
                direction_variation=0.5 * j,
                period=50.0 + j,
            )
            sc = dataclasses.replace(
                base,
                plant=ModelConfig(
                    parameters="tee_ge2006" if j else "skjetne2004", mass_scale=ms, damping_scale=ds
                ),
                current=cur,
                disturbance=(
                    RandomDisturbanceConfig(
                        type="random",
                        bound=(0.8, 0.6, 0.15),
                        seed=int(rng.integers(100)),
                        components=3,
                    ),
                    PaperEllipseDisturbanceConfig(type="paper_ellipse", scale=(0.2, 0.1, j * 0.1)),
                    ConstantDisturbanceConfig(type="constant", tau_d=(0.1 * j, -0.1, 0.0)),
                ),
                actuator_limits=ActuatorLimitsConfig(tau_max=(8.0 + j, 4.0, 2.5 - j)),
                initial=InitialConfig(
                    eta=tuple(float(x) for x in rng.uniform(-3, 3, 3)),  # type: ignore[arg-type]
                    nu=(0.1 * j, 0.0, 0.0),
                ),
                sanity=SanityConfig(max_speed=100.0 - j, max_substeps=20000 - j),
                trajectory=base.trajectory
                if j == 0
                else CircleConfig(type="circle", radius=8.0, omega=0.04),
            )
            out.append(
                (
                    sc,
                    dataclasses.replace(ctl, K_c=(8.0 + j, 8.0, 8.0))
                    if isinstance(ctl, NNConfig)
                    else ctl,
                )
            )
    return out


def test_every_member_of_a_mixed_batch_equals_scalar() -> None:
    vessels = _variants()
    # one vessel whose learning gain makes it diverge: frozen and reported, others untouched
    sc, nn = vessels[0]
    bad = dataclasses.replace(
        nn,
        name="nn_wild",
        Gamma=(1e7,) * 9,
        nu_max=None,
        k=(50.0,) * 3,
        K_c=(500.0,) * 3,
        anti_windup="off",
    )
    bad_sc = dataclasses.replace(
        sc,
        actuator_limits=None,
        initial=InitialConfig(eta=(20.0, -20.0, 3.0)),
        sanity=SanityConfig(max_speed=3.0, max_substeps=30),
    )
    vessels.append((bad_sc, bad))
    scen = [v[0] for v in vessels]
    ctls = [v[1] for v in vessels]
    res = run_batch(scen, ctls, trace=range(len(vessels)))
    assert res.diverged[-1], "the wild vessel was expected to diverge"
    assert not res.diverged[:-1].any()
    for i, (sc_i, ctl_i) in enumerate(vessels):
        _assert_same(res, i, sc_i, ctl_i)


def test_future_option_is_refused_not_run() -> None:
    """A scenario field the batch does not know is accepted only at its default value; a
    controller the batch cannot build (an unknown kind) is refused. (Controller options need
    no list: the batch builds every vessel's controller with the scalar factory.)"""
    cfg = load_scenario(SCENARIOS / "realistic-circle.yaml")
    nn = cfg.controllers[0]
    with pytest.raises(UnsupportedOptionError, match="not supported"):
        check_controller(object())
    plant_future = dataclasses.make_dataclass(
        "FutureScenario",
        [("waves", Any, dataclasses.field(default=None))],
        bases=(ScenarioConfig,),
        frozen=True,
        kw_only=True,
    )
    sfields = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
    check_scenario(plant_future(**sfields))
    with pytest.raises(UnsupportedOptionError, match="waves"):
        run_batch([plant_future(**sfields, waves={"type": "jonswap"})], [nn])
    thrusters = load_scenario(SCENARIOS / "realistic-circle-thrusters.yaml")
    with pytest.raises(UnsupportedOptionError, match="actuators"):
        run_batch([thrusters], [nn])


def test_vessels_that_cannot_share_a_batch_are_refused() -> None:
    cfg = load_scenario(SCENARIOS / "realistic-circle.yaml")
    other = dataclasses.replace(cfg, control_rate_hz=50.0)
    with pytest.raises(ValueError, match="control_rate_hz"):
        run_batch([cfg, other], [cfg.controllers[0]] * 2)
    mixed = dataclasses.replace(cfg.controllers[0], robust="sign")
    with pytest.raises(ValueError, match="robust"):
        run_batch([cfg, cfg], [cfg.controllers[0], mixed])


def test_shipped_sweep_controllers_equal_scalar_on_sampled_plants() -> None:
    """The robustness sweep's controllers on two of its sampled scenarios, cut to 1 s."""
    from asvpilot_sim.sweep import chunk_inputs, plan_sweep

    plan = plan_sweep(SCENARIOS.parent / "sweeps" / "robustness.yaml", n=2)
    scen, ctls, _ = chunk_inputs(plan, 0, 2)
    scen = [dataclasses.replace(s, duration=1.0) for s in scen]
    assert {c.name for c in ctls} == {"nn", "nn_default", "smc", "pid_tuned"}
    res = run_batch(scen, ctls, trace=range(len(scen)))
    for i, (s, c) in enumerate(zip(scen, ctls, strict=True)):
        _assert_same(res, i, s, c)


def _new_option_vessels() -> list[tuple[ScenarioConfig, NNConfig]]:
    """Issue 13's NN options, each on two vessels (different plant, limits, start, gains)."""
    base = load_scenario(SCENARIOS / "realistic-figure-eight.yaml")
    base = dataclasses.replace(base, duration=3.0, control_rate_hz=50.0, physics_rate_hz=500.0)
    default = next(c for c in base.controllers if c.name == "nn_default")
    assert isinstance(default, NNConfig)
    # the preset's entry gives only gains: it is the default NN of issue 13
    assert (default.command_shaping, default.regressor_damping, default.regressor_bias) == (
        "feedback",
        "nonlinear",
        "earth",
    )
    assert default.box == "physical"
    full = tuple(
        tuple(1.0 if i == j else (0.1 if abs(i - j) == 1 else 0.0) for j in range(9))
        for i in range(9)
    )
    r = dataclasses.replace
    ctls = [
        default,
        r(
            default,
            name="aux",
            anti_windup="auxiliary",
            aux_mass_min=0.5,
            w0=(20.0, 30.0, 1.0, 2.5, 0.0, 0.0, 0.0, 0.0, 0.0),  # mass estimates above the floor
        ),
        r(default, name="aux_off_bias", anti_windup="off", regressor_bias="body", Gamma_bias=5.0),
        r(default, name="linear_earth", regressor_damping="linear"),
        r(default, name="damping_only", regressor_bias="none", Gamma_damping=3.0),
        r(default, name="normalised", normalised=True, Gamma=(20.0,) * 9),
        r(default, name="saturate_nobox", command_shaping="saturate", box="none"),
        r(default, name="tight_box", box_bound=0.01),
        r(default, name="sigma", learning_law="sigma", sigma=0.05),
        r(default, name="full_gamma", Gamma=full),
        r(default, name="numeric_sign", nu_c_dot="numeric", robust="sign"),
        r(default, name="unbounded_aux", nu_max=None, anti_windup="auxiliary"),
        r(
            default,
            name="projection",
            learning_law="projection",
            projection=ProjectionConfig(w_min=(-5.0,) * 9, w_max=(40.0,) * 9, radius=30.0),
            w0=(20.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0),
        ),
        r(default, name="frozen", learning=False, w0=(1.0,) * 9),
    ]
    rng = np.random.default_rng(13)
    scenarios = []
    for j in (0, 1):
        ms, ds = (float(x) for x in rng.uniform(0.7, 1.3, 2))
        scenarios.append(
            dataclasses.replace(
                base,
                plant=ModelConfig(
                    parameters="tee_ge2006" if j else "skjetne2004", mass_scale=ms, damping_scale=ds
                ),
                current=CurrentConfig(
                    velocity_ned=(float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1)))
                ),
                disturbance=(
                    RandomDisturbanceConfig(
                        type="random", bound=(0.8, 0.6, 0.15), seed=int(rng.integers(100))
                    ),
                ),
                # the second vessel's yaw limits are tight: every axis saturates somewhere
                actuator_limits=ActuatorLimitsConfig(
                    tau_max=(8.0 + j, 4.0, 2.5 - 2.2 * j), tau_min=(-4.0, -4.0 - j, -2.5 + 2.0 * j)
                ),
                # near the track (which starts at the origin heading 45 deg): most steps are
                # below the limits, so every weight learns; the first ones saturate
                initial=InitialConfig(
                    eta=(
                        float(rng.uniform(-0.2, 0.2)),
                        float(rng.uniform(-0.2, 0.2)),
                        0.785 + float(rng.uniform(-0.1, 0.1)),
                    ),
                    nu=(0.5, 0.0, 0.0),
                ),
            )
        )
    # vessel 2 k + j: controller k on scenario j, gains varied per vessel
    return [
        (sc, r(ctl, K_c=(8.0 + j, 8.0, 8.0 - j), Gamma_damping=ctl.Gamma_damping + j))
        for ctl in ctls
        for j, sc in enumerate(scenarios)
    ]


def test_mixed_batch_of_new_nn_options_equals_scalar() -> None:
    """Every member of one batch of issue 13's options equals its scalar run, to 1e-9."""
    vessels = _new_option_vessels()
    for _, ctl in vessels:
        check_controller(ctl)  # none of them is refused any more
    scen = [v[0] for v in vessels]
    ctls = [v[1] for v in vessels]
    res = run_batch(scen, ctls, trace=range(len(vessels)))
    assert not res.diverged.any()
    for i, (sc_i, ctl_i) in enumerate(vessels):
        _assert_same(res, i, sc_i, ctl_i)
    # each option acts here: on the same vessel, the default NN commands a force that differs
    # by far more than the equivalence tolerance
    tau_cmd, tau = slice(13, 16), slice(16, 19)  # columns of a trace row (asvpilot.runlog)
    for i in range(2, len(vessels)):
        diff = np.abs(res.traces[i][:, tau_cmd] - res.traces[i % 2][:, tau_cmd]).max()
        assert diff > 100 * TOL, (ctls[i].name, diff)
    # the actuators saturate (so the anti-windup modes and the bias authority matter)
    assert np.any(res.traces[0][:, tau_cmd] != res.traces[0][:, tau])


def test_physical_box_uses_each_vessels_actuator_authority() -> None:
    """The bias weights of the physical box are bounded by that vessel's own limits."""
    cfg = load_scenario(SCENARIOS / "realistic-figure-eight.yaml")
    nn = next(c for c in cfg.controllers if c.name == "nn_default")
    lo = np.array([[-4.0, -4.0, -2.5], [-1.0, -2.0, -0.5]])
    hi = np.array([[8.0, 4.0, 2.5], [1.5, 2.0, 0.25]])
    net = BatchController([nn, nn], lo, hi).ctl.network
    assert net.box_lo is not None
    n_w = len(net.w)
    assert n_w == 9 + 10 + 9  # (18), 10 nonlinear damping and 9 earth-bias weights
    big = [np.full(2, 1e6) for _ in range(n_w)]
    clipped = net._project(big)
    # the last weight is yaw's sin(psi) bias: authority max(|tau_min|, |tau_max|) of yaw
    assert clipped[-1].tolist() == [2.5, 0.5]
    assert clipped[0].tolist() == [nn.box_bound, nn.box_bound]


def _libm_tanh(a: Any) -> Any:
    """numpy's namespace with libm's tanh: the same functions as the scalar binding."""
    arr = np.asarray(a, dtype=float)
    return np.array([math.tanh(x) for x in arr.ravel()]).reshape(arr.shape)


def test_bindings_are_bit_identical_with_the_same_functions() -> None:
    """One kernel per law: the batch binding (numpy arrays) equals the scalar binding (floats)
    to the last bit for every controller option, once both use libm's tanh; states, references
    and limits differ per vessel, and the learned weights are compared after every step."""
    from asvpilot.control.base import Saturation
    from asvpilot.control.factory import build_controller
    from asvpilot.control.xp import NumpyNamespace
    from asvpilot_sim.batch.controllers import RefArrays

    groups: dict[str, list[Any]] = {}
    for _, ctl in _new_option_vessels():
        groups.setdefault(ctl.name, []).append(ctl)
    groups["pid_pp"] = [PIDConfig(type="pid", name="pid_pp", tuning="pole_placement")] * 2
    groups["pid"] = [PIDConfig(type="pid", name="pid", anti_windup=True)] * 2
    groups["smc_bl"] = [SMCConfig(type="smc", name="smc_bl", boundary_layer=0.05)] * 2
    groups["smc_sgn"] = [SMCConfig(type="smc", name="smc_sgn")] * 2
    rng = np.random.default_rng(16)
    xp = NumpyNamespace(tanh=_libm_tanh)
    for name, cfgs in groups.items():
        n = len(cfgs)
        hi = np.array([[8.0, 4.0, 2.5], [3.0, 1.0, 0.4]])[:n]
        lo = -hi
        batch = BatchController(cfgs, lo, hi, xp=xp)
        scalars = [
            build_controller(c, Saturation(tau_min=tuple(lo[i]), tau_max=tuple(hi[i])))
            for i, c in enumerate(cfgs)
        ]
        for _ in range(150):
            st = rng.normal(size=(6, n)) * np.array([[3.0], [3.0], [2.0], [0.5], [0.2], [0.2]])
            rf = rng.normal(size=(11, n))
            rep = batch.ctl.step(tuple(st[:3]), tuple(st[3:]), RefArrays(*rf), 0.02)
            for i, ctl in enumerate(scalars):
                ref_i = RefArrays(*(float(x) for x in rf[:, i]))
                one = ctl.step(
                    tuple(float(x) for x in st[:3, i]), tuple(float(x) for x in st[3:, i]),
                    ref_i, 0.02,
                )  # fmt: skip
                for a, b in ((rep.tau_cmd, one.tau_cmd), (rep.tau, one.tau), (rep.w, one.w)):
                    got = [float(np.broadcast_to(x, (n,))[i]) for x in a]
                    assert got == list(b), name
