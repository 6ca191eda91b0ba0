"""ArduPilot Rover's MANUAL-mode path for omni frames, in our own code.

Facts taken from ArduPilot (``Rover/mode.cpp`` get_pilot_input /
get_pilot_desired_steering_and_throttle, ``libraries/AR_Motors/AP_MotorsUGV.cpp``
setup_omni / output / output_omni / get_scaled_throttle / slew_limit_throttle), in their order:

1. pilot input: throttle, steering and lateral in [-1, 1] (RC or MANUAL_CONTROL). With
   ``PILOT_STEER_TYPE`` 0 (default) or 2 the steering is negated while the throttle input is
   negative, and negated again when the slew-limited throttle has the other sign than the input
   (the reverse-steering trap, docs/ardupilot.md; 3 leaves steering alone);
2. ``MOT_SLEWRATE`` [%/s, default 100, 0 = off] limits the *throttle* change (not steering or
   lateral) to ``slewrate * dt`` percent per loop; ``MOT_THR_MAX`` [%] bounds it;
3. omni mix: motor i gets ``throttle * f_t[i] + steering * f_s[i] + lateral * f_l[i]``; if the
   largest |output| exceeds 1 *all* outputs are divided by it (direction-preserving scaling, so
   the feasible set is a polytope, not a box);
4. per motor: ``MOT_THR_MIN`` [%] offset, then the thrust curve ``MOT_THST_EXPO`` e in [-1, 1]
   (default 0 = linear): output = sign * ((e - 1) + sqrt((1 - e)^2 + 4 e |x|)) / (2 e), the
   inverse of thrust ~ (1 - e) out + e out^2.

Frames (``FRAME_TYPE``): 1 Omni3, 2 OmniX, 3 OmniPlus, 4 Omni3Mecanum, with ArduPilot's factors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from asvpilot.allocation import FRAMES, Factors, expo_curve, expo_inverse

__all__ = [
    "FRAMES",
    "MixOutput",
    "MixerParams",
    "OmniMixer",
    "expo_curve",
    "expo_inverse",
    "mix",
]

FRAME_NAMES = {"omni3": 1, "omnix": 2, "omniplus": 3, "omni3mecanum": 4}


@dataclass(frozen=True, kw_only=True)
class MixerParams:
    """The ArduPilot parameters of the path (names and defaults are ArduPilot's)."""

    FRAME_TYPE: int = 2
    """1 Omni3, 2 OmniX, 3 OmniPlus, 4 Omni3Mecanum (ArduPilot's default is 0, no omni)."""
    MOT_THST_EXPO: float = 0.0
    """Thrust curve exponent in [-1, 1]; 0 linear."""
    MOT_SLEWRATE: float = 100.0
    """Throttle slew rate [%/s]; 0 = no limit."""
    MOT_THR_MIN: float = 0.0
    """Throttle minimum [%] (dead-band offset), 0-20."""
    MOT_THR_MAX: float = 100.0
    """Throttle maximum [%], 5-100."""
    PILOT_STEER_TYPE: int = 0
    """0 default / 2: steering reversed while reversing; 3: unchanged (1 paddles: not here)."""

    def __post_init__(self) -> None:
        if self.FRAME_TYPE not in FRAMES:
            raise ValueError(f"FRAME_TYPE must be one of {sorted(FRAMES)}, got {self.FRAME_TYPE}")
        if self.PILOT_STEER_TYPE not in (0, 2, 3):
            raise ValueError(f"PILOT_STEER_TYPE must be 0, 2 or 3, got {self.PILOT_STEER_TYPE}")


def mix(factors: Factors, throttle: float, steering: float, lateral: float) -> list[float]:
    """Omni mix with ArduPilot's saturation scaling: all outputs scaled so the largest fits."""
    out = [throttle * ft + steering * fs + lateral * fl for ft, fs, fl in factors]
    biggest = max(1.0, max(abs(o) for o in out))
    return [o / biggest for o in out]


@dataclass(frozen=True, slots=True)
class MixOutput:
    """One mixer step."""

    motors: tuple[float, ...]
    """Motor outputs in [-1, 1] (after scaling, MOT_THR_MIN and MOT_THST_EXPO)."""
    throttle: float
    """Throttle after the slew limit [-1, 1]."""
    steering: float
    """Steering after the reverse rule [-1, 1]."""
    lateral: float
    """Lateral [-1, 1]."""
    scale: float
    """Mixer scaling applied (1 = none; < 1 the polytope limit was hit)."""


class OmniMixer:
    """Stateful (the slew limit remembers the last throttle) ArduPilot omni output path."""

    def __init__(self, params: MixerParams) -> None:
        self.params = params
        self.factors = FRAMES[params.FRAME_TYPE]
        self.throttle_prev = 0.0

    @property
    def n_motors(self) -> int:
        return len(self.factors)

    def reset(self) -> None:
        self.throttle_prev = 0.0

    def _slew(self, throttle: float, dt: float) -> float:
        rate = self.params.MOT_SLEWRATE
        if rate <= 0.0:
            return throttle
        step = rate * 0.01 * dt
        prev = self.throttle_prev
        return min(max(throttle, prev - step), prev + step)

    def step(self, throttle: float, steering: float, lateral: float, dt: float) -> MixOutput:
        """Pilot inputs in [-1, 1] held for ``dt`` [s] -> motor outputs."""
        p = self.params
        clip = _clip1
        throttle, steering, lateral = clip(throttle), clip(steering), clip(lateral)
        reverse_rule = p.PILOT_STEER_TYPE in (0, 2)
        if reverse_rule and throttle < 0.0:
            steering = -steering
        limited = self._slew(throttle, dt)
        if reverse_rule and (throttle < 0.0) != (limited < 0.0):
            steering = -steering
        thr_max = p.MOT_THR_MAX * 0.01
        limited = min(max(limited, -thr_max), thr_max)
        limited = self._slew(limited, dt)  # AP_MotorsUGV::output slews again (a no-op here)
        self.throttle_prev = limited
        raw = [limited * ft + steering * fs + lateral * fl for ft, fs, fl in self.factors]
        biggest = max(1.0, max(abs(o) for o in raw))
        scale = 1.0 / biggest
        thr_min = p.MOT_THR_MIN * 0.01
        motors = []
        for o in raw:
            x = o * scale
            if thr_min > 0.0 and x != 0.0:
                x = math.copysign(thr_min, x) + x * (1.0 - thr_min)
            motors.append(expo_inverse(x, p.MOT_THST_EXPO))
        return MixOutput(tuple(motors), limited, steering, lateral, scale)


def _clip1(x: float) -> float:
    if not math.isfinite(x):
        return 0.0
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
