import math

from hypothesis import given
from hypothesis import strategies as st

from asvpilot.frames import body_to_earth, earth_to_body, wrap_pi

angles = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)


@given(angles)
def test_wrap_pi_range_and_equivalence(a: float) -> None:
    w = wrap_pi(a)
    assert -math.pi < w <= math.pi
    # same angle: sin and cos agree
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)


def test_wrap_pi_boundaries() -> None:
    assert wrap_pi(math.pi) == math.pi
    assert wrap_pi(-math.pi) == math.pi
    assert wrap_pi(3 * math.pi / 2) == -math.pi / 2


@given(angles, st.floats(-100, 100), st.floats(-100, 100))
def test_rotation_round_trip(psi: float, a: float, b: float) -> None:
    x, y = body_to_earth(psi, *earth_to_body(psi, a, b))
    assert math.isclose(x, a, abs_tol=1e-9) and math.isclose(y, b, abs_tol=1e-9)


def test_ned_convention() -> None:
    # Heading east (psi = pi/2): surge points east, starboard (body y) points south.
    x, y = body_to_earth(math.pi / 2, 1.0, 0.0)
    assert math.isclose(x, 0.0, abs_tol=1e-12) and math.isclose(y, 1.0)
    x, y = body_to_earth(math.pi / 2, 0.0, 1.0)
    assert math.isclose(x, -1.0) and math.isclose(y, 0.0, abs_tol=1e-12)
