"""From a sweep file to runs: the spec a task carries, and each run built from it alone.

:func:`plan_sweep` (on the client) loads the files once and checks the first sample; it
costs the same for 10 or 10**6 samples. A task gets the :class:`SweepSpec` and a range of
run indices; :func:`build_runs` draws and builds those runs where the task runs. Run ``i``
is sample ``i // G``, grid point ``i % G`` (G grid points); sample ``s`` draws from
``default_rng(SeedSequence([seed, s]))``, one value per random parameter in file order, so
any range of runs is the same wherever and in whatever order it is built.

A run's scenario is the base file with the run's values written in
(:func:`asvpilot.config.load_with_overrides`: as if the file said so, loaded strictly);
its controllers are the sweep's (or the base's) entries with their ``controllers.NAME.*``
values written in the same way.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import asvpilot
from asvpilot.config import (
    ConfigError,
    load_dataclass,
    load_with_overrides,
    load_yaml_file,
    patched_raw,
    split_key,
)
from asvpilot.control.factory import ControllerConfig
from asvpilot_sim.batch import UnsupportedOptionError, check_controller, check_scenario
from asvpilot_sim.scenario import ScenarioConfig
from asvpilot_sim.sweep.spec import DERIVED, MAX_SAMPLES, Distribution, SweepConfig, load_sweep

__all__ = ["Run", "SweepSpec", "build_runs", "code_version", "plan_sweep", "run_values"]


@dataclass(frozen=True)
class Run:
    """Run ``index``: sample ``sample``, grid point ``grid``, the values written in."""

    index: int
    sample: int
    grid: int
    values: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """Everything a task needs to build its runs (small, picklable, the same for every
    task): the sweep, the base scenario raw and loaded, the controllers raw and loaded."""

    path: Path
    config: SweepConfig
    base_path: Path
    base_raw: dict[str, Any]
    base: ScenarioConfig
    controllers_raw: tuple[dict[str, Any], ...]
    controllers: tuple[ControllerConfig, ...]
    samples: int
    fingerprint: str
    base_overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def grid(self) -> tuple[Distribution, ...]:
        return tuple(d for d in self.config.parameters if d.kind == "grid")

    @property
    def grid_points(self) -> int:
        return math.prod(len(d.values) for d in self.grid)

    @property
    def n_runs(self) -> int:
        """Runs per controller: samples x grid points."""
        return self.samples * self.grid_points

    @property
    def scenario_raw(self) -> dict[str, Any]:
        """The base with one controller entry: a run's scenario is loaded from it (its
        controllers are built apart), which keeps the per-run load small."""
        return {**self.base_raw, "controllers": [self.controllers_raw[0]]}


def code_version() -> str:
    """asvpilot's version and a digest of its source (asvpilot and asvpilot_sim): a
    resumed sweep must not mix results of two codes."""
    import asvpilot_sim

    h = hashlib.sha256()
    for pkg in (asvpilot, asvpilot_sim):
        root = Path(str(pkg.__file__)).parent
        for p in sorted(root.rglob("*.py")):
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return f"{asvpilot.__version__}+{h.hexdigest()[:12]}"


def _fingerprint(*parts: Any) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def run_values(spec: SweepSpec, index: int) -> Run:
    """The values of run ``index`` (drawn from its sample's own seed)."""
    g_pts = spec.grid_points
    s, g = divmod(index, g_pts)
    rng = np.random.default_rng(np.random.SeedSequence([spec.config.seed, s]))
    vals = {d.key: d.draw(rng) for d in spec.config.parameters if d.kind != "grid"}
    rem = g
    for d in reversed(spec.grid):  # itertools.product order: the last key varies fastest
        rem, j = divmod(rem, len(d.values))
        vals[d.key] = d.values[j]
    return Run(index, s, g, {d.key: vals[d.key] for d in spec.config.parameters})


def scenario_overrides(spec: SweepSpec, values: dict[str, Any]) -> dict[str, Any]:
    """The dotted scenario keys a run sets (derived parameters expanded)."""
    base = spec.base
    out: dict[str, Any] = dict(spec.base_overrides)
    speed, direction = values.get("current.speed"), values.get("current.direction")
    if speed is not None or direction is not None:
        vn, ve = base.current.velocity_ned if base.current else (0.0, 0.0)
        sp = math.hypot(vn, ve) if speed is None else float(speed)
        di = math.atan2(ve, vn) if direction is None else float(direction)
        out["current.velocity_ned"] = [sp * math.cos(di), sp * math.sin(di)]
    dist, bear = values.get("initial.distance"), values.get("initial.bearing")
    if dist is not None or bear is not None:
        dd, bb = float(dist or 0.0), float(bear or 0.0)
        out["initial.eta[0]"] = base.initial.eta[0] + dd * math.cos(bb)
        out["initial.eta[1]"] = base.initial.eta[1] + dd * math.sin(bb)
    k = values.get("disturbance.scale")
    seeded = False
    for i, cfg in enumerate(base.disturbance):
        if k is not None:
            for fld in ("scale", "bound", "tau_d"):
                if hasattr(cfg, fld):
                    out[f"disturbance[{i}].{fld}"] = [float(k) * x for x in getattr(cfg, fld)]
        if "disturbance.seed" in values and hasattr(cfg, "seed"):
            out[f"disturbance[{i}].seed"] = values["disturbance.seed"]
            seeded = True
    if "disturbance.seed" in values and not seeded:
        raise ConfigError(
            str(spec.path),
            "parameters.disturbance.seed",
            "a base scenario with a random disturbance (it has none)",
        )
    for key, val in values.items():
        if key not in DERIVED and not key.startswith("controllers."):
            out[key] = val
    return out


def controller_overrides(name: str, values: dict[str, Any]) -> dict[str, Any]:
    prefix = f"controllers.{name}."
    return {k[len(prefix) :]: v for k, v in values.items() if k.startswith(prefix)}


def build_run(spec: SweepSpec, run: Run) -> tuple[ScenarioConfig, tuple[ControllerConfig, ...]]:
    """Run ``run``'s scenario and its controllers, loaded strictly (ConfigError naming the
    run and its values for a value the loader refuses)."""
    src = f"{spec.path} (run {run.index}, values {run.values})"
    scen = load_with_overrides(
        ScenarioConfig, spec.scenario_raw, scenario_overrides(spec, run.values), source=src
    )
    ctls = []
    for raw, ctl in zip(spec.controllers_raw, spec.controllers, strict=True):
        ov = controller_overrides(ctl.name, run.values)
        ctls.append(
            load_with_overrides(
                type(ctl), raw, ov, source=src, key=f"controllers.{ctl.name}", loaded=ctl
            )
            if ov
            else ctl
        )
    return scen, tuple(ctls)


def build_runs(
    spec: SweepSpec, a: int, b: int
) -> list[tuple[Run, ScenarioConfig | None, tuple[ControllerConfig, ...] | None, str]]:
    """Runs ``a`` to ``b - 1``: (run, scenario, controllers, "") or, for a sample the loader
    refuses, (run, None, None, the error)."""
    out: list[Any] = []
    for i in range(a, b):
        run = run_values(spec, i)
        try:
            scen, ctls = build_run(spec, run)
        except ConfigError as exc:
            out.append((run, None, None, str(exc)))
            continue
        out.append((run, scen, ctls, ""))
    return out


def scenario_document(spec: SweepSpec, index: int) -> dict[str, Any]:
    """Run ``index`` as a scenario file's mapping (every controller of the sweep), for
    ``asvpilot-sim run``."""
    run = run_values(spec, index)
    build_run(spec, run)  # refuse a run that cannot be loaded
    src = str(spec.path)
    doc = patched_raw(
        spec.base_raw, scenario_overrides(spec, run.values), source=src, loaded=spec.base
    )
    doc["controllers"] = [
        patched_raw(raw, controller_overrides(ctl.name, run.values), source=src, loaded=ctl)
        for raw, ctl in zip(spec.controllers_raw, spec.controllers, strict=True)
    ]
    assert isinstance(doc, dict)
    doc["name"] = f"{spec.config.name}-run-{index}"
    doc["description"] = f"run {index} of sweep {spec.path.name}: values {run.values}"
    return doc


def plan_sweep(
    path: str | Path,
    *,
    n: int | None = None,
    base_overrides: dict[str, Any] | None = None,
) -> SweepSpec:
    """Load a sweep file and its base scenario, check the parameters' keys and the first
    run (values and options the batch implements); nothing per sample.

    ``base_overrides``: scenario keys set for every run (e.g. ``{"duration": 5.0}``).

    Raises
    ------
    ConfigError
        For a bad sweep file, base scenario, sample count, a key that does not exist, a value
        the first run's loader refuses, or an option the batch simulator does not implement.
    """
    path = Path(path)
    cfg, sweep_raw = load_sweep(str(path))
    src = str(path)
    base_path = (path.parent / cfg.base).resolve()
    raw = load_yaml_file(base_path)
    if not isinstance(raw, dict):
        raise ConfigError(str(base_path), "", "a mapping (a scenario file)", raw)
    base = load_dataclass(ScenarioConfig, raw, source=str(base_path))
    if cfg.controllers is not None:
        controllers, ctl_raw = cfg.controllers, tuple(sweep_raw["controllers"])
    else:
        controllers, ctl_raw = base.controllers, tuple(raw["controllers"])
    names = [c.name for c in controllers]
    if len(set(names)) != len(names):
        raise ConfigError(src, "controllers", f"unique controller names, got {names}")
    for d in cfg.parameters:
        tokens = split_key(d.key) if d.key not in DERIVED else [d.key]
        if tokens[0] == "controllers" and tokens[1] not in names:
            raise ConfigError(src, f"parameters.{d.key}", f"a controller name, one of {names}")
    samples = cfg.samples if n is None else n
    if not 1 <= samples <= MAX_SAMPLES:
        raise ConfigError("command line", "--n", f"an integer >= 1 and <= {MAX_SAMPLES}", samples)
    fp = _fingerprint(
        path.read_text(encoding="utf-8"),
        base_path.read_text(encoding="utf-8"),
        samples,
        base_overrides or {},
    )
    spec = SweepSpec(
        path,
        cfg,
        base_path,
        raw,
        base,
        ctl_raw,
        tuple(controllers),
        samples,
        fp,
        dict(base_overrides or {}),
    )
    _check_first_run(spec)
    return spec


def _check_first_run(spec: SweepSpec) -> None:
    """Sample 0 built on the client: a key that does not exist, a value of the wrong type
    or an option the batch does not implement stops the sweep before any task."""
    src = str(spec.path)
    run = run_values(spec, 0)
    for key in run.values:  # the key names, whatever the value: errors name the parameter
        try:
            if key.startswith("controllers."):
                name = split_key(key)[1]
                i = [c.name for c in spec.controllers].index(name)
                patched_raw(
                    spec.controllers_raw[i],
                    controller_overrides(name, {key: run.values[key]}),
                    source=src,
                    loaded=spec.controllers[i],
                )
            elif key not in DERIVED:
                patched_raw(spec.base_raw, {key: run.values[key]}, source=src, loaded=spec.base)
        except ConfigError as exc:
            raise ConfigError(src, f"parameters.{key}", exc.expected) from None
    scen, ctls = build_run(spec, run)
    try:
        check_scenario(scen)
        for c in ctls:
            check_controller(c)
    except UnsupportedOptionError as exc:
        raise ConfigError(src, "", f"options the batch simulator implements: {exc}") from None
