"""The composed NN controller (21): fast path, composition and numpy oracle agree; learning
laws, robust term and anti-windup do what their docstrings say."""

import dataclasses
import math
import random
import typing

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvpilot.config import load_dataclass
from asvpilot.control.base import Saturation
from asvpilot.control.factory import (
    AS_SPECIFIED,
    NNAsSpecifiedConfig,
    NNConfig,
    PIDConfig,
    SMCConfig,
    build_controller,
    format_resolved,
    resolve_controller,
)
from asvpilot.control.kinematic import KinematicLaw, body_error
from asvpilot.control.learning import NeuralNetwork
from asvpilot.control.nn import NNController
from asvpilot.control.reference import NumpyNNController
from asvpilot.control.regressor import regressor
from asvpilot.control.robust import RobustTerm
from asvpilot.trajectory import Ellipse

SAT = Saturation(tau_min=(-4.0, -4.0, -2.5), tau_max=(8.0, 4.0, 2.5))
TRAJ = Ellipse(10.0, 10.0, 0.05)


def _random_inputs(rng: random.Random):  # type: ignore[no-untyped-def]
    eta = (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-3.5, 3.5))
    nu = (rng.uniform(-1.5, 1.5), rng.uniform(-1, 1), rng.uniform(-1, 1))
    return eta, nu, TRAJ.reference(rng.uniform(0, 200))


#: The options of the paper's controller alone (what the numpy oracle implements).
PAPER_ONLY = {
    "nu_max": None,
    "learning_law": "paper38",
    "command_shaping": "saturate",
    "regressor_damping": "linear",
    "regressor_bias": "none",
    "box": "none",
    "discrete_limit": 0.0,
    "inertia_feedforward": False,
    "damping_feedforward": False,
}

# Every value of every Literal option of NNConfig, and a config that selects it.
_OPTION_CONFIGS = {
    ("command_shaping", "feedback"): {"nu_max": [1.0, 0.5, 0.4]},
    ("command_shaping", "saturate"): {"nu_max": [1.0, 0.5, 0.4]},
    ("nu_c_dot", "exact"): {},
    ("nu_c_dot", "numeric"): {},
    ("learning_law", "paper38"): {},
    ("learning_law", "sigma"): {"sigma": 0.05},
    ("learning_law", "e_modification"): {"sigma_e": 1.0},
    ("learning_law", "projection"): {"projection": {"radius": 0.005}},
    ("robust", "paper"): {"K_d": 1.0},
    ("robust", "sign"): {},
    ("robust", "tanh"): {},
    ("anti_windup", "freeze"): {},
    ("anti_windup", "auxiliary"): {},
    ("anti_windup", "off"): {},
    ("regressor_damping", "linear"): {},
    ("regressor_damping", "nonlinear"): {},
    ("regressor_bias", "none"): {},
    ("regressor_bias", "body"): {},
    ("regressor_bias", "earth"): {},
    ("box", "physical"): {"box_bound": 0.02},
    ("box", "none"): {},
}


def _literal_options() -> list[tuple[str, str]]:
    hints = typing.get_type_hints(NNConfig)
    out = []
    for f in dataclasses.fields(NNConfig):
        if f.name == "type":
            continue
        if typing.get_origin(hints[f.name]) is typing.Literal:
            out += [(f.name, v) for v in typing.get_args(hints[f.name])]
    return out


def _closed_loop_weights(options: dict) -> tuple[float, ...]:  # type: ignore[type-arg]
    """Weights and forces after 300 steps of a closed loop on a nominal plant."""
    from asvpilot.model import PARAMETER_SETS
    from asvpilot_sim.plant import Cybership2

    cfg = load_dataclass(NNConfig, {"type": "nn", **options}, source="test")
    ctl = build_controller(cfg, Saturation(tau_min=(-2.0, -1.5, -1.0), tau_max=(2.0, 1.5, 1.0)))
    plant = Cybership2(PARAMETER_SETS["skjetne2004"])
    plant.reset((1.0, 9.0, 0.5), (0.1, 0.0, 0.0))
    out: tuple[float, ...] = ()
    for k in range(300):
        rep = ctl.step(plant.eta, plant.nu, TRAJ.reference(k * 0.05), 0.05)
        plant.advance(rep.tau, 0.05)
        out = rep.w + rep.tau_cmd
    return out


def test_every_option_value_has_a_test_config() -> None:
    """A new value of any option of NNConfig must be added to the table below it."""
    assert set(_literal_options()) == set(_OPTION_CONFIGS)


@pytest.mark.parametrize(("field", "value"), sorted(_OPTION_CONFIGS))
def test_every_option_value_runs_as_itself(field: str, value: str) -> None:
    """Each value of each option changes what the controller does, compared with every other
    value of the same option: no option value silently runs as another one."""
    base = _OPTION_CONFIGS[(field, value)]
    mine = _closed_loop_weights({**base, field: value})
    for (f2, other), cfg2 in _OPTION_CONFIGS.items():
        if f2 != field or other == value:
            continue
        theirs = _closed_loop_weights({**base, **cfg2, field: other})
        assert len(mine) != len(theirs) or not np.allclose(mine, theirs, rtol=1e-9, atol=1e-12)


def test_bool_options_change_the_step() -> None:
    for field in ("learning", "normalised", "inertia_feedforward", "damping_feedforward"):
        a = _closed_loop_weights({field: True})
        b = _closed_loop_weights({field: False})
        assert not np.allclose(a, b)


@pytest.mark.parametrize("robust", ["tanh", "sign", "paper"])
def test_matches_numpy_reference(robust: str) -> None:
    """The fast controller agrees with the obvious matrix implementation over a closed run."""
    cfg = load_dataclass(
        NNConfig,
        {
            "type": "nn",
            "robust": robust,
            "Gamma": [1, 1, 1, 1, 2, 2, 2, 2, 2],
            **PAPER_ONLY,
            "nu_max": [1.0, 0.5, 0.4],
        },
        source="test",
    )
    ctl = build_controller(cfg, SAT)
    ref_ctl = NumpyNNController(
        k=cfg.k,
        K_c=cfg.K_c,
        gamma=np.array(cfg.Gamma),
        k_d=cfg.K_d,
        robust=robust,
        eps=cfg.eps,
        nu_max=cfg.nu_max,
        saturation=SAT,
    )
    rng = random.Random(11)
    for _ in range(300):
        eta, nu, ref = _random_inputs(rng)
        rep = ctl.step(eta, nu, ref, 0.02)
        tau_cmd, tau, w = ref_ctl.step(np.array(eta), np.array(nu), ref, 0.02)
        assert np.allclose(rep.tau_cmd, tau_cmd, rtol=1e-10, atol=1e-10)
        assert np.allclose(rep.tau, tau, rtol=1e-12, atol=1e-12)
        assert np.allclose(rep.w, w, rtol=1e-10, atol=1e-12)


def test_control_law_21_decomposition() -> None:
    """tau = K_c e_c + Y W - gamma, with each piece computed independently."""
    kin = KinematicLaw((3.0, 3.0, 0.3))
    net = NeuralNetwork(gamma=[1.0] * 9, w0=[0.5, -1.0, 2.0, 0.1, 3.0, -0.2, 0.7, 0.0, 1.1])
    rob = RobustTerm(mode="tanh", k_d=(0.5, 0.4, 0.3), eps=0.1)
    ctl = NNController(kinematic=kin, network=net, robust=rob, K_c=(8.0, 7.0, 6.0))
    eta, nu, ref = (1.0, 8.0, 0.4), (0.3, -0.1, 0.05), TRAJ.reference(10.0)
    w_before = np.array(net.w)
    rep = ctl.step(eta, nu, ref, 0.01)
    e = body_error(*eta, ref)
    nu_c, nu_c_dot = KinematicLaw((3.0, 3.0, 0.3)).command(e, nu, ref, 0.01)
    e_c = np.subtract(nu_c, nu)
    Y = np.array(regressor(nu, nu_c, nu_c_dot))
    gamma = -np.array([0.5, 0.4, 0.3]) * np.tanh(e_c / 0.1) - e_c + np.array(e)
    want = np.diag([8.0, 7.0, 6.0]) @ e_c + Y @ w_before - gamma
    assert np.allclose(rep.tau_cmd, want, rtol=1e-12)
    # learning law (38), explicit Euler: W1 = W0 + dt Gamma Y^T e_c
    assert np.allclose(rep.w, w_before + 0.01 * Y.T @ e_c, rtol=1e-12)


def test_anti_windup_freezes_learning_on_saturated_axes() -> None:
    cfg = load_dataclass(NNConfig, {"type": "nn", **PAPER_ONLY}, source="test")
    eta, nu, ref = (-5.0, -7.0, 0.78), (0.0, 0.0, 0.0), TRAJ.reference(0.0)
    tight = Saturation(tau_min=(-1.0, -1e4, -1e4), tau_max=(1.0, 1e4, 1e4))
    frozen = build_controller(cfg, tight)
    rep = frozen.step(eta, nu, ref, 0.01)
    assert rep.saturated == (True, False, False)
    assert rep.tau[0] == 1.0 and rep.tau_cmd[0] > 1.0
    # The update equals the one computed with e_c's surge component zeroed
    e_c = np.array(rep.e_c)
    e_c[0] = 0.0
    nu_c, nu_c_dot = KinematicLaw((3.0, 3.0, 0.3)).command(body_error(*eta, ref), nu, ref, 0.01)
    Y = np.array(regressor(nu, nu_c, nu_c_dot))
    assert np.allclose(rep.w, 0.01 * Y.T @ e_c, atol=1e-15)
    # ... and differs from learning with the full e_c (anti_windup off)
    free = build_controller(
        load_dataclass(NNConfig, {"type": "nn", "anti_windup": "off", **PAPER_ONLY}, source="test"),
        tight,
    )
    assert not np.allclose(free.step(eta, nu, ref, 0.01).w, rep.w)


def test_learning_off_keeps_weights() -> None:
    cfg = load_dataclass(
        NNConfig, {"type": "nn", "learning": False, "w0": [1.0] * 9, **PAPER_ONLY}, source="test"
    )
    ctl = build_controller(cfg)
    for k in range(100):
        rep = ctl.step((1.0, 2.0, 0.3), (0.2, 0.0, 0.01), TRAJ.reference(k * 0.1), 0.1)
    assert rep.w == (1.0,) * 9
    ctl.set_learning(True)
    assert ctl.step((1.0, 2.0, 0.3), (0.2, 0.0, 0.01), TRAJ.reference(0.0), 0.1).w != (1.0,) * 9


def test_sigma_modification_decays_weights_without_error() -> None:
    net = NeuralNetwork(gamma=[2.0] * 9, w0=[1.0] * 9, law="sigma", sigma=0.5)
    for _ in range(1000):
        net.update((0.0,) * 9, 0.01)
    # W_dot = -Gamma sigma W: exact decay exp(-1 * 10) approximated by Euler (1 - 0.01)^1000
    assert net.w[0] == pytest.approx((1 - 0.01) ** 1000, rel=1e-12)


@settings(max_examples=100)
@given(st.lists(st.floats(-1e3, 1e3), min_size=9, max_size=9), st.floats(1e-4, 1.0))
def test_projection_keeps_weights_in_box_and_ball(grad: list[float], dt: float) -> None:
    box = NeuralNetwork(gamma=[1.0] * 9, law="projection", w_min=[-1.0] * 9, w_max=[2.0] * 9)
    ball = NeuralNetwork(gamma=[1.0] * 9, law="projection", center=[1.0] * 9, radius=3.0)
    for _ in range(3):
        box.update(tuple(grad), dt)
        ball.update(tuple(grad), dt)
    assert all(-1.0 <= w <= 2.0 for w in box.w)
    assert math.dist(ball.w, [1.0] * 9) <= 3.0 + 1e-9


def test_full_gamma_matrix() -> None:
    g = np.eye(9) * 2.0
    g[0, 1] = g[1, 0] = 0.5
    net = NeuralNetwork(gamma=g.tolist())
    grad = tuple(float(i) for i in range(1, 10))
    net.update(grad, 0.1)
    assert np.allclose(net.w, 0.1 * g @ np.array(grad))
    with pytest.raises(ValueError, match="symmetric"):
        g[0, 1] = 0.0
        NeuralNetwork(gamma=g.tolist())


@pytest.mark.parametrize(
    ("mode", "e_c", "want_bias"),
    [
        ("paper", (0.2, -0.3, 0.0), (0.5, 0.5, 0.5)),
        ("sign", (0.2, -0.3, 0.0), (0.5, -0.5, 0.0)),
        ("tanh", (0.2, -0.3, 0.0), (0.5 * math.tanh(4.0), -0.5 * math.tanh(6.0), 0.0)),
    ],
)
def test_robust_term_forms(mode: str, e_c, want_bias) -> None:  # type: ignore[no-untyped-def]
    rob = RobustTerm(mode=mode, k_d=(0.5, 0.5, 0.5), eps=0.05)  # type: ignore[arg-type]
    e_eta = (1.0, 2.0, 3.0)
    g = rob.gamma(e_c, e_eta)
    for i in range(3):
        assert g[i] == pytest.approx(-want_bias[i] - e_c[i] + e_eta[i])


def test_closed_loop_learning_reduces_error_on_nominal_plant() -> None:
    """With the true model as plant and no disturbance, the NN with learning tracks better than
    without (a property the whole paper rests on)."""
    from asvpilot.model import PARAMETER_SETS
    from asvpilot_sim.plant import Cybership2

    results = {}
    for learning in (True, False):
        cfg = load_dataclass(
            NNConfig,
            {
                "type": "nn",
                "learning": learning,
                # the paper's pieces with a soft robust term: learning has to do the work
                # (the defaults' stiff robust term alone gets 2.5 mm here in 120 s; their
                # learning advantage is shown on realistic-circle, tests/test_scenarios.py)
                **PAPER_ONLY,
                "nu_max": [1.0, 0.5, 0.4],
                "K_d": 0.5,
                "eps": 0.05,
            },
            source="test",
        )
        ctl = build_controller(cfg, SAT)
        plant = Cybership2(PARAMETER_SETS["skjetne2004"], saturation=SAT)
        plant.reset((0.0, 10.0, 0.0), (0.5, 0.0, -0.05))
        errs = []
        for k in range(12000):
            t = k * 0.01
            ref = TRAJ.reference(t)
            rep = ctl.step(plant.eta, plant.nu, ref, 0.01)
            plant.advance(rep.tau, 0.01)
            if t > 60:
                errs.append(math.hypot(plant.x - ref.x_d, plant.y - ref.y_d))
        results[learning] = float(np.sqrt(np.mean(np.square(errs))))
    assert results[True] < 0.5 * results[False]


def test_auxiliary_anti_windup_learns_from_e_c_minus_the_saturation_state() -> None:
    """anti_windup auxiliary: z starts at 0, M_hat z_dot = -(K_c + 1) z - (tau - tau_cmd) by
    explicit Euler, and the learning law sees e_c - z (z from before this step's update)."""
    cfg = load_dataclass(
        NNConfig, {"type": "nn", "anti_windup": "auxiliary", **PAPER_ONLY}, source="test"
    )
    tight = Saturation(tau_min=(-1.0, -1.0, -1.0), tau_max=(1.0, 1.0, 1.0))
    ctl = build_controller(cfg, tight)
    assert isinstance(ctl, NNController)
    eta, nu = (-5.0, -7.0, 0.78), (0.1, 0.0, 0.0)
    z = np.zeros(3)
    w = np.zeros(9)
    for k in range(3):
        ref = TRAJ.reference(0.01 * k)
        e = body_error(*eta, ref)
        nu_c, nu_c_dot = KinematicLaw((3.0, 3.0, 0.3)).command(e, nu, ref, 0.01)
        Y = np.array(regressor(nu, nu_c, nu_c_dot))
        rep = ctl.step(eta, nu, ref, 0.01)
        assert any(rep.saturated)
        e_l = np.subtract(rep.e_c, z)
        mass = np.maximum(w[[0, 1, 3]], 1.0)  # W before this step's update
        w = w + 0.01 * Y.T @ e_l
        assert np.allclose(rep.w, w, rtol=1e-12, atol=1e-15)
        z = z + 0.01 * (-(np.array(cfg.K_c) + 1.0) * z - np.subtract(rep.tau, rep.tau_cmd)) / mass
        assert np.allclose(ctl._aux, z, rtol=1e-12)


def test_physical_box_bounds_bias_by_actuator_authority() -> None:
    from asvpilot.control.factory import physical_box

    cfg = load_dataclass(NNConfig, {"type": "nn"}, source="test")
    lo, hi = physical_box(cfg, SAT)
    assert len(lo) == len(hi) == 9 + 10 + 9
    # row layout: surge [2 damping, 3 bias], sway [4, 3], yaw [4, 3]
    bias = {0: range(11, 14), 1: range(18, 21), 2: range(25, 28)}
    for axis, idx in bias.items():
        auth = max(abs(SAT.tau_min[axis]), abs(SAT.tau_max[axis]))
        assert all(lo[i] == -auth and hi[i] == auth for i in idx)
    assert lo[0] == lo[1] == lo[3] == lo[4] == lo[5] == lo[8] == 0.0  # m_ii, d_ii >= 0
    assert lo[2] == -cfg.box_bound  # m23 may have either sign
    ctl = build_controller(cfg, SAT)
    assert isinstance(ctl, NNController)
    ctl.network.update(tuple([-1e6] * 9 + [1e6] * 19), 1.0)
    assert all(a <= x <= b for a, x, b in zip(lo, ctl.network.w, hi, strict=True))
    assert ctl.network.w[12] == 8.0 and ctl.network.w[0] == 0.0


def test_normalised_law_divides_the_step_by_one_plus_y_squared() -> None:
    opts = {"type": "nn", **PAPER_ONLY, "nu_max": [1.0, 0.5, 0.4], "anti_windup": "off"}
    plain = build_controller(load_dataclass(NNConfig, opts, source="test"))
    norm = build_controller(load_dataclass(NNConfig, {**opts, "normalised": True}, source="test"))
    eta, nu, ref = (1.0, 8.0, 0.4), (0.3, -0.1, 0.05), TRAJ.reference(10.0)
    a, b = plain.step(eta, nu, ref, 0.01), norm.step(eta, nu, ref, 0.01)
    e = body_error(*eta, ref)
    nu_c, nu_c_dot = KinematicLaw(
        (3.0, 3.0, 0.3), nu_max=(1.0, 0.5, 0.4), shaping="saturate"
    ).command(e, nu, ref, 0.01)
    y2 = float(np.sum(np.square(regressor(nu, nu_c, nu_c_dot))))
    assert np.allclose(np.array(b.w), np.array(a.w) / (1.0 + y2), rtol=1e-12)


def _nn(**given: object) -> NNConfig:
    return load_dataclass(NNConfig, {"type": "nn", **given}, source="test")


def _plain(value: object) -> object:
    """A default value as a config file writes it (lists, mappings)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


_TYPES = {"nn": NNConfig, "nn_as_specified": NNAsSpecifiedConfig, "pid": PIDConfig,
          "smc": SMCConfig}  # fmt: skip


@pytest.mark.parametrize("kind", sorted(_TYPES))
def test_every_key_written_at_its_default_gives_the_identical_controller(kind: str) -> None:
    """Writing a key at its default value changes nothing else (no key-sensitive defaults)."""
    cls = _TYPES[kind]
    base = load_dataclass(cls, {"type": kind}, source="test")
    ref = TRAJ.reference(3.0)
    eta, nu = (1.0, 9.0, 0.4), (0.3, 0.05, -0.02)
    sat = Saturation(tau_min=(-2.0, -1.5, -1.0), tau_max=(2.0, 1.5, 1.0))

    def steps(cfg: object) -> list[object]:
        ctl = build_controller(cfg, sat)  # type: ignore[arg-type]
        return [ctl.step(eta, nu, ref, 0.05)[:3] for _ in range(5)]

    expected = steps(base)
    fields = [f for f in dataclasses.fields(cls) if f.name != "type"]
    assert len(fields) >= 4
    for f in fields:
        default = getattr(base, f.name)
        cfg = load_dataclass(cls, {"type": kind, f.name: _plain(default)}, source="test")
        assert cfg == base, f.name
        assert steps(cfg) == expected, f.name
    # and all of them at once
    every = {f.name: _plain(getattr(base, f.name)) for f in fields}
    assert load_dataclass(cls, {"type": kind, **every}, source="test") == base


def test_nn_defaults_do_not_depend_on_the_keys_given() -> None:
    """An entry naming the paper's keys is still ``type: nn`` with its own defaults; the
    as-specified controller is its own type, with fixed defaults."""
    paperish = _nn(nu_max=[1.0, 0.5, 0.4], robust="tanh", learning_law="paper38", K_d=1.5)
    gains_only = _nn(nu_max=[1.0, 0.5, 0.4])
    for name in ("command_shaping", "regressor_damping", "regressor_bias", "box", "eps"):
        assert getattr(paperish, name) == getattr(gains_only, name), name
    assert (gains_only.command_shaping, gains_only.regressor_bias, gains_only.box) == (
        "feedback",
        "earth",
        "physical",
    )
    spec = load_dataclass(NNAsSpecifiedConfig, {"type": "nn_as_specified"}, source="test")
    for name, value in AS_SPECIFIED.items():
        assert getattr(spec, name) == value, name
    # an explicit key still wins in either type
    assert (
        load_dataclass(
            NNAsSpecifiedConfig, {"type": "nn_as_specified", "box": "physical"}, source="test"
        ).box
        == "physical"
    )


def test_resolved_controller_names_every_key_and_its_source() -> None:
    cfg = _nn(K_c=[8.0, 8.0, 8.0], robust="tanh")
    rows = {k: (v, src) for k, v, src in resolve_controller(cfg)}
    nested = {f.name for f in dataclasses.fields(cfg.damping_nominal)}
    assert set(rows) == {f.name for f in dataclasses.fields(NNConfig)} - {"damping_nominal"} | {
        f"damping_nominal.{n}" for n in nested
    }
    assert rows["damping_nominal.parameters"] == ("skjetne2004", "default")
    assert rows["K_c"] == ((8.0, 8.0, 8.0), "file")
    assert rows["robust"] == ("tanh", "file")
    assert rows["box"] == ("physical", "default")
    assert rows["type"] == ("nn", "file")
    pid = load_dataclass(PIDConfig, {"type": "pid", "nominal": {"mass_scale": 1.1}}, source="t")
    prow = {k: (v, src) for k, v, src in resolve_controller(pid)}
    assert prow["nominal.mass_scale"] == (1.1, "file")
    assert prow["nominal.parameters"] == ("skjetne2004", "default")
    assert prow["K_P"][1] == "default"
    built = dataclasses.replace(cfg, K_c=(9.0, 9.0, 9.0))  # not from a file
    assert {src for _, _, src in resolve_controller(built)} == {"code"}
    assert "K_c = (8.0, 8.0, 8.0)  (file)" in format_resolved(cfg)


def test_inertia_feedforward_is_the_nominal_inertia_on_the_reference_rate() -> None:
    """`inertia_feedforward` adds Y(nu, nu_c, nu_ff_dot) theta_0 to (21) (deviations item 26):
    theta_0 = (inertia_min m11, m22, 0, m33, 0, ...), nu_ff_dot the rate of
    (u_d cos e_psi, -u_d sin e_psi, r_d) through (6), by hand here. The measured surge and
    sway velocities enter only through the Coriolis columns, never through k e_dot: with
    the inertia on the whole nu_c_dot (W(0) = theta_0), the RTK noise of realism-circle-rtk
    reached the thrusters as 3.7 / 4.4 N/s of surge / sway TV."""
    m = (30.0, 40.0, 5.0)
    on = build_controller(_nn(inertia_min=list(m), nu_max=[1.0, 0.5, 0.4]), SAT)
    off = build_controller(
        _nn(inertia_min=list(m), nu_max=[1.0, 0.5, 0.4], inertia_feedforward=False), SAT
    )
    rng = random.Random(5)
    for _ in range(20):
        eta, nu, ref = _random_inputs(rng)
        a = on.step(eta, nu, ref, 0.01).tau_cmd
        b = off.step(eta, nu, ref, 0.01).tau_cmd
        on.reset()
        off.reset()
        e = body_error(*eta, ref)
        nu_c, _ = KinematicLaw((3.0, 3.0, 0.3), nu_max=(1.0, 0.5, 0.4)).command(e, nu, ref, 0.01)
        ce, se, epd = math.cos(e[2]), math.sin(e[2]), nu[2] - ref.r_d
        ff_dot = (
            ref.u_d_dot * ce - ref.u_d * se * epd,
            -ref.u_d_dot * se - ref.u_d * ce * epd,
            ref.r_d_dot,
        )
        theta0 = np.array([m[0], m[1], 0.0, m[2], 0.0, 0.0, 0.0, 0.0, 0.0])
        want = np.array(regressor(nu, nu_c, ff_dot)) @ theta0
        assert np.allclose(np.subtract(a, b), want, rtol=1e-9, atol=1e-12)
    spec = load_dataclass(NNAsSpecifiedConfig, {"type": "nn_as_specified"}, source="t")
    assert not spec.inertia_feedforward


@pytest.mark.parametrize("nominal", [{}, {"parameters": "otter", "damping_scale": 0.7}])
def test_damping_feedforward_is_the_nominal_damping_at_the_reference_velocity(
    nominal: dict,  # type: ignore[type-arg]
) -> None:
    """`damping_feedforward` adds D_0(nu_ff) nu_ff to (21) (deviations item 27), D_0 the
    damping of `damping_nominal` (the model's own D(nu) of (7) here), nu_ff = (u_d cos e_psi,
    -u_d sin e_psi, r_d) by hand: no measured velocity enters it."""
    from asvpilot.model import ModelConfig, build_params

    params = build_params(load_dataclass(ModelConfig, nominal, source="t"))
    on = build_controller(_nn(nu_max=[1.0, 0.5, 0.4], damping_nominal=nominal), SAT)
    off = build_controller(_nn(nu_max=[1.0, 0.5, 0.4], damping_feedforward=False), SAT)
    rng = random.Random(6)
    for _ in range(20):
        eta, nu, ref = _random_inputs(rng)
        a = on.step(eta, nu, ref, 0.01).tau_cmd
        b = off.step(eta, nu, ref, 0.01).tau_cmd
        on.reset()
        off.reset()
        e = body_error(*eta, ref)
        ff = (ref.u_d * math.cos(e[2]), -ref.u_d * math.sin(e[2]), ref.r_d)
        want = np.array(params.damping(*ff)) @ np.array(ff)
        assert np.allclose(np.subtract(a, b), want, rtol=1e-9, atol=1e-12)
        # the measured velocity does not enter it
        nu2 = (nu[0] + 0.3, nu[1] - 0.2, nu[2] + 0.1)
        a2 = on.step(eta, nu2, ref, 0.01).tau_cmd
        b2 = off.step(eta, nu2, ref, 0.01).tau_cmd
        on.reset()
        off.reset()
        assert np.allclose(np.subtract(a2, b2), want, rtol=1e-9, atol=1e-12)
    spec = load_dataclass(NNAsSpecifiedConfig, {"type": "nn_as_specified"}, source="t")
    assert not spec.damping_feedforward


# --- dead zone and e-modification (issue 18: learning that does not drift under noise) ---


def test_dead_zone_soft_thresholds_each_axis() -> None:
    net = NeuralNetwork(gamma=[1.0] * 9, dead_zone=(0.01, 0.02, 0.001))
    got = net.dead_zone_error((0.03, -0.005, -0.004))
    assert got == pytest.approx((0.02, 0.0, -0.003), abs=1e-15)
    assert net.dead_zone_error((0.01, -0.02, 0.001)) == (0.0, 0.0, 0.0)  # the edge is inside
    with pytest.raises(ValueError, match="dead zone"):
        NeuralNetwork(gamma=[1.0] * 9, dead_zone=(0.01, -0.02, 0.0))


def _paper_nn(**given: object) -> NNController:
    """The paper's pieces only (no clipping: anti-windup off), so W_dot = Gamma Y^T e."""
    opts = {"type": "nn", **PAPER_ONLY, "anti_windup": "off", **given}
    ctl = build_controller(load_dataclass(NNConfig, opts, source="test"))
    assert isinstance(ctl, NNController)
    return ctl


def _y_and_e_c(eta, nu, ref, dt):  # type: ignore[no-untyped-def]
    """Y (18) and e_c (15) at one step, by the matrix oracle of the regressor."""
    e = body_error(*eta, ref)
    nu_c, nu_c_dot = KinematicLaw((3.0, 3.0, 0.3), shaping="saturate").command(e, nu, ref, dt)
    return np.array(regressor(nu, nu_c, nu_c_dot)), np.array(nu_c) - np.array(nu)


def test_dead_zone_freezes_w_inside_and_learns_the_excess_outside() -> None:
    """Inside the zone (every |e_c,i| <= d_i) W does not move; outside it moves by
    Gamma Y^T (e_c - clip(e_c, -d, d)) dt, not by the full e_c."""
    eta, nu, ref, dt = (1.0, 8.0, 0.4), (0.3, -0.1, 0.05), TRAJ.reference(10.0), 0.01
    y, e_c = _y_and_e_c(eta, nu, ref, dt)
    wide = _paper_nn(dead_zone=(abs(e_c) + 1e-6).tolist())
    assert wide.step(eta, nu, ref, dt).w == (0.0,) * 9
    d = 0.5 * abs(e_c)
    narrow = _paper_nn(dead_zone=d.tolist())
    plain = _paper_nn()
    got = np.array(narrow.step(eta, nu, ref, dt).w)
    full = np.array(plain.step(eta, nu, ref, dt).w)
    want = dt * y.T @ (e_c - np.clip(e_c, -d, d))
    assert np.allclose(got, want, rtol=1e-12, atol=1e-15)
    assert np.allclose(full, dt * y.T @ e_c, rtol=1e-12, atol=1e-15)
    assert not np.allclose(got, full)


def test_e_modification_leak_scales_with_the_error_norm_and_pulls_to_w0() -> None:
    """W_dot = Gamma (Y^T e_c - sigma_e ||e_c|| (W - W_0)): with no gradient, one step moves
    W towards W_0 by dt Gamma sigma_e ||e_c|| (W - W_0): twice the error, twice the leak; at
    W = W_0 or ||e_c|| = 0 no leak at all."""
    w0 = [0.5] * 9
    steps = []
    for e_norm in (0.0, 0.1, 0.2):
        net = NeuralNetwork(gamma=[2.0] * 9, w0=w0, law="e_modification", sigma_e=3.0)
        net.w = [1.5] * 9
        net.update((0.0,) * 9, 0.01, e_norm=e_norm)
        steps.append(1.5 - net.w[0])
    assert steps[0] == 0.0
    assert steps[1] == pytest.approx(0.01 * 2.0 * 3.0 * 0.1 * 1.0, rel=1e-12)
    assert steps[2] == pytest.approx(2.0 * steps[1], rel=1e-12)
    at_w0 = NeuralNetwork(gamma=[2.0] * 9, w0=w0, law="e_modification", sigma_e=3.0)
    at_w0.update((0.0,) * 9, 0.01, e_norm=0.3)
    assert at_w0.w == w0
    with pytest.raises(ValueError, match="sigma_e"):
        NeuralNetwork(gamma=[1.0] * 9, law="e_modification")


def test_e_modification_bounds_w_under_a_persistent_unexcited_gradient() -> None:
    """A gradient that never averages out (what noise leaves along a direction the reference
    does not excite) at a steady error: the paper's (38) integrates it without bound; the
    e-modified law settles at W_0 + g / (sigma_e ||e_c||)."""
    g, e_norm, s_e = 0.002, 0.01, 2.0
    paper = NeuralNetwork(gamma=[1.0] * 9)
    emod = NeuralNetwork(gamma=[1.0] * 9, law="e_modification", sigma_e=s_e)
    for _ in range(200_000):  # 2000 s at 100 Hz
        paper.update((g,) * 9, 0.01, e_norm=e_norm)
        emod.update((g,) * 9, 0.01, e_norm=e_norm)
    assert paper.w[0] == pytest.approx(g * 2000.0, rel=1e-9)  # 4.0 and still growing
    assert emod.w[0] == pytest.approx(g / (s_e * e_norm), rel=1e-6)  # 0.1
    assert max(emod.w) < 0.03 * max(paper.w)


def test_e_modification_in_the_controller_uses_the_norm_of_e_c() -> None:
    """The controller passes ||e_c|| of the error it learns from: from W = W_0 + 1, one step
    of the e-modified controller is the paper's step minus dt sigma_e ||e_c|| (W - W_0)."""
    eta, nu, ref, dt = (1.0, 8.0, 0.4), (0.3, -0.1, 0.05), TRAJ.reference(10.0), 0.01
    _, e_c = _y_and_e_c(eta, nu, ref, dt)
    plain = _paper_nn(w0=[0.2] * 9)
    emod = _paper_nn(w0=[0.2] * 9, learning_law="e_modification", sigma_e=4.0)
    for c in (plain, emod):
        c.network.w = [1.2] * 9
    a = np.array(plain.step(eta, nu, ref, dt).w)
    b = np.array(emod.step(eta, nu, ref, dt).w)
    assert np.allclose(a - b, dt * 4.0 * np.linalg.norm(e_c) * 1.0, rtol=1e-9)


def test_dead_zone_and_e_modification_batch_equals_scalar_bit_for_bit() -> None:
    """The two laws are kernels: stacked (N,) arrays with a different gain per vessel give the
    scalar controllers' forces and weights to the last bit (numpy bound to libm's tanh)."""
    from asvpilot.control.xp import NumpyNamespace
    from asvpilot_sim.batch.controllers import BatchController, RefArrays

    def libm_tanh(a: object) -> object:
        arr = np.asarray(a, dtype=float)
        return np.array([math.tanh(x) for x in arr.ravel()]).reshape(arr.shape)

    variants = [
        [{"dead_zone": [0.01, 0.02, 0.002]}, {"dead_zone": [0.05, 0.001, 0.01]}],
        [
            {"learning_law": "e_modification", "sigma_e": 0.3},
            {"learning_law": "e_modification", "sigma_e": 2.0},
        ],
        [
            {"learning_law": "e_modification", "sigma_e": 0.3, "dead_zone": [0.01, 0.01, 0.001]},
            {"learning_law": "e_modification", "sigma_e": 1.0, "dead_zone": [0.02, 0.0, 0.004]},
        ],
    ]
    rng = np.random.default_rng(18)
    hi = np.array([[8.0, 4.0, 2.5], [3.0, 1.0, 0.4]])
    for pair in variants:
        cfgs = [_nn(name="v", nu_max=[1.0, 0.5, 0.4], **v) for v in pair]
        batch = BatchController(cfgs, -hi, hi, xp=NumpyNamespace(tanh=libm_tanh))
        scalars = [
            build_controller(c, Saturation(tau_min=tuple(-hi[i]), tau_max=tuple(hi[i])))
            for i, c in enumerate(cfgs)
        ]
        moved = False
        for _ in range(150):
            st = rng.normal(size=(6, 2)) * np.array([[3.0], [3.0], [2.0], [0.5], [0.2], [0.2]])
            rf = rng.normal(size=(11, 2))
            rep = batch.ctl.step(tuple(st[:3]), tuple(st[3:]), RefArrays(*rf), 0.02)
            for i, ctl in enumerate(scalars):
                one = ctl.step(
                    tuple(float(x) for x in st[:3, i]), tuple(float(x) for x in st[3:, i]),
                    RefArrays(*(float(x) for x in rf[:, i])), 0.02,
                )  # fmt: skip
                for a, b in ((rep.tau_cmd, one.tau_cmd), (rep.tau, one.tau), (rep.w, one.w)):
                    got = [float(np.broadcast_to(x, (2,))[i]) for x in a]
                    assert got == list(b), pair
                moved = moved or any(w != 0.0 for w in one.w)
        assert moved


def test_dead_zone_and_e_modification_config_errors_name_the_key() -> None:
    from asvpilot.config import ConfigError

    with pytest.raises(ConfigError, match=r"dead_zone\[2\]"):
        _nn(dead_zone=[0.01, 0.01, -0.001])
    with pytest.raises(ConfigError, match="sigma_e"):
        _nn(learning_law="e_modification", sigma_e=0.0)
    with pytest.raises(ConfigError, match="sigma_e"):
        _nn(learning_law="e_modification", sigma_e=-1.0)
