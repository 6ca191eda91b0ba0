"""The corrected regressor (18) reproduces M nu_c_dot + C(nu) nu + D nu_c exactly."""

import numpy as np
import pytest

from asvpilot.control.regressor import regressor, regressor_dot, regressor_transpose_dot


def _mcd(theta: np.ndarray, nu: np.ndarray, nu_c: np.ndarray, nu_c_dot: np.ndarray) -> np.ndarray:
    """M nu_c_dot + C(nu) nu + D nu_c from the paper's M, C, D structure (eq. (7))."""
    m11, m22, m23, m33, d11, d22, d23, d32, d33 = theta
    u, v, r = nu
    M = np.array([[m11, 0, 0], [0, m22, m23], [0, m23, m33]])
    C = np.array([[0, 0, -m22 * v - m23 * r], [0, 0, m11 * u], [m22 * v + m23 * r, -m11 * u, 0]])
    D = np.array([[d11, 0, 0], [0, d22, d23], [0, d32, d33]])
    return M @ nu_c_dot + C @ nu + D @ nu_c


def _printed_regressor(nu, nu_c, nu_c_dot):  # type: ignore[no-untyped-def]
    """(18) exactly as printed in the paper (with its slips)."""
    u, v, r = nu
    uc, vc, rc = nu_c
    ucd, vcd, rcd = nu_c_dot
    return np.array(
        [
            [ucd, -v * r, 0, 0, uc, 0, 0, 0, 0],
            [u * v, vcd, rcd, 0, 0, vc, rc, 0, 0],
            [-u * v, u * v, vcd, rcd, 0, 0, 0, vc, rc],
        ]
    )


@pytest.mark.parametrize("seed", range(50))
def test_regressor_times_theta_is_the_dynamics(seed: int) -> None:
    rng = np.random.default_rng(seed)
    nu, nu_c, nu_c_dot = (rng.normal(scale=2.0, size=3) for _ in range(3))
    theta = rng.normal(scale=10.0, size=9)
    Y = np.array(regressor(tuple(nu), tuple(nu_c), tuple(nu_c_dot)))
    want = _mcd(theta, nu, nu_c, nu_c_dot)
    got = Y @ theta
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_printed_regressor_is_wrong() -> None:
    """Guards the correction: the printed (18) does not satisfy (17)."""
    rng = np.random.default_rng(1)
    nu, nu_c, nu_c_dot = (rng.normal(size=3) for _ in range(3))
    theta = rng.normal(size=9)
    err = _printed_regressor(nu, nu_c, nu_c_dot) @ theta - _mcd(theta, nu, nu_c, nu_c_dot)
    assert np.abs(err).max() > 1e-3


@pytest.mark.parametrize("seed", range(20))
def test_sparse_products_match_full_matrix(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    nu, nu_c, nu_c_dot = (tuple(rng.normal(size=3)) for _ in range(3))
    w = list(rng.normal(size=9))
    e = tuple(rng.normal(size=3))
    Y = np.array(regressor(nu, nu_c, nu_c_dot))
    assert np.allclose(
        regressor_dot(nu, nu_c, nu_c_dot, w), Y @ np.array(w), rtol=1e-13, atol=1e-13
    )
    assert np.allclose(
        regressor_transpose_dot(nu, nu_c, nu_c_dot, e), Y.T @ np.array(e), rtol=1e-13, atol=1e-13
    )
