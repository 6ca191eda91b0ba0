"""The batch run loop: references, sensors, estimator, controller, plant, running metrics,
optional traces.

Sensors and estimator are the scalar runner's (:func:`asvpilot_sim.scenario.run_controller`):
one :class:`~asvpilot_sim.sensors.SensorBank` of every vessel (SensorModel's kernel on arrays,
with each vessel's own seeded generators: the same seed gives the same noise as the scalar
run), and the vessels whose scenario estimates run behind the
:class:`~asvpilot.estimation.StateEstimator` stacked like the controllers (one kernel on (N,)
arrays; its configuration resolved by :func:`asvpilot.estimation.behind_estimator`).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from asvpilot.control.factory import ControllerConfig
from asvpilot.estimation import (
    SensorsConfig,
    behind_estimator,
    build_estimator,
    noise_levels,
    sensor_latency,
)
from asvpilot.metrics import TrackingMetrics, error_norm, window_mask
from asvpilot.model import build_hull, build_params
from asvpilot.runlog import COLUMNS
from asvpilot.trajectory import Reference
from asvpilot_sim.batch.controllers import BatchController, BatchStep, RefArrays, stack, take_rows
from asvpilot_sim.batch.plant import Arr, BatchPlant, HullBatchPlant, wrap_pi
from asvpilot_sim.batch.support import check_controller, check_scenario
from asvpilot_sim.scenario import ScenarioConfig, scenario_reference
from asvpilot_sim.sensors import SensorBank

__all__ = ["BatchResult", "run_batch"]

METRIC_NAMES = (
    "rms_error_norm_ss",
    "max_error_norm_ss",
    "peak_error_norm",
    "iae",
    "max_abs_tau_u",
    "max_abs_tau_v",
    "max_abs_tau_r",
    "tau_tv_u",
    "tau_tv_v",
    "tau_tv_r",
    "tau_rms_u",
    "tau_rms_v",
    "tau_rms_r",
)


@dataclass
class BatchResult:
    """Per-vessel outcome of :func:`run_batch` (arrays of shape (N,), vessel order kept).

    ``metrics`` holds the figures of :func:`asvpilot_sim.scenario.metrics` (``max_abs_tau``
    split per axis); NaN where a vessel diverged. ``traces`` maps a vessel index to its rows
    in :data:`asvpilot.runlog.COLUMNS` order.
    """

    diverged: Arr
    diverged_at: Arr
    reason: list[str]
    metrics: dict[str, Arr]
    substeps: Arr
    control_steps: Arr
    final_state: Arr
    wall_time_s: float
    traces: dict[int, Arr] = field(default_factory=dict)


_SHARED = ("duration", "control_rate_hz", "physics_rate_hz", "stiffness_guard")


def _shared(cfgs: Sequence[ScenarioConfig], name: str) -> Any:
    vals = {getattr(c, name) for c in cfgs}
    if len(vals) != 1:
        raise ValueError(f"every vessel of a batch needs the same {name}, got {sorted(vals)}")
    return vals.pop()


class _References:
    """The reference of each vessel: one scalar trajectory per distinct trajectory config.

    Evaluating the scalar trajectory (and broadcasting it) keeps the reference bit-identical
    to the offline runner's; a sweep over trajectory parameters costs one scalar evaluation
    per distinct trajectory per step.
    """

    def __init__(self, cfgs: Sequence[ScenarioConfig]) -> None:
        keys: dict[str, int] = {}
        self.trajs: list[Any] = []
        group = []
        for c in cfgs:
            # the reference model (if the scenario's `reference` picks it) depends on these
            key = repr((c.trajectory, c.reference, c.actuator_limits, c.duration,
                        c.control_rate_hz))  # fmt: skip
            if key not in keys:
                keys[key] = len(self.trajs)
                self.trajs.append(scenario_reference(c))
            group.append(keys[key])
        self.group = np.array(group, dtype=np.int64)

    def keep(self, idx: Arr) -> None:
        self.group = self.group[idx]

    def at(self, t: float) -> RefArrays:
        if len(self.trajs) == 1:
            return RefArrays(*self.trajs[0].reference(t))
        table = np.array([tuple(tr.reference(t)) for tr in self.trajs])  # (groups, 11)
        rows = table[self.group]
        return RefArrays(*(rows[:, i] for i in range(len(Reference._fields))))


def _limits(cfgs: Sequence[ScenarioConfig]) -> tuple[Arr, Arr]:
    sats = [c.saturation for c in cfgs]
    return np.array([s.tau_min for s in sats], dtype=float), np.array(
        [s.tau_max for s in sats], dtype=float
    )


def _build_one(
    ctls: Sequence[ControllerConfig], lo: Arr, hi: Arr, lims: Sequence[Any] | None = None
) -> BatchController:
    for c in ctls:
        check_controller(c)  # raises UnsupportedOptionError for an unknown kind
    return BatchController(ctls, lo, hi, limits=lims)


def _hull_limits(cfgs: Sequence[ScenarioConfig]) -> list[Any] | None:
    """Per vessel the twin thrusters' limits kernel (issue 19), None for a box; None for all
    boxes."""
    out = [c.actuators.twin.limits() if c.actuators.type == "twin" else None for c in cfgs]
    return out if any(x is not None for x in out) else None


def _take_ref(ref: RefArrays, idx: Arr) -> RefArrays:
    return RefArrays(*(f[idx] if isinstance(f, np.ndarray) else f for f in ref))


class _Controllers:
    """The vessels' controllers, one batch controller per controller name.

    Each group steps its own vessels (its structural options fixed at construction); one
    group covering the whole batch runs without any gather/scatter.
    """

    def __init__(
        self, ctls: Sequence[ControllerConfig], lo: Arr, hi: Arr, lims: Sequence[Any] | None = None
    ) -> None:
        by_name: dict[str, list[int]] = {}
        for i, c in enumerate(ctls):
            by_name.setdefault(c.name, []).append(i)
        self.groups: list[tuple[Any, Arr]] = []
        for idx_list in by_name.values():
            idx = np.array(idx_list, dtype=np.int64)
            sub = None if lims is None else [lims[i] for i in idx_list]
            self.groups.append(
                (_build_one([ctls[i] for i in idx_list], lo[idx], hi[idx], sub), idx)
            )
        self.n = len(ctls)

    def step(
        self, x: Arr, y: Arr, psi: Arr, u: Arr, v: Arr, r: Arr, ref: RefArrays, dt: float
    ) -> BatchStep:
        if len(self.groups) == 1:
            return self.groups[0][0].step(x, y, psi, u, v, r, ref, dt)  # type: ignore[no-any-return]
        n = x.shape[0]
        cmd = [np.empty(n) for _ in range(3)]
        tau = [np.empty(n) for _ in range(3)]
        wn = np.empty(n)
        for ctl, idx in self.groups:
            rep = ctl.step(
                x[idx], y[idx], psi[idx], u[idx], v[idx], r[idx], _take_ref(ref, idx), dt
            )
            for a in range(3):
                cmd[a][idx] = rep.tau_cmd[a]
                tau[a][idx] = rep.tau[a]
            wn[idx] = rep.w_norm
        return BatchStep((cmd[0], cmd[1], cmd[2]), (tau[0], tau[1], tau[2]), wn)

    def keep(self, keep: Arr) -> None:
        """Keep batch positions ``keep`` (sorted); renumber every group's vessels."""
        new_pos = np.full(self.n, -1, dtype=np.int64)
        new_pos[keep] = np.arange(keep.shape[0])
        groups = []
        for ctl, idx in self.groups:
            mine = new_pos[idx] >= 0
            if not mine.any():
                continue
            ctl.keep(np.flatnonzero(mine))
            groups.append((ctl, new_pos[idx[mine]]))
        self.groups = groups
        self.n = keep.shape[0]


class _Sensing:
    """What the vessels' controllers see: each vessel's sensor model (or its true state),
    then, for the vessels that estimate, the stacked estimator (the scalar
    :class:`~asvpilot.estimation.EstimatingController`'s two steps, on arrays)."""

    def __init__(self, cfgs: Sequence[ScenarioConfig], dt: float) -> None:
        sensed = np.array([c.sensors is not None for c in cfgs], dtype=bool)
        self.sensed: Arr | None = sensed if sensed.any() else None
        self.model: SensorBank | None = None
        if self.sensed is not None:  # one model of every vessel (a perfect one where none)
            sensors = [c.sensors or SensorsConfig() for c in cfgs]
            self.model = SensorBank(sensors, dt)
        mask = np.array([c.estimating for c in cfgs], dtype=bool)
        self.mask: Arr | None = mask if mask.any() else None
        self.est: Any = None
        if self.mask is not None:
            ests = [
                build_estimator(
                    c.estimator, dt=dt, latency=sensor_latency(c.sensors), **noise_levels(c.sensors)
                )
                for c in cfgs
            ]
            if len({e.delays for e in ests}) > 1:
                raise ValueError(
                    "every vessel of a batch needs the same estimator delays (latency "
                    "compensation: estimator.latency_s or the sensors' latency, in periods)"
                )
            self.est = stack(ests, "estimator")
        self.tau: Any = (0.0, 0.0, 0.0)

    def see(self, x: Arr, y: Arr, psi: Arr, u: Arr, v: Arr, r: Arr, dt: float) -> list[Arr]:
        """(x, y, psi, u, v, r) as the controllers take them."""
        state = [x, y, psi, u, v, r]
        if self.model is not None and self.sensed is not None:
            seen = self.model.measure_arrays(*state)
            state = [np.where(self.sensed, seen[j], state[j]) for j in range(6)]
        if self.mask is None:
            return state
        eta, nu = self.est.step(tuple(state[:3]), tuple(state[3:]), self.tau, dt)
        hat = [*eta, *nu]
        return [np.where(self.mask, hat[j], state[j]) for j in range(6)]

    def applied(self, tau: Any) -> None:
        """The force the controllers commanded this step: the next prediction's."""
        self.tau = tuple(tau)

    def keep(self, idx: Arr) -> None:
        if self.model is not None and self.sensed is not None:
            self.model.keep(idx)
            self.sensed = self.sensed[idx]
        if self.mask is not None:
            self.mask = self.mask[idx]
            take_rows(self.est, idx)
            self.tau = tuple(t[idx] if isinstance(t, np.ndarray) else t for t in self.tau)


def run_batch(
    scenarios: Sequence[ScenarioConfig],
    controllers: Sequence[ControllerConfig],
    *,
    trace: Sequence[int] = (),
    progress: Callable[[float], None] | None = None,
) -> BatchResult:
    """Run vessel i with ``controllers[i]`` on ``scenarios[i]``, all at once.

    The vessels must share duration, control and physics rates, stiffness guard and the
    steady-state window (everything else, numbers and limits, may differ per vessel).
    Controllers are grouped by name: the vessels of one name need one type and the same
    structural options (robust form, learning law, ...); their gains may differ.

    Raises
    ------
    UnsupportedOptionError
        For an option the batch does not implement (see :mod:`.support`).
    ValueError
        When the vessels cannot share a batch.
    """
    if len(scenarios) != len(controllers) or not scenarios:
        raise ValueError("run_batch needs one controller per scenario, at least one")
    checked: set[int] = set()
    for s in scenarios:
        if id(s) not in checked:  # a sweep chunk shares each scenario between controllers
            check_scenario(s)
            checked.add(id(s))
    nv = len(scenarios)
    duration = _shared(scenarios, "duration")
    rate = _shared(scenarios, "control_rate_hz")
    _shared(scenarios, "physics_rate_hz")
    windows = {c.metrics.ss_window or (duration / 3.0, duration) for c in scenarios}
    if len(windows) != 1:
        raise ValueError("every vessel of a batch needs the same metrics.ss_window")
    w0, w1 = windows.pop()
    lo, hi = _limits(scenarios)
    # behind the estimator an NN runs with its widened layer, as in the scalar runner
    controllers = [
        behind_estimator(c, s.estimator) if s.estimating else c
        for s, c in zip(scenarios, controllers, strict=True)
    ]
    kind: Any = BatchPlant
    hulls = [build_hull(s.plant) for s in scenarios]
    if any(h is not None for h in hulls) or any(s.thruster_lag > 0.0 for s in scenarios):
        kind = functools.partial(  # the out-of-class hull / thruster lag (asvpilot_sim.osv)
            HullBatchPlant, hulls=hulls, thruster_lag=[s.thruster_lag for s in scenarios]
        )
    plant: BatchPlant = kind(
        [build_params(s.plant) for s in scenarios],
        disturbances=[s.disturbance for s in scenarios],
        currents=[s.current for s in scenarios],
        tau_min=lo,
        tau_max=hi,
        physics_rate_hz=scenarios[0].physics_rate_hz,
        stiffness_guard=scenarios[0].stiffness_guard,
        max_substeps=[s.sanity.max_substeps for s in scenarios],
        max_speed=[s.sanity.max_speed for s in scenarios],
        max_yaw_rate=[s.sanity.max_yaw_rate for s in scenarios],
        eta0=np.array([s.initial.eta for s in scenarios], dtype=float),
        nu0=np.array([s.initial.nu for s in scenarios], dtype=float),
    )
    ctl = _Controllers(controllers, lo, hi, _hull_limits(scenarios))
    refs = _References(scenarios)
    dt = 1.0 / rate
    sensing = _Sensing(scenarios, dt)
    steps = round(duration * rate)
    # window membership by step index, exactly as summary_metrics selects rows by t
    in_win = window_mask(np.arange(steps + 1) * dt, (w0, w1))
    ids = np.arange(nv)  # batch position -> vessel index
    acc = TrackingMetrics(nv, dt)
    diverged = np.zeros(nv, dtype=bool)
    diverged_at = np.full(nv, math.nan)
    reasons = [""] * nv
    substeps = np.zeros(nv, dtype=np.int64)
    control_steps = np.zeros(nv, dtype=np.int64)
    final = np.full((nv, 6), math.nan)
    traced = [i for i in trace if 0 <= i < nv]
    traces = {i: np.full((steps + 1, len(COLUMNS)), math.nan) for i in traced}
    every = max(1, steps // 100)
    t_wall = time.perf_counter()
    with np.errstate(all="ignore"):  # a vessel about to be frozen may overflow
        for k in range(steps + 1):
            t = k * dt
            p = plant
            ref = refs.at(t)
            sx, sy, spsi, su, sv, sr = sensing.see(p.x, p.y, p.psi, p.u, p.v, p.r, dt)
            rep = ctl.step(sx, sy, spsi, su, sv, sr, ref, dt)
            tau = rep.tau
            sensing.applied(tau)
            ex = p.x - ref.x_d
            ey = p.y - ref.y_d
            ep = wrap_pi(p.psi - ref.psi_d)
            en = error_norm(ex, ey, ep)
            every_vessel = ids.shape[0] == nv  # a slice: no gather / scatter
            acc.add(slice(None) if every_vessel else ids, np.array([t]), en[None],
                    np.stack(tau)[None], in_win[k : k + 1],
                    last=k == steps)  # fmt: skip
            control_steps[ids] += 1
            if traced:
                _record(traces, ids, k, t, p, ref, rep, ex, ey, ep)
            if k == steps:
                break
            div = plant.advance(tau, dt)
            if div is not None:
                gone = ids[div.index]
                diverged[gone] = True
                diverged_at[gone] = div.t
                for g, why in zip(gone, div.reason, strict=True):
                    reasons[g] = why
                substeps[gone] = plant.total_substeps[div.index]
                final[gone] = np.stack(
                    [plant.x, plant.y, plant.psi, plant.u, plant.v, plant.r], axis=1
                )[div.index]
                keep = np.setdiff1d(np.arange(ids.shape[0]), div.index)
                ids = ids[keep]
                plant.keep(keep)
                ctl.keep(keep)
                refs.keep(keep)
                sensing.keep(keep)
                if ids.shape[0] == 0:
                    break
            if progress is not None and k % every == 0:
                progress(t)
    if ids.shape[0]:
        substeps[ids] = plant.total_substeps
        final[ids] = np.stack([plant.x, plant.y, plant.psi, plant.u, plant.v, plant.r], axis=1)
    ok = ~diverged
    nan = np.full(nv, math.nan)
    figs = acc.result()
    metrics = {k: np.where(ok, figs[k], nan) for k in METRIC_NAMES[:4]}
    for fig in ("max_abs_tau", "tau_tv", "tau_rms"):
        for a, axis in enumerate("uvr"):
            metrics[f"{fig}_{axis}"] = np.where(ok, figs[fig][a], nan)
    return BatchResult(
        diverged,
        diverged_at,
        reasons,
        metrics,
        substeps,
        control_steps,
        final,
        time.perf_counter() - t_wall,
        traces,
    )


def _record(
    traces: dict[int, Arr],
    ids: Arr,
    k: int,
    t: float,
    p: BatchPlant,
    ref: RefArrays,
    rep: Any,
    ex: Arr,
    ey: Arr,
    ep: Arr,
) -> None:
    """Row k of each traced vessel still running, in :data:`COLUMNS` order."""
    for vid, tr in traces.items():
        hit = np.flatnonzero(ids == vid)
        if hit.shape[0] == 0:
            continue
        i = int(hit[0])

        def g(a: Any, i: int = i) -> float:
            return float(a[i]) if isinstance(a, np.ndarray) else float(a)

        tr[k] = (
            t,
            p.x[i],
            p.y[i],
            p.psi[i],
            p.u[i],
            p.v[i],
            p.r[i],
            g(ref.x_d),
            g(ref.y_d),
            g(ref.psi_d),
            ex[i],
            ey[i],
            ep[i],
            g(rep.tau_cmd[0]),
            g(rep.tau_cmd[1]),
            g(rep.tau_cmd[2]),
            g(rep.tau[0]),
            g(rep.tau[1]),
            g(rep.tau[2]),
            g(rep.w_norm),
        )
