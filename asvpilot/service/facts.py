"""The facts the policy decides on: :func:`policy_inputs` reads them off the core's pieces
at ``now`` into one :class:`~asvpilot.service.safety.PolicyInputs` (no decision here: that is
:func:`asvpilot.service.safety.decide`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from asvpilot.link.modes import MANUAL
from asvpilot.service.safety import PolicyInputs
from asvpilot.service.vehicle_link import Latch

if TYPE_CHECKING:
    from asvpilot.service.core import BridgeCore
    from asvpilot.service.vehicle_state import VehicleState

__all__ = ["policy_inputs", "pose_missing"]


def pose_missing(state: VehicleState) -> str:
    """The one state message that has never arrived while the other has ('' else)."""
    lp, att = state.lp_rx > -math.inf, state.att_rx > -math.inf
    if att and not lp:
        return "LOCAL_POSITION_NED"
    if lp and not att:
        return "ATTITUDE"
    return ""


def policy_inputs(core: BridgeCore, now: float) -> PolicyInputs:
    """The facts the policy decides on, at ``now``."""
    cfg = core.cfg
    s = cfg.safety
    v = core.vehicle
    mode_reason = ""
    if core.needs_manual and v.mode != MANUAL:
        mode_reason = f"vehicle not in MANUAL (mode {v.mode})"
    dg = core.diagnosis
    hint = dg.rejected_hint()
    fault = core.fault.active(now)
    if fault.startswith("vehicle ignores setpoints"):
        fault += hint
    return PolicyInputs(
        heartbeat_age_s=v.heartbeat_age(now),
        heartbeat_timeout_s=s.heartbeat_timeout_s,
        pose_complete=core.state.complete,
        pose_age_s=core.state.age(now),
        stale_timeout_s=core.stale_timeout_s(),
        streams=core.streams.below_minimum() or dg.gcs_sysid_blocker(),
        pose_missing=pose_missing(core.state),
        armed=v.armed,
        mode_reason=mode_reason,
        conflict=core.conflict.active(now, core.state.conflict_t, s.conflict_hold_s),
        fault=fault,
        disarmed_hint=hint,
        disarm_latched=v.latch is Latch.LATCHED,
        link_hint=core.link_hint + dg.waiting_hint(dg.unsigned_rejected(), cfg.link.vehicle_sysid),
        since_start_s=now - core.started,
        vehicle_timeout_s=s.vehicle_timeout_s,
        restart_on_resume=cfg.control.restart_on_resume,
        wants_mode=s.set_manual and v.mode != MANUAL,
        wants_arm=s.arm and not v.armed and core.startup.may_arm,
        vehicle_restarted=v.restarted,
    )
