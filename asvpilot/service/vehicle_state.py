"""Vehicle state from LOCAL_POSITION_NED + ATTITUDE: the one place MAVLink units and frames
become the controller's eta and nu.

- eta = (x, y, yaw): LOCAL_POSITION_NED.x/.y [m] and ATTITUDE.yaw [rad], NED, no flips.
- nu = (u, v, r): ``[u, v] = R(yaw)^T [vx, vy]`` with the measured yaw, ``r = yawspeed``.

Each message is stamped with the local receive time (the sender's time_boot_ms is another
clock). Messages with non-finite or implausible values are rejected and counted.

time_boot_ms is a uint32 that wraps after 49.7 days: it is unwrapped (a step counts forward
when it is less than 2^31 ms modulo 2^32), so a wrap is just time going on. The rules below
hold on a shared source (a radio, a serial link, a router, ``tcpin``), where anybody's packets
arrive with the vehicle's ids (docs/security.md, issue 17):

- **A forward jump is never taken on one packet.** A stamp that runs ahead of our receive
  clock by more than 500 ms (``JUMP_MS``), or a position that does not follow from the last
  one and the velocities (more than ``1 m + 0.5 dt + dt^2`` off), starts a *candidate*: it is
  rejected, and taken only when ``CONFIRM`` (3) packets in a row continue it. A packet that
  continues the old stream instead contradicts the candidate: two senders, a **conflict**
  (:attr:`conflict_t`, FAILSAFE at once).
- **A stamp that goes back** by less than 500 ms is reordering (rejected); by more while the
  stream is fresh (younger than ``stale_s``) a second clock (rejected). Either is an
  *episode* when it follows an accepted packet and, for reordering, when its position does not
  lie on the track; four episodes within a second are a conflict. Two interleaved pose streams
  make every other packet an episode (or contradict a candidate), whatever their sequence
  numbers; a lone straggler, or a burst of them, is one episode.
- **A reboot** is inferred only from what one looks like: the pose streams silent for
  ``stale_s``, a HEARTBEAT gap of at least ``REBOOT_HB_GAP_S`` ending after the pose went
  silent (:meth:`VehicleState.note_heartbeat`), and a restarted clock on *both* pose streams
  for ``CONFIRM`` packets each. Then the new epoch is taken and ``reboots`` goes up. A packet
  with a small time_boot_ms in the middle of a live stream, or one after an outage while the
  heartbeat went on, is never a reboot.

Sequence gaps are counted by the link codec.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from asvpilot.frames import earth_to_body

__all__ = ["StateCounters", "VehicleState", "state_from_fields"]

Vec3 = tuple[float, float, float]

JUMP_MS = 500
CONFLICT_JUMP_MS = JUMP_MS
CONFLICT_EPISODES = 4
CONFIRM = 3
REBOOT_HB_GAP_S = 1.2
WRAP = 1 << 32
HALF = 1 << 31
LP, ATT = "local_position", "attitude"


def state_from_fields(
    x: float, y: float, vx: float, vy: float, yaw: float, yawspeed: float
) -> tuple[Vec3, Vec3]:
    """(eta, nu) from the MAVLink fields (the conversion the service applies)."""
    u, v = earth_to_body(yaw, vx, vy)
    return (x, y, yaw), (u, v, yawspeed)


@dataclass
class StateCounters:
    """What the state estimator accepted and refused."""

    positions: int = 0
    attitudes: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    reboots: int = 0

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1


@dataclass
class _Clock:
    """The accepted time_boot_ms of one stream: raw, unwrapped, and when it arrived."""

    raw: int = -1
    ms: int = -1
    rx: float = -math.inf
    in_back: bool = False


@dataclass
class _Candidate:
    """A jump (or a restarted clock) waiting for the packets that confirm it."""

    reboot: bool
    raw: int
    rx: float
    value: tuple[float, float, float, float] | None
    n: int = 1


def _follows(
    prev: tuple[float, float, float, float] | None,
    dt: float,
    new: tuple[float, float, float, float] | None,
) -> bool:
    """Whether position ``new`` follows from ``prev`` over ``dt`` s with their velocities."""
    if prev is None or new is None:
        return True
    x, y, vx, vy = prev
    px = x + 0.5 * (vx + new[2]) * dt
    py = y + 0.5 * (vy + new[3]) * dt
    return math.hypot(new[0] - px, new[1] - py) <= 1.0 + 0.5 * abs(dt) + dt * dt


class VehicleState:
    """Latest validated pose and velocity, with receive times.

    Parameters
    ----------
    max_speed, max_yaw_rate, max_position : float
        Plausibility bounds; beyond them a message is rejected.
    """

    def __init__(
        self,
        *,
        max_speed: float = 20.0,
        max_yaw_rate: float = 10.0,
        max_position: float = 1e5,
        stale_s: float = 0.5,
    ) -> None:
        self.max_speed = max_speed
        self.max_yaw_rate = max_yaw_rate
        self.max_position = max_position
        self.stale_s = stale_s
        self.counters = StateCounters()
        self.conflict_t = -math.inf
        """When two senders were last seen on the vehicle's pose streams."""
        self._episodes: deque[float] = deque(maxlen=CONFLICT_EPISODES)
        self._hb_last: float | None = None
        self._hb_gap_end = -math.inf
        self.reset()

    def reset(self) -> None:
        """Forget everything (after a vehicle reboot or link loss)."""
        self.lp: tuple[float, float, float, float] | None = None  # x, y, vx, vy
        self.att: tuple[float, float] | None = None  # yaw, yawspeed
        self._clocks = {LP: _Clock(), ATT: _Clock()}
        self._cand: dict[str, _Candidate | None] = {LP: None, ATT: None}
        self.version = 0
        """Increments each time both messages have been updated since the last increment
        (a lockstep SITL sends them as a pair; this never mixes a new position with the
        previous attitude)."""
        self._lp_new = False
        self._att_new = False

    @property
    def lp_ms(self) -> int:
        return self._clocks[LP].ms

    @property
    def att_ms(self) -> int:
        return self._clocks[ATT].ms

    @property
    def lp_rx(self) -> float:
        return self._clocks[LP].rx

    @property
    def att_rx(self) -> float:
        return self._clocks[ATT].rx

    def note_heartbeat(self, now: float) -> None:
        """A HEARTBEAT from the vehicle (a reboot shows as a gap in them)."""
        if self._hb_last is not None and now - self._hb_last >= REBOOT_HB_GAP_S:
            self._hb_gap_end = now
        self._hb_last = now

    def _episode(self, kind: str, now: float) -> None:
        c = self._clocks[kind]
        if c.in_back:
            return
        c.in_back = True
        self._episodes.append(now)
        if len(self._episodes) == CONFLICT_EPISODES and now - self._episodes[0] <= 1.0:
            self.conflict_t = now

    def _continues(
        self, raw: int, rx: float, prev: Any, raw_new: int, now: float, value: Any
    ) -> int | None:
        """The forward step [ms] if a packet continues (raw, rx, prev) in time and position."""
        d = (raw_new - raw) % WRAP
        if not 0 < d < HALF or d - (now - rx) * 1000.0 > JUMP_MS:
            return None
        return d if _follows(prev, d / 1000.0, value) else None

    def _unwrap(self, kind: str, raw: int, now: float, value: Any) -> int | None:
        """The unwrapped stamp of an accepted message, None if rejected (see module doc)."""
        c = self._clocks[kind]
        if c.raw < 0:
            c.raw, c.ms = raw, raw
            return raw
        prev = self.lp if kind == LP else None
        cand = self._cand[kind]
        if cand is not None:
            if self._continues(cand.raw, cand.rx, cand.value, raw, now, value) is not None:
                cand.n, cand.raw, cand.rx, cand.value = cand.n + 1, raw, now, value
                if cand.reboot:
                    return self._maybe_reboot(kind, raw, now)
                if cand.n >= CONFIRM:  # the stream that follows confirms the jump
                    self._cand[kind] = None
                    c.ms += (raw - c.raw) % WRAP
                    c.raw = raw
                    return c.ms
                self.counters.reject(f"{kind}: time_boot_ms or position jumped (unconfirmed)")
                return None
            if self._continues(c.raw, c.rx, prev, raw, now, value) is not None:
                self._cand[kind] = None  # the old stream goes on: two senders
                self.conflict_t = now
        d = (raw - c.raw) % WRAP
        if 0 < d < HALF:
            if self._continues(c.raw, c.rx, prev, raw, now, value) is None:
                self._cand[kind] = _Candidate(False, raw, now, value)
                self.counters.reject(f"{kind}: time_boot_ms or position jumped (unconfirmed)")
                return None
            c.raw = raw
            c.ms += d
            c.in_back = False
            return c.ms
        if d == 0:
            self.counters.reject(f"{kind}: duplicate time_boot_ms")
            return None
        back = WRAP - d
        if back < JUMP_MS:
            self.counters.reject(f"{kind}: time_boot_ms went backwards")
            if not _follows(prev, -back / 1000.0, value):
                self._episode(kind, now)  # not a straggler of this track
            return None
        if now - c.rx <= self.stale_s:
            self.counters.reject(f"{kind}: time_boot_ms jumped back (second clock)")
            self._episode(kind, now)
            return None
        self._cand[kind] = _Candidate(True, raw, now, value)
        return self._maybe_reboot(kind, raw, now)

    def _maybe_reboot(self, kind: str, raw: int, now: float) -> int | None:
        """Take the restarted clock if it looks like a reboot (see module doc)."""
        cands = [self._cand[LP], self._cand[ATT]]
        silent_since = max(c.rx for c in self._clocks.values())
        if (
            all(x is not None and x.reboot and x.n >= CONFIRM for x in cands)
            and self._hb_gap_end > silent_since
        ):
            self.counters.reboots += 1
            self.reset()
            c = self._clocks[kind]
            c.raw, c.ms = raw, raw
            return raw
        self.counters.reject(f"{kind}: time_boot_ms restarted (reboot unconfirmed)")
        return None

    def on_local_position(self, msg: Any, now: float) -> bool:
        """Ingest LOCAL_POSITION_NED received at ``now`` (monotonic s); False if rejected."""
        x, y, vx, vy = msg.x, msg.y, msg.vx, msg.vy
        if not all(math.isfinite(z) for z in (x, y, vx, vy)):
            self.counters.reject("local_position: non-finite")
            return False
        if abs(x) > self.max_position or abs(y) > self.max_position:
            self.counters.reject("local_position: implausible position")
            return False
        if math.hypot(vx, vy) > self.max_speed:
            self.counters.reject("local_position: implausible speed")
            return False
        value = (float(x), float(y), float(vx), float(vy))
        ms = self._unwrap(LP, int(msg.time_boot_ms), now, value)
        if ms is None:
            return False
        self.lp = value
        self._clocks[LP].rx = now
        self.counters.positions += 1
        self._lp_new = True
        self._maybe_complete()
        return True

    def on_attitude(self, msg: Any, now: float) -> bool:
        """Ingest ATTITUDE received at ``now``; False if rejected."""
        yaw, r = msg.yaw, msg.yawspeed
        if not (math.isfinite(yaw) and math.isfinite(r)):
            self.counters.reject("attitude: non-finite")
            return False
        if abs(yaw) > math.pi + 1e-3:
            self.counters.reject("attitude: yaw outside [-pi, pi]")
            return False
        if abs(r) > self.max_yaw_rate:
            self.counters.reject("attitude: implausible yaw rate")
            return False
        ms = self._unwrap(ATT, int(msg.time_boot_ms), now, None)
        if ms is None:
            return False
        self.att = (yaw, r)
        self._clocks[ATT].rx = now
        self.counters.attitudes += 1
        self._att_new = True
        self._maybe_complete()
        return True

    def _maybe_complete(self) -> None:
        if self._lp_new and self._att_new:
            self._lp_new = self._att_new = False
            self.version += 1

    @property
    def half_pair(self) -> bool:
        """One message of the next pair is in, the other not yet (eta_nu would mix them)."""
        return self._lp_new != self._att_new

    @property
    def complete(self) -> bool:
        return self.lp is not None and self.att is not None

    def age(self, now: float) -> float:
        """Seconds since the older of the two messages arrived (inf if none)."""
        return now - min(self.lp_rx, self.att_rx)

    @property
    def time_ms(self) -> int:
        """The vehicle's time of the current state [ms] (max of both stamps, unwrapped)."""
        return max(self.lp_ms, self.att_ms)

    def eta_nu(self) -> tuple[Vec3, Vec3]:
        """Current (eta, nu); call only when :attr:`complete`."""
        assert self.lp is not None and self.att is not None
        x, y, vx, vy = self.lp
        yaw, r = self.att
        return state_from_fields(x, y, vx, vy, yaw, r)
