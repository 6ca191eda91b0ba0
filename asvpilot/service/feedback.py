"""Does the vehicle apply what we send? The setpoint-feedback check, for every encoder.

The strategy is picked at construction from the encoder (:func:`feedback_for`):

- ``rc_override``: RC_CHANNELS shows the RC inputs an ArduPilot autopilot uses (our
  overrides when it accepts them); compared with the PWMs we sent, to +-2 us. Mismatch: no
  command of the last 0.5 s matches.
- ``manual_control``, ``actuator_control``: SERVO_OUTPUT_RAW shows the outputs the vehicle
  drives; we read the outputs on the channels of ``encoder.rc_channels`` (ArduPilot: the
  throttle / lateral / steering SERVOn_FUNCTION outputs; the bundled SITL reports what it
  applies there for every input path). How outputs relate to our command depends on the
  vehicle's mixer, thrust curves and slew limits, so the check is scale-free: mismatch when
  the outputs stay neutral (within 10 us of 1500, or 0 = not driven) while every command of
  the last second asked for at least 0.1 of full scale on some axis. That is what a vehicle
  that ignores the message looks like; a vehicle that applies it wrongly is not detected.

When the mismatch lasts longer than ``safety.ignored_timeout_s``, the vehicle ignores us (a
SYSID_MYGCS / MAV_GCS_SYSID that moved, signing on one side only, a vehicle that dropped our
link, a vehicle in its own failsafe): a fault, and FAILSAFE with the reason "vehicle ignores
setpoints".
"""

from __future__ import annotations

from collections import deque
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.setpoint import RcChannels, norm_from_pwm, pwm_from_norm

__all__ = ["RECENT_S", "Feedback", "RcFeedback", "ServoFeedback", "feedback_for"]

Vec3 = tuple[float, float, float]
RECENT_S = 0.5
PWM_TOLERANCE_US = 2
SERVO_RECENT_S = 1.0
NEUTRAL_NORM = 0.02
ACTIVE_NORM = 0.1


class Feedback:
    """Compares what the vehicle reports applying with the commands we sent."""

    msgid = -1
    mtype = ""
    recent_s = RECENT_S

    def __init__(self, channels: RcChannels, ignored_timeout_s: float) -> None:
        self.channels = (channels.surge, channels.sway, channels.yaw)
        self.ignored_timeout_s = ignored_timeout_s
        self.sent: deque[tuple[float, tuple[float, ...]]] = deque(maxlen=64)
        self.mismatch_since: float | None = None

    def reset(self) -> None:
        self.mismatch_since = None

    def record(self, now: float, u: Vec3) -> None:
        """The normalised command ``u`` went out at ``now``."""
        raise NotImplementedError

    def reported(self, msg: Any) -> tuple[float, ...]:
        """The vehicle's values for (surge, sway, yaw), comparable with :meth:`record`'s."""
        raise NotImplementedError

    def describe(self, got: tuple[float, ...]) -> str:
        raise NotImplementedError

    def mismatch(self, got: tuple[float, ...], recent: list[tuple[float, ...]]) -> bool:
        """Whether ``got`` shows that none of the ``recent`` (non-empty) commands is applied."""
        raise NotImplementedError

    def on_feedback(self, msg: Any, now: float, *, tracking: bool) -> str:
        """'' or the reason the vehicle ignores our setpoints (checked only while tracking)."""
        if not tracking:
            self.mismatch_since = None
            return ""
        got = self.reported(msg)
        recent = [p for t, p in self.sent if now - t <= self.recent_s]
        if not recent or not self.mismatch(got, recent):
            self.mismatch_since = None
            return ""
        if self.mismatch_since is None:
            self.mismatch_since = now
            return ""
        held = now - self.mismatch_since
        if held > self.ignored_timeout_s:
            self.mismatch_since = None
            return f"vehicle ignores setpoints ({self.describe(got)} for {held:.1f} s)"
        return ""


class RcFeedback(Feedback):
    """RC_CHANNELS against the RC overrides we sent (PWM)."""

    msgid = mavlink.MAVLINK_MSG_ID_RC_CHANNELS
    mtype = "RC_CHANNELS"

    def record(self, now: float, u: Vec3) -> None:
        self.sent.append((now, tuple(float(pwm_from_norm(x)) for x in u)))

    def reported(self, msg: Any) -> tuple[float, ...]:
        return tuple(float(getattr(msg, f"chan{c}_raw")) for c in self.channels)

    def describe(self, got: tuple[float, ...]) -> str:
        return f"RC_CHANNELS {tuple(int(x) for x in got)}"

    def mismatch(self, got: tuple[float, ...], recent: list[tuple[float, ...]]) -> bool:
        def applied(p: tuple[float, ...]) -> bool:
            return all(abs(a - b) <= PWM_TOLERANCE_US for a, b in zip(got, p, strict=True))

        return not any(applied(p) for p in recent)


class ServoFeedback(Feedback):
    """SERVO_OUTPUT_RAW neutral while we command (scale-free: see the module doc)."""

    msgid = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW
    mtype = "SERVO_OUTPUT_RAW"
    recent_s = SERVO_RECENT_S  # outputs lag the command (slew limits, thruster dynamics)

    def record(self, now: float, u: Vec3) -> None:
        self.sent.append((now, tuple(u)))

    def reported(self, msg: Any) -> tuple[float, ...]:
        out = []
        for c in self.channels:
            pwm = int(getattr(msg, f"servo{c}_raw", 0)) if c <= 16 else 0
            out.append(0.0 if pwm == 0 else norm_from_pwm(pwm))
        return tuple(out)

    def describe(self, got: tuple[float, ...]) -> str:
        return f"SERVO_OUTPUT_RAW {tuple(pwm_from_norm(x) for x in got)}"

    def mismatch(self, got: tuple[float, ...], recent: list[tuple[float, ...]]) -> bool:
        neutral = all(abs(g) <= NEUTRAL_NORM for g in got)
        return neutral and all(max(abs(x) for x in p) >= ACTIVE_NORM for p in recent)


def feedback_for(kind: str, channels: RcChannels, ignored_timeout_s: float) -> Feedback:
    """The check for encoder ``kind`` (picked once, at construction)."""
    if kind == "rc_override":
        return RcFeedback(channels, ignored_timeout_s)
    return ServoFeedback(channels, ignored_timeout_s)
