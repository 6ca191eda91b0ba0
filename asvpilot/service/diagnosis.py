"""Why the vehicle does not do what the service asks: hints for the operator (issue 21).

An unsigned service against a signed vehicle used to sit in "ready: waiting: vehicle
disarmed" forever, or flap with "vehicle ignores setpoints", with no word about signing; a
GCS sysid the autopilot does not take overrides from looked the same. :class:`Diagnosis`
collects the evidence (pure, fed by the core) and says which it is:

- **we sign, the vehicle does not** (or signs with another key): packets with the vehicle's
  ids are rejected by our signature check (``unsigned_rejected``): said in the WAITING hint;
- **the vehicle signs, we do not**: its packets carry signatures, ours none, so a signing
  autopilot rejects what we send: appended to "vehicle disarmed" / "ignores setpoints";
- **the autopilot takes overrides from another sysid**: the service reads ``MAV_GCS_SYSID``
  (``SYSID_MYGCS`` on older firmware) with PARAM_REQUEST_READ; a value other than
  ``link.sysid`` blocks tracking with a reason that names both numbers and the fix.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["GCS_SYSID_PARAMS", "Diagnosis"]

GCS_SYSID_PARAMS = ("MAV_GCS_SYSID", "SYSID_MYGCS")
"""Current ArduPilot name first; older firmware has only the second."""
PARAM_RETRY_S = 3.0
PARAM_TRIES = 3


class Diagnosis:
    """Evidence about signing and the GCS sysid, and the hints it implies."""

    def __init__(self, *, our_sysid: int, we_sign: bool, checks_gcs_sysid: bool) -> None:
        self.our_sysid = our_sysid
        self.we_sign = we_sign
        self.checks_gcs_sysid = checks_gcs_sysid
        self.vehicle_signed = 0
        self.gcs_sysid: dict[str, int] = {}
        self.param_tries = 0
        self.next_param_request = 0.0
        self.unsigned_rejected: Callable[[], int] = lambda: 0
        """How many packets with the vehicle's ids failed our signature check (the shell's
        endpoint counts them; the core never sees them)."""

    # ------------------------------------------------------------------ evidence
    def on_vehicle_message(self, msg: Any) -> None:
        if msg.get_signed():
            self.vehicle_signed += 1
        if msg.get_type() == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else ""
            name = name.rstrip("\x00")
            value = float(msg.param_value)
            if name in GCS_SYSID_PARAMS and math.isfinite(value) and 0 < value < 256:
                self.gcs_sysid[name] = round(value)

    def requests(self, now: float, target: tuple[int, int]) -> list[Any]:
        """PARAM_REQUEST_READ for the GCS sysid parameters, a few times until one answers."""
        if (
            not self.checks_gcs_sysid
            or self.gcs_sysid
            or self.param_tries >= PARAM_TRIES
            or now < self.next_param_request
        ):
            return []
        self.param_tries += 1
        self.next_param_request = now + PARAM_RETRY_S
        return [
            mavlink.MAVLink_param_request_read_message(target[0], target[1], name.encode(), -1)
            for name in GCS_SYSID_PARAMS
        ]

    # ------------------------------------------------------------------ hints
    def gcs_sysid_blocker(self) -> str:
        """'' or why the autopilot will ignore our overrides (names the parameter)."""
        if not self.checks_gcs_sysid or not self.gcs_sysid:
            return ""
        name = next(n for n in GCS_SYSID_PARAMS if n in self.gcs_sysid)
        value = self.gcs_sysid[name]
        if value == self.our_sysid:
            return ""
        return (
            f"the autopilot takes setpoints only from sysid {value} ({name}), the service is "
            f"sysid {self.our_sysid}: set {name} {self.our_sysid} or link.sysid {value}"
        )

    def rejected_hint(self) -> str:
        """Appended to "vehicle disarmed" / "ignores setpoints" when signing explains it."""
        if self.vehicle_signed and not self.we_sign:
            return (
                " (the vehicle signs its packets and the service does not: a signing "
                "autopilot rejects ours; set link.signing_key_file)"
            )
        return ""

    def waiting_hint(self, unsigned_rejected: int, vehicle_sysid: int) -> str:
        """Appended to the WAITING hint when our signature check is what keeps the vehicle out."""
        if self.we_sign and unsigned_rejected:
            return (
                f"; {unsigned_rejected} packets with sysid {vehicle_sysid}'s ids were "
                "unsigned or signed with another key (is signing set up on the autopilot "
                "with the same key?)"
            )
        return ""
