"""What the firmware does after power-on, as far as a companion computer sees it.

Measured on ArduPilot Rover SITL (docs/sitl.md): plain text ("Init Gyro**" and a newline) on
the MAVLink port while the gyros initialise; ARM refused for ~15-20 s while the pre-arm
checks fail, with the reason in STATUSTEXT "PreArm: ..." (on every refused ARM and every
30 s while disarmed); LOCAL_POSITION_NED only once the EKF has an origin. Both periods run
on the vehicle's time since boot (sim time, time_boot_ms) and are parameters,
ASV_PREARM_S (default 15 s) and ASV_EKF_ORIGIN_S (default 11 s); 0 turns them off (fast
tests: :data:`asvpilot_sim.sitl.params.FAST_BOOT`). The boot text belongs to the gyro
initialisation: it is written only when ASV_PREARM_S > 0.
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot_sim.sitl.params import ParamTable

__all__ = ["BOOT_TEXT", "ORIGIN_TEXT", "PREARM_REPORT_S", "PREARM_TEXT", "Boot"]

BOOT_TEXT = b"Init Gyro**\n"
PREARM_TEXT = "PreArm: Gyros still settling"
ORIGIN_TEXT = "EKF3 IMU0 origin set"
PREARM_REPORT_S = 30.0


class Boot:
    """The boot periods (sim time since boot ``t`` [s])."""

    def __init__(self, params: ParamTable, notify: Callable[[str, int], None]) -> None:
        self.params = params
        self.notify = notify
        self.next_report_t = 0.0
        self.origin_announced = False

    def prearm_passed(self, t: float) -> bool:
        return t >= self.params["ASV_PREARM_S"]

    def origin_set(self, t: float) -> bool:
        return t >= self.params["ASV_EKF_ORIGIN_S"]

    def boot_text(self) -> bytes:
        """What the firmware writes as plain text at power-on (b'' without a gyro period)."""
        return BOOT_TEXT if self.params["ASV_PREARM_S"] > 0 else b""

    def refuse_arm(self, t: float) -> bool:
        """An ARM request at ``t``: True (and the reason sent) while the checks fail."""
        if self.prearm_passed(t):
            return False
        self.notify(PREARM_TEXT, mavlink.MAV_SEVERITY_CRITICAL)
        self.next_report_t = t + PREARM_REPORT_S
        return True

    def tick(self, t: float, armed: bool) -> None:
        """The periodic PreArm report and the one-time EKF origin text."""
        if not armed and not self.prearm_passed(t) and t >= self.next_report_t:
            self.next_report_t = t + PREARM_REPORT_S
            self.notify(PREARM_TEXT, mavlink.MAV_SEVERITY_CRITICAL)
        if not self.origin_announced and self.params["ASV_EKF_ORIGIN_S"] > 0 and self.origin_set(t):
            self.origin_announced = True
            self.notify(ORIGIN_TEXT, mavlink.MAV_SEVERITY_INFO)
