"""The composed NN controller (21): fast path, composition and numpy oracle agree; learning
laws, robust term and anti-windup do what their docstrings say."""

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvpilot.config import load_dataclass
from asvpilot.control.base import Saturation
from asvpilot.control.factory import NNConfig, build_controller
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


CONFIGS = [
    {},
    {"nu_max": [1.0, 0.5, 0.4]},
    {"robust": "sign", "K_d": [0.3, 0.2, 0.1]},
    {"robust": "paper", "K_d": 1.95, "anti_windup": "off"},
    {"learning_law": "sigma", "sigma": 0.05, "Gamma": [1, 2, 3, 4, 5, 6, 7, 8, 9]},
    {"learning": False},
]


@pytest.mark.parametrize("extra", CONFIGS)
def test_fast_step_equals_composed_step(extra: dict) -> None:  # type: ignore[type-arg]
    cfg = load_dataclass(NNConfig, {"type": "nn", **extra}, source="test")
    fast, slow = build_controller(cfg, SAT), build_controller(cfg, SAT)
    assert isinstance(fast, NNController) and isinstance(slow, NNController)
    assert fast._fast is not None  # this config takes the fused path
    rng = random.Random(3)
    for _ in range(500):
        eta, nu, ref = _random_inputs(rng)
        a = fast.step(eta, nu, ref, 0.01)
        b = slow.step_composed(eta, nu, ref, 0.01)
        assert a.saturated == b.saturated
        for fa, fb in zip(
            a.tau_cmd + a.tau + a.e_eta + a.e_c + a.nu_c + a.w,
            b.tau_cmd + b.tau + b.e_eta + b.e_c + b.nu_c + b.w,
            strict=True,
        ):
            assert fa == pytest.approx(fb, rel=1e-12, abs=1e-12)
        assert a.w_norm == pytest.approx(b.w_norm, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("robust", ["tanh", "sign", "paper"])
def test_matches_numpy_reference(robust: str) -> None:
    """The fast controller agrees with the obvious matrix implementation over a closed run."""
    cfg = load_dataclass(
        NNConfig,
        {
            "type": "nn",
            "nu_max": [1.0, 0.5, 0.4],
            "robust": robust,
            "Gamma": [1, 1, 1, 1, 2, 2, 2, 2, 2],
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
    cfg = load_dataclass(NNConfig, {"type": "nn"}, source="test")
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
        load_dataclass(NNConfig, {"type": "nn", "anti_windup": "off"}, source="test"), tight
    )
    assert not np.allclose(free.step(eta, nu, ref, 0.01).w, rep.w)


def test_learning_off_keeps_weights() -> None:
    cfg = load_dataclass(
        NNConfig, {"type": "nn", "learning": False, "w0": [1.0] * 9}, source="test"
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
            NNConfig, {"type": "nn", "nu_max": [1.0, 0.5, 0.4], "learning": learning}, source="test"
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
