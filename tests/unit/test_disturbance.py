import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from asvpilot_sim.disturbance import (
    PaperCircleDisturbanceConfig,
    PaperEllipseDisturbanceConfig,
    RandomDisturbanceConfig,
    build_disturbance,
)


@given(st.integers(0, 10_000), st.floats(0.0, 1e4))
def test_random_disturbance_is_bounded_and_seeded(seed: int, t: float) -> None:
    cfg = RandomDisturbanceConfig(type="random", bound=(1.0, 0.5, 0.1), seed=seed)
    f, g = build_disturbance([cfg]), build_disturbance([cfg])
    assert f is not None and g is not None
    a = f(t, 0.0, 0.0, 0.0)
    assert a == g(t, 0.0, 0.0, 0.0)
    assert all(abs(x) <= b + 1e-12 for x, b in zip(a, cfg.bound, strict=True))


def test_random_disturbance_differs_across_seeds() -> None:
    f = build_disturbance([RandomDisturbanceConfig(type="random", bound=(1, 1, 1), seed=1)])
    g = build_disturbance([RandomDisturbanceConfig(type="random", bound=(1, 1, 1), seed=2)])
    assert f is not None and g is not None
    assert f(3.0, 0, 0, 0) != g(3.0, 0, 0, 0)


def test_paper_disturbances_and_sum() -> None:
    ell = PaperEllipseDisturbanceConfig(type="paper_ellipse")
    cir = PaperCircleDisturbanceConfig(type="paper_circle", scale=(0.3, 0.3, 0.09))
    f = build_disturbance([ell])
    assert f is not None
    assert f(0.0, 1.0, -1.0, 0.0) == pytest.approx((0.5, 0.1, 0.3), rel=1e-12)
    g = build_disturbance([cir])
    assert g is not None
    want = 1 + 0.1 * math.sin(0.7 * 2) + 0.3 * math.sin(0.5 * 2) + 0.5 * math.cos(0.1 * 2)
    assert g(2.0, 0, 0, 0)[2] == pytest.approx(0.09 * want, rel=1e-12)
    both = build_disturbance([ell, cir])
    assert both is not None
    assert both(2.0, 1, 1, 1)[0] == pytest.approx(0.5 + 0.3 * want, rel=1e-12)
