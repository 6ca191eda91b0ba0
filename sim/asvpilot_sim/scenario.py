"""Scenario files and the offline runner: plant + trajectory + controllers -> CSV + metrics.

A scenario YAML names the plant, disturbances, current, actuator limits, initial state,
trajectory, timing and a list of controllers (see ``docs/config.md`` for every key). The
runner drives each controller with the same plant from the same initial state and records a
:class:`RunLog` with named columns; :func:`metrics` computes the figures of the paper's
comparison (error norm (41)).
"""

from __future__ import annotations

import csv
import functools
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.allocation import Allocation, ThrusterAllocation
from asvpilot.config import Ctx, load_dataclass, load_yaml_file, param
from asvpilot.control.base import Saturation
from asvpilot.control.factory import ControllerConfig, build_controller
from asvpilot.control.underactuated_factory import controller_axes
from asvpilot.estimation import (
    EstimatingController,
    EstimatorConfig,
    behind_estimator,
    build_estimator,
    sensor_latency,
)
from asvpilot.hulls import FULL, UNDERACTUATED, HullAllocation, check_axes, parse_axes
from asvpilot.model import ModelConfig, build_hull, build_params
from asvpilot.refmodel import ReferenceConfig, build_reference
from asvpilot.runlog import COLUMNS, ESTIMATE_COLUMNS, MEASURED_COLUMNS, run_row, summary_metrics
from asvpilot.trajectory import Trajectory, TrajectoryConfig, build_trajectory
from asvpilot_sim.actuators import ActuatorsConfig, build_actuators, controller_limits
from asvpilot_sim.disturbance import (
    CurrentConfig,
    DisturbanceConfig,
    OceanCurrent,
    build_disturbance,
)
from asvpilot_sim.osv import HullPlant
from asvpilot_sim.plant import Cybership2, DivergenceError
from asvpilot_sim.sensors import SensorModel, SensorsConfig, is_imperfect, noise_levels
from asvpilot_sim.sitl.config import SitlConfig

Vec3 = tuple[float, float, float]

__all__ = [
    "COLUMNS",
    "ActuatorLimitsConfig",
    "RunLog",
    "ScenarioConfig",
    "build_plant",
    "load_scenario",
    "metrics",
    "run_controller",
    "run_controllers",
    "run_table",
    "write_outputs",
]


def _limits(value: Any, ctx: Ctx) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        ctx.fail("a list of 3 numbers (null entries mean no limit)", value)
    out = []
    for i, x in enumerate(value):
        if x is None:
            out.append(math.nan)
        elif isinstance(x, bool) or not isinstance(x, int | float) or math.isnan(x):
            ctx.child(i).fail("a number or null", x)
        else:
            out.append(float(x))
    return (out[0], out[1], out[2])


@dataclass(frozen=True, kw_only=True)
class ActuatorLimitsConfig:
    """Per-axis force limits, asymmetric allowed. ``tau_min`` defaults to ``-tau_max``."""

    tau_max: tuple[float, float, float] = param(
        parse=_limits,
        type_doc="list of 3 numbers or nulls",
        doc="upper limits (null: none)",
        unit="N, N, N m",
    )
    tau_min: tuple[float, float, float] | None = param(
        None,
        parse=_limits,
        type_doc="list of 3 numbers or nulls, or null",
        doc="lower limits (default -tau_max)",
        unit="N, N, N m",
    )

    def saturation(self) -> Saturation:
        hi = tuple(math.inf if math.isnan(x) else x for x in self.tau_max)
        if self.tau_min is None:
            lo = tuple(-x for x in hi)
        else:
            lo = tuple(-math.inf if math.isnan(x) else x for x in self.tau_min)
        return Saturation(tau_min=(lo[0], lo[1], lo[2]), tau_max=(hi[0], hi[1], hi[2]))

    def __post_init__(self) -> None:
        self.saturation()  # raises ValueError when a lower limit is not below the upper one


@dataclass(frozen=True, kw_only=True)
class InitialConfig:
    """Initial state of the vessel."""

    eta: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), doc="pose (north, east, yaw)", unit="m, m, rad"
    )
    nu: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), doc="body velocity (u, v, r)", unit="m/s, m/s, rad/s"
    )


@dataclass(frozen=True, kw_only=True)
class SanityConfig:
    """Bounds beyond which a run is declared diverged."""

    max_speed: float = param(100.0, gt=0.0, doc="largest plausible speed", unit="m/s")
    max_yaw_rate: float = param(50.0, gt=0.0, doc="largest plausible yaw rate", unit="rad/s")
    max_substeps: int = param(20000, ge=1, doc="RK4 sub-steps allowed in one control period")


@dataclass(frozen=True, kw_only=True)
class MetricsConfig:
    """How the summary figures are computed."""

    ss_window: tuple[float, float] | None = param(
        None, doc="steady-state window [t0, t1]; null = the last two thirds of the run", unit="s"
    )


@dataclass(frozen=True, kw_only=True)
class ScenarioConfig:
    """A complete offline (or SITL) scenario."""

    name: str = param(doc="scenario name")
    description: str = param("", doc="free text")
    duration: float = param(doc="simulated time", unit="s", gt=0.0)
    control_rate_hz: float = param(100.0, gt=0.0, le=10000.0, doc="controller rate", unit="Hz")
    physics_rate_hz: float = param(
        1000.0, gt=0.0, le=1e6, doc="nominal RK4 sub-step rate", unit="Hz"
    )
    stiffness_guard: bool = param(True, doc="raise the sub-step count where the plant is stiff")
    plant: ModelConfig = param(default_factory=ModelConfig, doc="true plant model")
    disturbance: tuple[DisturbanceConfig, ...] = param((), doc="force disturbances, summed")
    current: CurrentConfig | None = param(None, doc="ocean current (earth frame)")
    actuator_limits: ActuatorLimitsConfig | None = param(
        None, doc="actuator limits for plant and controllers; null = unlimited (paper)"
    )
    thruster_lag: float = param(
        0.0,
        ge=0.0,
        le=10.0,
        unit="s",
        doc="time constant of a first-order lag between the clipped force and the hull, per "
        "axis (unmodelled by every controller; actuators ideal only); 0 = none",
    )
    actuators: ActuatorsConfig = param(
        default_factory=ActuatorsConfig,
        doc="thruster-level actuator model (docs/actuators.md); ideal = the box above",
    )
    axes: tuple[str, ...] | None = param(
        None,
        parse=parse_axes,
        type_doc="list of surge, sway, yaw, or null",
        doc="the axes the vessel's actuators have; null: from actuators (twin, rudder: surge, "
        "yaw; otherwise surge, sway, yaw); every controller must need exactly these",
    )
    initial: InitialConfig = param(default_factory=InitialConfig, doc="initial state")
    trajectory: TrajectoryConfig = param(doc="reference trajectory")
    controllers: tuple[ControllerConfig, ...] = param(doc="controllers to run, one run each")
    reference: ReferenceConfig = param(
        default_factory=ReferenceConfig,
        doc="the reference the controllers track: the trajectory, or a feasible one",
    )
    sensors: SensorsConfig | None = param(
        None, doc="sensor model between plant and controllers (null: the true state)"
    )
    estimator: EstimatorConfig = param(
        default_factory=EstimatorConfig, doc="state estimator in front of every controller"
    )
    sanity: SanityConfig = param(default_factory=SanityConfig, doc="divergence detection")
    metrics: MetricsConfig = param(default_factory=MetricsConfig, doc="summary figures")
    sitl: SitlConfig = param(
        default_factory=SitlConfig, doc="MAVLink vehicle behaviour (asvpilot-sim sitl only)"
    )

    def __post_init__(self) -> None:
        if not self.controllers:
            raise ValueError("controllers: at least one controller is needed")
        names = [c.name for c in self.controllers]
        if len(set(names)) != len(names):
            raise ValueError(f"controllers: names must be unique, got {names}")
        for i, c in enumerate(self.controllers):
            label = f"controllers[{i}] '{c.name}' (type {c.type})"
            check_axes(self.vessel_axes, controller_axes(c), label)
        if self.physics_rate_hz < self.control_rate_hz:
            raise ValueError("physics_rate_hz must be >= control_rate_hz")
        build_hull(self.plant)  # an out-of-class hull refuses overrides
        if self.thruster_lag > 0.0 and self.actuators.type != "ideal":
            raise ValueError("thruster_lag needs actuators type ideal (the box)")
        w = self.metrics.ss_window
        if w is not None and not (0.0 <= w[0] < w[1] <= self.duration):
            raise ValueError(f"metrics.ss_window must satisfy 0 <= t0 < t1 <= duration, got {w}")

    @property
    def vessel_axes(self) -> tuple[str, ...]:
        """The vessel's axes: ``axes``, or what its actuators give."""
        if self.axes is not None:
            return self.axes
        return UNDERACTUATED if self.actuators.type in ("twin", "rudder") else FULL

    @property
    def saturation(self) -> Saturation:
        return self.actuator_limits.saturation() if self.actuator_limits else Saturation()

    @property
    def estimating(self) -> bool:
        """Whether the controllers run behind the estimator (``estimator.type``, ``auto``:
        when the sensors are imperfect)."""
        kind = self.estimator.type
        return kind == "kalman" or (
            kind == "auto" and is_imperfect(self.sensors, self.control_rate_hz)
        )


def load_scenario(path: str | Path) -> ScenarioConfig:
    """Load and validate a scenario YAML file.

    Raises
    ------
    ConfigError
        Naming the file, the key and what was expected.
    """
    data = load_yaml_file(path)
    return load_dataclass(ScenarioConfig, data, source=str(path))


def build_plant(cfg: ScenarioConfig, *, actuator_input: str = "tau") -> Cybership2:
    """The plant a scenario describes, reset to its initial state.

    ``actuator_input``: what :meth:`Cybership2.advance` is given when the scenario has
    thruster-level actuators: ``"tau"`` (offline) or ``"channels"`` (the SITL's setpoints).
    """
    hull = build_hull(cfg.plant)
    kind: Any = Cybership2
    if hull is not None or cfg.thruster_lag > 0.0:  # asvpilot_sim.osv
        kind = functools.partial(HullPlant, hull=hull, thruster_lag=cfg.thruster_lag)
    plant: Cybership2 = kind(
        build_params(cfg.plant),
        disturbance=build_disturbance(cfg.disturbance),
        current=OceanCurrent(cfg.current) if cfg.current else None,
        saturation=cfg.saturation,
        physics_rate_hz=cfg.physics_rate_hz,
        stiffness_guard=cfg.stiffness_guard,
        max_substeps=cfg.sanity.max_substeps,
        max_speed=cfg.sanity.max_speed,
        max_yaw_rate=cfg.sanity.max_yaw_rate,
        actuators=build_actuators(cfg.actuators, input_kind=actuator_input),
    )
    plant.reset(cfg.initial.eta, cfg.initial.nu)
    return plant


@dataclass
class RunLog:
    """The time series of one run, with :data:`COLUMNS` as named columns."""

    controller: str
    data: np.ndarray
    diverged: bool = False
    diverged_at: float | None = None
    reason: str = ""
    wall_time_s: float = 0.0
    substeps: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        col: np.ndarray = self.data[:, COLUMNS.index(name)]
        return col


def run_controller(
    cfg: ScenarioConfig,
    ctl_cfg: ControllerConfig,
    *,
    progress: Callable[[float], None] | None = None,
    measure: Callable[[Vec3, Vec3], tuple[Vec3, Vec3]] | None = None,
    actuate: Callable[[Vec3], Vec3] | None = None,
) -> RunLog:
    """Run one controller of a scenario from the initial state to the end (or divergence).

    The controller is stepped at ``control_rate_hz`` with ``dt = 1/control_rate_hz``; the
    reference is evaluated at the step's time; the plant holds the (saturated) force over
    the period. A row is logged at every control step, before the force is applied.

    ``measure`` maps the true (eta, nu) to what the controller sees, ``actuate`` the
    controller's force to what reaches the plant: with the MAVLink round trip of
    :func:`asvpilot_sim.equivalence.mavlink_measure` / ``..._actuate`` this run computes what
    the service computes against the lockstep SITL.
    """
    sat = cfg.saturation
    if cfg.estimating:
        ctl_cfg = behind_estimator(ctl_cfg, cfg.estimator)
    limits = controller_limits(cfg.actuators, sat)  # as the service, with its allocation
    # with an allocation the plant takes the commands the controller's limits computed (one
    # allocation per tick, as the service sends them), else tau
    plant = build_plant(cfg, actuator_input="tau" if limits is None else "channels")
    ctl = build_controller(ctl_cfg, limits or sat)
    dt = 1.0 / cfg.control_rate_hz
    traj = scenario_reference(cfg)
    if measure is None and cfg.sensors is not None:
        measure = SensorModel(cfg.sensors, dt).measure
    est: EstimatingController | None = None
    if cfg.estimating:
        levels = noise_levels(cfg.sensors) if cfg.sensors is not None else {}
        kalman = build_estimator(
            cfg.estimator, dt=dt, latency=sensor_latency(cfg.sensors), **levels
        )
        ctl = est = EstimatingController(ctl, kalman)
    # beside the truth: what the controller was given (measurement, estimate), when not it
    seen_rows: list[tuple[float, ...]] | None = [] if measure is not None else None
    hat_rows: list[tuple[float, ...]] | None = [] if est is not None else None
    steps = round(cfg.duration * cfg.control_rate_hz)
    rows: list[tuple[float, ...]] = []
    append = rows.append
    diverged_at: float | None = None
    reason = ""
    every = max(1, steps // 100)
    # with thruster-level actuators: what they delivered per period (docs/actuators.md)
    delivered: list[Vec3] | None = [] if plant.actuators is not None else None
    t0 = time.perf_counter()
    for k in range(steps + 1):
        t = k * dt
        eta = plant.eta
        nu = plant.nu
        ref = traj.reference(t)
        seen_eta, seen_nu = (eta, nu) if measure is None else measure(eta, nu)
        rep = ctl.step(seen_eta, seen_nu, ref, dt)
        tau = rep.tau if actuate is None else actuate(rep.tau)
        append(run_row(t, eta, nu, ref, rep.tau_cmd, tau, rep.w_norm))
        if seen_rows is not None:
            seen_rows.append((*seen_eta, *seen_nu))
        if hat_rows is not None and est is not None:
            hat_rows.append(est.estimate)
        if k == steps:
            break
        try:
            done = plant.advance(tau if limits is None else allocated(rep.actuation), dt)
        except DivergenceError as exc:
            diverged_at, reason = exc.t, exc.reason
            break
        if delivered is not None:
            delivered.append(done.tau)
        if progress is not None and k % every == 0:
            progress(t)
    wall = time.perf_counter() - t0
    data = np.array(rows, dtype=float)
    log = RunLog(
        ctl_cfg.name, data, diverged_at is not None, diverged_at, reason, wall, plant.total_substeps
    )
    if seen_rows is not None:
        log.extra["measured"] = np.array(seen_rows, dtype=float).reshape(-1, 6)
    if hat_rows is not None:
        log.extra["estimate"] = np.array(hat_rows, dtype=float).reshape(-1, 6)
    if delivered is not None:
        log.extra["tau_delivered"] = np.array(delivered, dtype=float).reshape(-1, 3)
        log.extra["actuators"] = plant.actuators
    return log


def _run_one(cfg: ScenarioConfig, ctl_cfg: ControllerConfig, ticks: Any | None) -> RunLog:
    """One controller's run in a worker process; progress goes to the ``ticks`` queue."""
    progress = None
    if ticks is not None:
        every = max(cfg.duration / 50.0, 1e-9)
        last = [-every]

        def progress(t: float) -> None:
            if t - last[0] >= every:
                last[0] = t
                ticks.put((ctl_cfg.name, t))

    return run_controller(cfg, ctl_cfg, progress=progress)


def run_controllers(
    cfg: ScenarioConfig,
    controllers: Sequence[ControllerConfig] | None = None,
    *,
    jobs: int | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> list[RunLog]:
    """:func:`run_controller` for each controller of a scenario, ``jobs`` at a time.

    Each run is independent and deterministic, so running them in worker processes gives
    the same logs as one after the other (only ``wall_time_s`` differs). ``jobs`` None:
    one process per core, at most one per controller; 1: in this process. ``progress`` is
    called with (controller name, simulated time).
    """
    import os

    ctls = list(cfg.controllers if controllers is None else controllers)
    n = min(len(ctls), jobs or os.cpu_count() or 1)
    if n <= 1:
        logs = []
        for c in ctls:
            tick = None if progress is None else (lambda t, name=c.name: progress(name, t))
            logs.append(run_controller(cfg, c, progress=tick))
        return logs
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from queue import Empty

    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(n, mp_context=ctx) as pool:
        ticks = manager.Queue() if progress is not None else None
        futures = [pool.submit(_run_one, cfg, c, ticks) for c in ctls]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            while ticks is not None and progress is not None:
                try:
                    name, t = ticks.get_nowait()
                except Empty:
                    break
                progress(name, t)
        return [f.result() for f in futures]


def scenario_reference(cfg: ScenarioConfig) -> Trajectory:
    """The reference every controller of ``cfg`` tracks (``reference:``, asvpilot.refmodel)."""
    sat = cfg.saturation
    speed = float(getattr(cfg.trajectory, "speed", 0.0) or 0.0)
    return build_reference(
        cfg.reference,
        build_trajectory(cfg.trajectory),
        tau_min=sat.tau_min,
        tau_max=sat.tau_max,
        speed=speed,
        duration=cfg.duration,
        dt=1.0 / cfg.control_rate_hz,
    )


def allocated(actuation: Any) -> Sequence[float]:
    """The actuator commands of an allocation (channels, or per-thruster commands)."""
    if isinstance(actuation, ThrusterAllocation):
        return actuation.commands
    if isinstance(actuation, Allocation):
        return actuation.u
    if isinstance(actuation, HullAllocation):
        return actuation.commands
    raise TypeError(f"not an allocation: {actuation!r}")


def metrics(log: RunLog, cfg: ScenarioConfig) -> dict[str, Any]:
    """Summary figures of one run (the keys of ``metrics.json``).

    ``rms_error_norm_ss`` and ``max_error_norm_ss`` are over the steady-state window,
    ``peak_error_norm`` and ``iae`` (integral of the norm, rectangle rule over the control
    period) over the whole run, ``max_abs_tau`` per axis of the applied force, ``tau_tv`` (total
    variation of the applied force per second) and ``tau_rms`` per axis over the steady-state
    window. A diverged run
    has null figures (never NaN) and ``diverged: true``.
    """
    w = cfg.metrics.ss_window or (cfg.duration / 3.0, cfg.duration)
    out: dict[str, Any] = {"ss_window": [float(w[0]), float(w[1])], "diverged": log.diverged}
    sat = cfg.saturation  # the plant's force limits, for the plots (null: none on that axis)
    out["tau_limits"] = {
        "min": [None if math.isinf(x) else x for x in sat.tau_min],
        "max": [None if math.isinf(x) else x for x in sat.tau_max],
    }
    if log.diverged:
        out.update(
            rms_error_norm_ss=None,
            max_error_norm_ss=None,
            peak_error_norm=None,
            iae=None,
            max_abs_tau=None,
            tau_tv=None,
            tau_rms=None,
            diverged_at=log.diverged_at,
            reason=log.reason,
        )
        return out
    out.update(summary_metrics(log.data, 1.0 / cfg.control_rate_hz, (w[0], w[1])))
    return out


def run_table(log: RunLog) -> tuple[tuple[str, ...], np.ndarray]:
    """A run's CSV columns and rows (:func:`write_outputs`)."""
    columns: tuple[str, ...] = COLUMNS
    parts = [log.data]
    for key, names in (("measured", MEASURED_COLUMNS), ("estimate", ESTIMATE_COLUMNS)):
        extra = log.extra.get(key)
        if extra is not None:
            columns = (*columns, *names)
            parts.append(extra[: len(log.data)])
    return columns, np.hstack(parts) if len(parts) > 1 else log.data


def write_outputs(out_dir: Path, logs: list[RunLog], cfg: ScenarioConfig) -> dict[str, Any]:
    """Write ``<controller>.csv`` per run and ``metrics.json``; return the metrics.

    The CSV has :data:`COLUMNS` (the truth), then, with sensors, what they reported
    (:data:`~asvpilot.runlog.MEASURED_COLUMNS`) and, behind the estimator, the estimate the
    controller was given (:data:`~asvpilot.runlog.ESTIMATE_COLUMNS`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    all_metrics: dict[str, Any] = {}
    for log in logs:
        columns, data = run_table(log)
        with open(out_dir / f"{log.controller}.csv", "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(columns)
            wr.writerows([f"{x:.12g}" for x in row] for row in data.tolist())
        all_metrics[log.controller] = metrics(log, cfg)
    (out_dir / "metrics.json").write_text(json.dumps(all_metrics, indent=2) + "\n")
    return all_metrics
