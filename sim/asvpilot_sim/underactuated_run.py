"""Runs of the underactuated presets and their figures (docs/underactuated.md).

:func:`path_run` runs every controller of a scenario with the offline runner and returns, per
controller: cross-track RMS / max of the CG over the steady-state window (all of it, and the
straight legs of a lawnmower or waypoint path: rows where the reference turns at less than
1e-6 rad/s), the effort
(RMS of the applied force and moment as fractions of the hull's full scale), the peak thrust
of each propeller or the peak rudder angle and shaft speed against their limits, and whether
the run diverged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from asvpilot.control.factory import ControllerConfig
from asvpilot.trajectory import build_trajectory
from asvpilot_sim.hulls import RudderBoat, TwinThrusters
from asvpilot_sim.pathmetrics import path_figures, sample_path
from asvpilot_sim.scenario import RunLog, ScenarioConfig, run_controller

__all__ = ["full_scale", "path_run", "run_figures"]


def full_scale(cfg: ScenarioConfig) -> tuple[float, float]:
    """(X, N) full scale of the hull's actuators (for the effort figure)."""
    a = cfg.actuators
    if a.type == "twin":
        lim = a.twin.limits()
        return (lim.tau_max[0], lim.tau_max[2])
    if a.type == "rudder":
        rl = a.rudder.limits()
        return (rl.tau_max[0], rl.tau_max[2])
    sat = cfg.saturation
    return (float(sat.tau_max[0]), float(sat.tau_max[2]))


def run_figures(cfg: ScenarioConfig, log: RunLog) -> dict[str, Any]:
    """The figures of one run (module docstring)."""
    out: dict[str, Any] = {"diverged": log.diverged, "reason": log.reason}
    if log.diverged:
        return out
    traj = build_trajectory(cfg.trajectory)
    path = sample_path(traj, cfg.duration)
    t = log.column("t")
    xy = np.stack([log.column("x"), log.column("y")], 1)
    tau = np.stack([log.column("tau_u"), log.column("tau_v"), log.column("tau_r")], 1)
    w = cfg.metrics.ss_window or (cfg.duration / 3.0, cfg.duration)
    fs = full_scale(cfg)
    out.update(path_figures(t, xy, tau, path, w, fs))
    straight = np.array([abs(traj.reference(float(tt)).r_d) < 1e-6 for tt in t])
    if cfg.trajectory.type in ("lawnmower", "waypoints") and straight.any():
        legs = path_figures(t, xy, tau, path, w, fs, select=straight)
        out["legs_cross_track_rms"] = legs["cross_track_rms"]
        out["legs_cross_track_max"] = legs["cross_track_max"]
    act = log.extra.get("actuators")
    if isinstance(act, TwinThrusters):
        out["peak_thrust"] = [float(x) for x in act.peak_thrust]
        out["peak_reverse"] = [float(x) for x in act.peak_reverse]
        out["thrust_limits"] = [act.cfg.thrust_max, act.cfg.thrust_rev]
        out["within_limits"] = bool(
            max(act.peak_thrust) <= act.cfg.thrust_max * (1 + 1e-9)
            and max(act.peak_reverse) <= act.cfg.thrust_rev * (1 + 1e-9)
        )
    elif isinstance(act, RudderBoat):
        out["peak_delta"] = float(act.peak_delta)
        out["peak_n"] = float(act.peak_n)
        out["within_limits"] = bool(
            act.peak_delta <= act.cfg.delta_max * (1 + 1e-9)
            and act.peak_n <= act.cfg.n_max * (1 + 1e-9)
        )
    return out


def path_run(
    cfg: ScenarioConfig, controllers: tuple[ControllerConfig, ...] | None = None
) -> dict[str, dict[str, Any]]:
    """Figures of every controller (or of ``controllers``) on the scenario."""
    return {
        c.name: run_figures(cfg, run_controller(cfg, c)) for c in controllers or cfg.controllers
    }
