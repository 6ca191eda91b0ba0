"""Robustness sweeps: ``asvpilot-sim sweep SWEEP.yaml --out DIR``.

A sweep file names a base scenario and distributions over its numbers; every sample is a
complete scenario (the base with the sampled values written in, loaded by the same strict
loader as a scenario file), run once per controller with the batch simulator
(:mod:`asvpilot_sim.batch`). Chunks of vessels are the tasks: on a Dask cluster
(``dask.distributed``; default an embedded ``LocalCluster``) or, without Dask, one after the
other in this process, with the same results.

Outputs in DIR: ``results.parquet`` (or ``results.csv`` without pyarrow; one row per run,
inputs and metrics), ``summary.json`` (per controller: count, diverged, percentiles),
``plots/`` (CDF of the error per controller, error against each swept parameter; needs
matplotlib), and ``chunks/`` (one JSON file per finished chunk: ``--resume`` skips them, so
an interrupted sweep loses at most the chunks that were running).

See ``docs/sweep.md`` for the file format.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import importlib
import itertools
import json
import math
import os
import re
import time
import typing
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.config import ConfigError, _Ctx, load_dataclass, load_yaml_file, param
from asvpilot.control.factory import ControllerConfig
from asvpilot_sim.batch import UnsupportedOptionError, check_controller, check_scenario, run_batch
from asvpilot_sim.batch.runner import METRIC_NAMES
from asvpilot_sim.disturbance import CurrentConfig
from asvpilot_sim.scenario import ScenarioConfig

__all__ = [
    "Distribution",
    "SweepConfig",
    "SweepPlan",
    "load_sweep",
    "plan_sweep",
    "run_chunk",
    "run_sweep",
]

TIMING_COLUMNS = ("chunk_wall_s", "chunk_cpu_s")
SUMMARY_METRICS = ("rms_error_norm_ss", "max_error_norm_ss", "iae", *METRIC_NAMES[4:])
#: Scenario keys every run of a batch shares: sweeping them would split the batch.
FIXED_KEYS = (
    "name",
    "description",
    "duration",
    "control_rate_hz",
    "physics_rate_hz",
    "stiffness_guard",
    "metrics",
    "sitl",
    "controllers",
)
DERIVED = {
    "current.speed": "water speed [m/s] (with current.direction: velocity_ned)",
    "current.direction": "direction the water flows to, NED [rad]",
    "initial.distance": "start this far from the base initial position [m]",
    "initial.bearing": "... in this direction, NED [rad] (default 0)",
    "disturbance.scale": "factor on every disturbance's scale / bound / tau_d",
    "disturbance.seed": "seed of every random disturbance",
}
_KINDS = ("uniform", "normal", "choice", "grid")
_PATH = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|\[\d+\]")


@dataclass(frozen=True)
class Distribution:
    """One swept parameter: ``uniform [lo, hi]``, ``normal [mean, std]``, ``choice`` or
    ``grid`` (a list of values; grid values are crossed with every sample)."""

    key: str
    kind: str
    values: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        if self.kind == "uniform":
            return float(rng.uniform(self.values[0], self.values[1]))
        if self.kind == "normal":
            return float(rng.normal(self.values[0], self.values[1]))
        return self.values[int(rng.integers(len(self.values)))]


def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _parameters(value: Any, ctx: _Ctx) -> tuple[Distribution, ...]:
    if not isinstance(value, dict) or not value:
        ctx.fail("a mapping of scenario key to distribution ({uniform|normal|choice|grid: ...})")
    out = []
    for key, spec in value.items():
        sub = ctx.child(str(key))
        _check_key(str(key), sub)
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in _KINDS:
            sub.fail("a mapping with one of " + ", ".join(_KINDS), spec)
        kind, vals = next(iter(spec.items()))
        s2 = sub.child(kind)
        if kind in ("uniform", "normal"):
            if not isinstance(vals, list) or len(vals) != 2 or not all(map(_number, vals)):
                s2.fail(
                    "a list of 2 finite numbers"
                    + (" [lo, hi]" if kind == "uniform" else " [mean, std]"),
                    vals,
                )
            if kind == "uniform" and not vals[0] <= vals[1]:
                s2.fail("[lo, hi] with lo <= hi", vals)
            if kind == "normal" and not vals[1] >= 0:
                s2.fail("[mean, std] with std >= 0", vals)
            out.append(Distribution(str(key), kind, (float(vals[0]), float(vals[1]))))
        else:
            if not isinstance(vals, list) or not vals:
                s2.fail("a non-empty list of values", vals)
            for i, v in enumerate(vals):
                if not (_number(v) or isinstance(v, str | bool)):
                    s2.child(i).fail("a finite number, string or true/false", v)
            out.append(Distribution(str(key), kind, tuple(vals)))
    return tuple(out)


def _check_key(key: str, ctx: _Ctx) -> None:
    if key in DERIVED:
        return
    tokens = _PATH.findall(key)
    if "".join(t if t.startswith("[") else "." + t for t in tokens).lstrip(".") != key:
        ctx.fail(
            "a scenario key path like plant.mass_scale, initial.eta[2] or controllers.NAME.K_c[0]"
        )
    head = tokens[0]
    if head == "controllers":
        if len(tokens) < 3 or tokens[1].startswith("["):
            ctx.fail("controllers.NAME.FIELD (a controller is picked by its name)")
        if tokens[2] in ("type", "name"):
            ctx.fail("a controller number (type and name cannot be swept)")
        return
    if head in FIXED_KEYS:
        ctx.fail(f"a key that may vary between runs ({head} is shared by every run of a batch)")
    if tokens[-1] == "type":
        ctx.fail("a number (a 'type' changes the structure of a run and cannot be swept)")


@dataclass(frozen=True, kw_only=True)
class SweepConfig:
    """A robustness sweep over a base scenario."""

    name: str = param(doc="sweep name")
    description: str = param("", doc="free text")
    base: str = param(doc="base scenario file, relative to the sweep file")
    samples: int = param(100, ge=1, le=1_000_000, doc="random samples (--n overrides)")
    seed: int = param(0, ge=0, doc="seed: same seed, same samples")
    chunk_size: int = param(
        0, ge=0, le=100_000, doc="runs per task, each with every controller; 0 = one per core"
    )
    controllers: tuple[ControllerConfig, ...] | None = param(
        None, doc="controllers to compare (default: the base scenario's)"
    )
    parameters: tuple[Distribution, ...] = param(
        parse=_parameters,
        type_doc="mapping of scenario key to {uniform, normal, choice or grid: values}",
        doc="distributions over the base scenario's numbers",
    )


@dataclass(frozen=True)
class Run:
    """One run: sample ``sample`` (grid point ``grid``) of the sweep."""

    index: int
    sample: int
    grid: int
    values: dict[str, Any]


@dataclass(frozen=True)
class SweepPlan:
    """Everything a sweep runs: scenarios per run, controllers, chunks, a fingerprint."""

    path: Path
    config: SweepConfig
    base: ScenarioConfig
    controllers: tuple[ControllerConfig, ...]
    runs: tuple[Run, ...]
    scenarios: tuple[ScenarioConfig, ...]
    chunk_size: int
    fingerprint: str

    def chunks(self) -> list[tuple[str, int, int]]:
        """(chunk id, first run, end run) for every task; a task runs every controller."""
        n = len(self.runs)
        return [
            (f"runs-{a:07d}-{min(n, a + self.chunk_size):07d}", a, min(n, a + self.chunk_size))
            for a in range(0, n, self.chunk_size)
        ]


def load_sweep(path: str | Path) -> SweepConfig:
    """Load and validate a sweep file (errors name the file and the key)."""
    data = load_yaml_file(path)
    return load_dataclass(SweepConfig, data, source=str(path))


def _plain(obj: Any) -> Any:
    """A config value as the YAML the loader reads (to fill keys a file leaves at default)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        if type(obj).__name__ == "DampingTerm":
            return [obj.c0, obj.c_u, obj.c_uu, obj.c_v, obj.c_r]  # type: ignore[attr-defined]
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    if isinstance(obj, tuple | list):
        return [_plain(x) for x in obj]
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, float) and math.isnan(obj):
        return None
    return obj


def _resolve(raw: Any, loaded: Any, tokens: Sequence[str], value: Any, key: str, src: str) -> None:
    """Write ``value`` at ``tokens`` into the raw mapping, filling defaults from ``loaded``."""
    node, obj = raw, loaded
    for depth, tok in enumerate(tokens):
        last = depth == len(tokens) - 1
        if tok.startswith("["):
            i = int(tok[1:-1])
            if not isinstance(node, list) or i >= len(node):
                raise ConfigError(src, f"parameters.{key}", f"an existing list index ({tok})")
            if last:
                node[i] = value
                return
            obj = obj[i] if isinstance(obj, tuple | list) else None
            node = node[i]
            continue
        if not isinstance(node, dict):
            raise ConfigError(src, f"parameters.{key}", f"a key of a mapping ({tok})")
        if (
            obj is not None
            and dataclasses.is_dataclass(obj)
            and tok not in {f.name for f in dataclasses.fields(obj)}
        ):
            raise ConfigError(src, f"parameters.{key}", f"a known scenario key ({tok} is unknown)")
        if last:
            node[tok] = value
            return
        child_obj = getattr(obj, tok, None) if obj is not None else None
        if tok not in node or node[tok] is None:
            node[tok] = _plain(child_obj) if child_obj is not None else {}
        node, obj = node[tok], child_obj


def _apply(
    raw: dict[str, Any], base: ScenarioConfig, values: dict[str, Any], src: str
) -> dict[str, Any]:
    d = copy.deepcopy(raw)
    speed, direction = values.get("current.speed"), values.get("current.direction")
    if speed is not None or direction is not None:
        cur = dict(d.get("current") or {})
        vn, ve = base.current.velocity_ned if base.current else (0.0, 0.0)
        sp = math.hypot(vn, ve) if speed is None else float(speed)
        di = math.atan2(ve, vn) if direction is None else float(direction)
        cur["velocity_ned"] = [sp * math.cos(di), sp * math.sin(di)]
        d["current"] = cur
    dist, bear = values.get("initial.distance"), values.get("initial.bearing")
    if dist is not None or bear is not None:
        ini = dict(d.get("initial") or {})
        eta = list(ini.get("eta", list(base.initial.eta)))
        dd, bb = float(dist or 0.0), float(bear or 0.0)
        eta[0] = eta[0] + dd * math.cos(bb)
        eta[1] = eta[1] + dd * math.sin(bb)
        ini["eta"] = eta
        d["initial"] = ini
    if "disturbance.scale" in values or "disturbance.seed" in values:
        items = [dict(x) for x in d.get("disturbance") or []]
        k = values.get("disturbance.scale")
        seeded = False
        for item, cfg in zip(items, base.disturbance, strict=True):
            if k is not None:
                for fld in ("scale", "bound", "tau_d"):
                    if hasattr(cfg, fld):
                        item[fld] = [float(k) * x for x in getattr(cfg, fld)]
            if "disturbance.seed" in values and hasattr(cfg, "seed"):
                item["seed"] = values["disturbance.seed"]
                seeded = True
        if "disturbance.seed" in values and not seeded:
            raise ConfigError(
                src,
                "parameters.disturbance.seed",
                "a base scenario with a random disturbance (it has none)",
            )
        d["disturbance"] = items
    for key, val in values.items():
        if key in DERIVED:
            continue
        tokens = _PATH.findall(key)
        if tokens[0] == "controllers":
            continue
        _resolve(d, base, tokens, val, key, src)
    return d


def _apply_controller(
    ctl: ControllerConfig, values: dict[str, Any], src: str, run: int
) -> ControllerConfig:
    mine = {k: v for k, v in values.items() if k.startswith(f"controllers.{ctl.name}.")}
    if not mine:
        return ctl
    raw = _plain(ctl)
    for key, val in mine.items():
        _resolve(raw, ctl, _PATH.findall(key)[2:], val, key, src)
    cls = type(ctl)
    return load_dataclass(cls, raw, source=f"{src} (run {run})", key=f"controllers.{ctl.name}")


def _touched_sections(params: Sequence[Distribution]) -> tuple[str, ...]:
    out: list[str] = []
    for d in params:
        head = d.key.split(".")[0].split("[")[0]
        if head != "controllers" and head not in out:
            out.append(head)
    return tuple(out)


def _materialise(
    base: ScenarioConfig, raw: dict[str, Any], sections: Sequence[str], src: str
) -> ScenarioConfig:
    """The base scenario with the sections a sweep touches re-loaded strictly from ``raw``.

    Only those sections go through the loader (the rest is the already loaded base), then
    ``dataclasses.replace`` runs the scenario's cross-field checks.
    """
    hints = typing.get_type_hints(ScenarioConfig)
    changes: dict[str, Any] = {}
    for sec in sections:
        value = raw.get(sec)
        cur = getattr(base, sec)
        if sec == "disturbance":
            if not isinstance(value, list) or len(value) != len(cur):
                raise ConfigError(src, sec, f"a list of {len(cur)} disturbances", value)
            changes[sec] = tuple(
                load_dataclass(type(c), v, source=src, key=f"{sec}[{i}]")
                for i, (c, v) in enumerate(zip(cur, value, strict=True))
            )
        elif dataclasses.is_dataclass(cur):
            changes[sec] = load_dataclass(type(cur), value, source=src, key=sec)
        elif sec == "current":
            changes[sec] = load_dataclass(CurrentConfig, value, source=src, key=sec)
        else:
            wrapped = load_dataclass(_single(sec, hints[sec]), {sec: value}, source=src)
            changes[sec] = getattr(wrapped, sec)
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as exc:
        raise ConfigError(src, "", str(exc)) from None


def _single(name: str, tp: Any) -> Any:
    """A one-field config class, to load a top-level scenario value with its own metadata."""
    f = next(f for f in dataclasses.fields(ScenarioConfig) if f.name == name)
    cls = dataclasses.make_dataclass(
        f"_Sweep_{name}", [(name, tp, dataclasses.field(metadata=f.metadata))], frozen=True
    )
    return cls


def _fingerprint(*parts: Any) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def plan_sweep(
    path: str | Path, *, n: int | None = None, chunk_size: int | None = None
) -> SweepPlan:
    """Load a sweep file and materialise (and validate) every run's scenario.

    Raises
    ------
    ConfigError
        For a bad sweep file, base scenario, sampled value, or an option the batch
        simulator does not implement.
    """
    path = Path(path)
    cfg = load_sweep(path)
    src = str(path)
    base_path = (path.parent / cfg.base).resolve()
    raw = load_yaml_file(base_path)
    if not isinstance(raw, dict):
        raise ConfigError(str(base_path), "", "a mapping (a scenario file)", raw)
    base = load_dataclass(ScenarioConfig, raw, source=str(base_path))
    controllers = cfg.controllers if cfg.controllers is not None else base.controllers
    names = [c.name for c in controllers]
    if len(set(names)) != len(names):
        raise ConfigError(src, "controllers", f"unique controller names, got {names}")
    for d in cfg.parameters:
        tokens = _PATH.findall(d.key)
        if tokens[0] == "controllers" and tokens[1] not in names:
            raise ConfigError(src, f"parameters.{d.key}", f"a controller name, one of {names}")
    samples = cfg.samples if n is None else n
    if samples < 1:
        raise ConfigError("command line", "--n", "an integer >= 1", samples)
    grid = [d for d in cfg.parameters if d.kind == "grid"]
    rand = [d for d in cfg.parameters if d.kind != "grid"]
    points = list(itertools.product(*(d.values for d in grid))) or [()]
    runs: list[Run] = []
    for s in range(samples):
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, s]))
        drawn = {d.key: d.draw(rng) for d in rand}
        for g, point in enumerate(points):
            vals = dict(drawn)
            vals.update({d.key: v for d, v in zip(grid, point, strict=True)})
            ordered = {d.key: vals[d.key] for d in cfg.parameters}
            runs.append(Run(len(runs), s, g, ordered))
    sections = _touched_sections(cfg.parameters)
    scenarios = []
    for run in runs:
        raw_i = _apply(raw, base, run.values, src)
        scenarios.append(
            _materialise(base, raw_i, sections, f"{src} (run {run.index}, values {run.values})")
        )
    try:
        check_scenario(scenarios[0])
        for c in controllers:
            check_controller(c)
            for run in runs[:1]:
                check_controller(_apply_controller(c, run.values, src, run.index))
    except UnsupportedOptionError as exc:
        raise ConfigError(src, "", f"options the batch simulator implements: {exc}") from None
    size = chunk_size or cfg.chunk_size or _auto_chunk(len(runs))
    fp = _fingerprint(
        path.read_text(encoding="utf-8"), base_path.read_text(encoding="utf-8"), samples, size
    )
    return SweepPlan(path, cfg, base, tuple(controllers), tuple(runs), tuple(scenarios), size, fp)


def _auto_chunk(n_runs: int) -> int:
    """Runs per task (each with every controller). A batch step costs a fixed ~3 ms of numpy
    calls plus ~2.5 us per vessel here, so tasks should be large: one or two per core."""
    workers = os.cpu_count() or 1
    return max(1, min(1000, math.ceil(n_runs / workers)))


def run_chunk(
    scenarios: Sequence[ScenarioConfig],
    controllers: Sequence[ControllerConfig],
    runs: Sequence[Run],
) -> list[dict[str, Any]]:
    """One task: vessel i runs ``controllers[i]`` on ``scenarios[i]`` (``runs[i]``), all in
    one batch (every controller of a chunk shares the plant's arrays); one row per vessel."""
    t0 = time.perf_counter()
    c0 = time.process_time()
    res = run_batch(scenarios, controllers)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    rows = []
    for i, (run, ctl) in enumerate(zip(runs, controllers, strict=True)):
        row: dict[str, Any] = {
            "run": run.index,
            "sample": run.sample,
            "grid": run.grid,
            "controller": ctl.name,
        }
        for k, v in run.values.items():
            row[f"in.{k}"] = v
        row["diverged"] = bool(res.diverged[i])
        row["diverged_at"] = None if math.isnan(res.diverged_at[i]) else float(res.diverged_at[i])
        row["reason"] = res.reason[i]
        for name in METRIC_NAMES:
            x = float(res.metrics[name][i])
            row[name] = None if math.isnan(x) else x
        row["substeps"] = int(res.substeps[i])
        row["control_steps"] = int(res.control_steps[i])
        row["chunk_wall_s"] = wall
        row["chunk_cpu_s"] = cpu
        rows.append(row)
    return rows


def _chunk_payload(plan: SweepPlan, a: int, b: int) -> tuple[Any, ...]:
    scen: list[ScenarioConfig] = []
    ctls: list[ControllerConfig] = []
    runs: list[Run] = []
    for ctl in plan.controllers:
        for r in plan.runs[a:b]:
            scen.append(plan.scenarios[r.index])
            ctls.append(_apply_controller(ctl, r.values, str(plan.path), r.index))
            runs.append(r)
    return (scen, ctls, runs)


# ---------------------------------------------------------------------------------------------
# Execution


class SweepStateError(ConfigError):
    """DIR holds another sweep, or a sweep that --resume was not asked to continue."""


def _prepare_dir(out: Path, plan: SweepPlan, resume: bool) -> Path:
    chunks = out / "chunks"
    manifest = out / "sweep.json"
    existing = sorted(chunks.glob("*.json")) if chunks.exists() else []
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != plan.fingerprint and (resume or existing):
            raise SweepStateError(
                str(out),
                "",
                "a folder of this sweep (it holds a different "
                "sweep or sample count: choose another --out)",
            )
    if existing and not resume:
        raise SweepStateError(
            str(out),
            "",
            f"an empty output folder ({len(existing)} finished "
            "chunks there: pass --resume to continue them)",
        )
    chunks.mkdir(parents=True, exist_ok=True)
    manifest.write_text(
        json.dumps(
            {
                "fingerprint": plan.fingerprint,
                "sweep": str(plan.path),
                "samples": len({r.sample for r in plan.runs}),
                "runs_per_controller": len(plan.runs),
                "controllers": [c.name for c in plan.controllers],
                "chunk_size": plan.chunk_size,
            },
            indent=2,
        )
        + "\n"
    )
    return chunks


def _write_chunk(chunks: Path, cid: str, rows: list[dict[str, Any]]) -> None:
    tmp = chunks / f".{cid}.tmp"
    tmp.write_text(json.dumps(rows) + "\n")
    os.replace(tmp, chunks / f"{cid}.json")  # atomic: a chunk file is complete or absent


@dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    out: Path
    results_path: Path | None
    kept: int
    computed: int
    total: int
    wall_time_s: float
    executor: str
    interrupted: bool = False
    summary: dict[str, Any] = dataclasses.field(default_factory=dict)


#: How long ``--scheduler`` may take to answer before the sweep gives up (exit 2).
SCHEDULER_TIMEOUT = "10s"


def _executor(scheduler: str | None, workers: int | None, in_process: bool) -> Any:
    if in_process:
        return None
    try:
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        if scheduler:
            raise ConfigError(
                "command line",
                "--scheduler",
                "dask.distributed installed (pip install asvpilot[sweep])",
            ) from None
        return None
    if scheduler:
        try:
            return distributed.Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, ValueError, TypeError) as exc:  # unreachable, refused, bad address
            raise ConfigError(
                "command line",
                "--scheduler",
                f"a reachable Dask scheduler address such as tcp://HOST:8786 ({exc})",
            ) from None
    n = workers or os.cpu_count() or 1
    cluster = distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    )
    return distributed.Client(cluster)


def _iter_results(
    client: Any, plan: SweepPlan, todo: list[tuple[str, int, int]]
) -> Iterator[tuple[str, int, list[dict[str, Any]]]]:
    if client is None:
        for cid, a, b in todo:
            yield cid, b - a, run_chunk(*_chunk_payload(plan, a, b))
        return
    as_completed = importlib.import_module("distributed").as_completed

    futs = {}
    for cid, a, b in todo:
        key = f"sweep-{plan.fingerprint}-{cid}-{time.time_ns()}"
        futs[client.submit(run_chunk, *_chunk_payload(plan, a, b), key=key)] = (cid, b - a)
    try:
        for fut in as_completed(futs):
            cid, size = futs[fut]
            yield cid, size, fut.result()
    finally:
        for fut in futs:
            fut.cancel()


def run_sweep(
    plan: SweepPlan,
    out: Path,
    *,
    resume: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    in_process: bool = False,
    progress: bool = True,
    plots: bool = True,
    on_chunk: Callable[[str], None] | None = None,
) -> SweepReport:
    """Run the chunks of ``plan`` not yet in ``out/chunks``, then write the results.

    ``KeyboardInterrupt`` stops the sweep keeping every finished chunk (``--resume``
    continues it) and is re-raised.
    """
    out.mkdir(parents=True, exist_ok=True)
    chunks_dir = _prepare_dir(out, plan, resume)
    all_chunks = plan.chunks()
    done = {p.stem for p in chunks_dir.glob("*.json")}
    todo = [c for c in all_chunks if c[0] not in done]
    kept = len(all_chunks) - len(todo)
    t0 = time.perf_counter()
    client = _executor(scheduler, workers, in_process) if todo else None
    executor = (
        "in-process"
        if client is None
        else (
            f"dask {scheduler}"
            if scheduler
            else f"dask LocalCluster ({len(client.scheduler_info()['workers'])} workers)"
        )
    )
    computed = 0
    interrupted = False
    bar = _progress(progress)
    try:
        with bar:
            task = bar.add_task(f"{plan.config.name} [{executor}] samples", total=len(plan.runs))
            bar.advance(task, sum(c[2] - c[1] for c in all_chunks if c[0] in done))
            for cid, size, rows in _iter_results(client, plan, todo):
                _write_chunk(chunks_dir, cid, rows)
                computed += 1
                bar.advance(task, size)
                if on_chunk is not None:
                    on_chunk(cid)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        if client is not None:
            cluster = getattr(client, "cluster", None)
            client.close()
            if cluster is not None:
                cluster.close()
        wall = time.perf_counter() - t0
        if interrupted:
            (out / "interrupted.json").write_text(
                json.dumps({"kept_chunks": kept + computed, "total_chunks": len(all_chunks)}) + "\n"
            )
    rows = _collect(chunks_dir, all_chunks)
    results = write_results(out, rows)
    summary = summarise(rows, plan, wall, executor)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "interrupted.json").unlink(missing_ok=True)
    if plots:
        write_plots(out, rows, plan)
    return SweepReport(
        out, results, kept, computed, len(all_chunks), wall, executor, False, summary
    )


def _progress(enabled: bool) -> Any:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        disable=not enabled,
    )


def _collect(chunks_dir: Path, all_chunks: Sequence[tuple[str, int, int]]) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for cid, *_ in all_chunks:
        rows.extend(json.loads((chunks_dir / f"{cid}.json").read_text()))
    return rows


def results_table(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without timing columns, sorted by (run, controller name): the comparable part."""
    table = [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]
    return sorted(table, key=lambda r: (r["run"], r["controller"]))


def write_results(out: Path, rows: Sequence[dict[str, Any]]) -> Path:
    """``results.parquet`` with pyarrow, else ``results.csv``; returns the path written."""
    table = results_table(rows)
    try:
        pa: Any = importlib.import_module("pyarrow")
        pq: Any = importlib.import_module("pyarrow.parquet")
    except ImportError:
        import csv

        path = out / "results.csv"
        with open(path, "w", newline="") as fh:
            wr = csv.DictWriter(fh, fieldnames=list(table[0]))
            wr.writeheader()
            for r in table:
                wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
        return path
    path = out / "results.parquet"
    pq.write_table(pa.Table.from_pylist(table), path)
    return path


def _pct(vals: list[float]) -> dict[str, float | None]:
    if not vals:
        return {"p5": None, "p50": None, "p95": None, "max": None}
    a = np.asarray(vals, dtype=float)
    p5, p50, p95 = np.percentile(a, [5.0, 50.0, 95.0])
    return {"p5": float(p5), "p50": float(p50), "p95": float(p95), "max": float(a.max())}


def summarise(
    rows: Sequence[dict[str, Any]], plan: SweepPlan, wall_s: float, executor: str
) -> dict[str, Any]:
    """Per controller: count, diverged, and p5/p50/p95/max of each metric over the runs
    that did not diverge."""
    per: dict[str, Any] = {}
    for ctl in plan.controllers:
        mine = [r for r in rows if r["controller"] == ctl.name]
        ok = [r for r in mine if not r["diverged"]]
        entry: dict[str, Any] = {"count": len(mine), "diverged": len(mine) - len(ok)}
        for m in SUMMARY_METRICS:
            entry[m] = _pct([r[m] for r in ok])
        entry["max_abs_tau"] = _pct(
            [max(r["max_abs_tau_u"], r["max_abs_tau_v"], r["max_abs_tau_r"]) for r in ok]
        )
        per[ctl.name] = entry
    steps = sum(r["control_steps"] for r in rows)
    chunk_cpu: dict[int, float] = {}
    for r in rows:
        chunk_cpu.setdefault(r["run"] // plan.chunk_size, r.get("chunk_cpu_s", 0.0))
    return {
        "sweep": plan.config.name,
        "base": plan.base.name,
        "samples": len({r["sample"] for r in rows}),
        "runs_per_controller": len(plan.runs),
        "parameters": {d.key: {d.kind: list(d.values)} for d in plan.config.parameters},
        "seed": plan.config.seed,
        "controllers": per,
        "vessel_control_steps": steps,
        "vessel_substeps": sum(r["substeps"] for r in rows),
        "wall_time_s": wall_s,
        "executor": executor,
        "chunks": len(chunk_cpu),
        "chunk_cpu_s": sorted(chunk_cpu.values()),
        "chunk_cpu_s_note": "CPU time of each chunk where it ran (load-independent)",
    }


def write_plots(out: Path, rows: Sequence[dict[str, Any]], plan: SweepPlan) -> list[Path]:
    """CDF of the steady-state error per controller, and the error against each swept
    parameter; nothing (and no error) without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    pdir = out / "plots"
    pdir.mkdir(exist_ok=True)
    paths = []
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for ctl in plan.controllers:
        e = np.sort(
            [
                r["rms_error_norm_ss"]
                for r in rows
                if r["controller"] == ctl.name and not r["diverged"]
            ]
        )
        if e.size:
            ax.step(e, np.arange(1, e.size + 1) / e.size, where="post", label=ctl.name)
    ax.set_xscale("log")
    ax.set_xlabel("RMS error norm (41), steady state")
    ax.set_ylabel("fraction of runs")
    ax.set_title(f"{plan.config.name}: {len(plan.runs)} runs per controller")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    paths.append(pdir / "cdf_rms_error.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    for d in plan.config.parameters:
        col = f"in.{d.key}"
        if not all(_number(r[col]) for r in rows):
            continue
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for ctl in plan.controllers:
            mine = [r for r in rows if r["controller"] == ctl.name and not r["diverged"]]
            ax.scatter(
                [r[col] for r in mine],
                [r["rms_error_norm_ss"] for r in mine],
                s=6,
                alpha=0.6,
                label=ctl.name,
            )
        ax.set_yscale("log")
        ax.set_xlabel(d.key)
        ax.set_ylabel("RMS error norm (41), steady state")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        safe = re.sub(r"[^A-Za-z0-9_.]+", "_", d.key)
        paths.append(pdir / f"error_vs_{safe}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


# ---------------------------------------------------------------------------------------------
# Command line (registered by asvpilot_sim.cli)


def add_parser(sub: Any) -> None:
    """Register ``asvpilot-sim sweep`` on an argparse subparsers object."""
    sw = sub.add_parser(
        "sweep",
        help="robustness sweep: many runs of a scenario, batched, in-process or on Dask",
        description="Sample SWEEP's distributions, run every controller on every sample with "
        "the batch simulator (chunks of vessels on a Dask cluster, default an embedded "
        "LocalCluster; in-process without Dask) and write OUT/results.parquet (CSV without "
        "pyarrow), OUT/summary.json and OUT/plots/. Ctrl-C keeps finished chunks; --resume "
        "continues. Exit 0 done, 2 bad file or folder, 130 interrupted.",
    )
    sw.add_argument("sweep", type=Path, help="sweep YAML (see docs/sweep.md)")
    sw.add_argument("--out", type=Path, required=True, help="output folder")
    sw.add_argument("--n", type=int, default=None, help="number of samples (overrides the file)")
    sw.add_argument(
        "--chunk-size", type=int, default=None, help="runs per task (each with every controller)"
    )
    sw.add_argument("--resume", action="store_true", help="continue a sweep in OUT")
    sw.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:8786",
        help="run on this Dask scheduler instead of a local cluster",
    )
    sw.add_argument(
        "--workers", type=int, default=None, help="LocalCluster workers (default: one per core)"
    )
    sw.add_argument("--in-process", action="store_true", help="no Dask: run chunks here")
    sw.add_argument("--no-plots", action="store_true", help="skip the figures")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")


def cmd_sweep(args: Any, console: Any) -> int:
    """``asvpilot-sim sweep``: 0 done, 2 bad input, 130 interrupted (chunks kept)."""
    if args.chunk_size is not None and args.chunk_size < 1:
        raise ConfigError("command line", "--chunk-size", "an integer >= 1", args.chunk_size)
    if args.workers is not None and args.workers < 1:
        raise ConfigError("command line", "--workers", "an integer >= 1", args.workers)
    plan = plan_sweep(args.sweep, n=args.n, chunk_size=args.chunk_size)
    try:
        rep = run_sweep(
            plan,
            args.out,
            resume=args.resume,
            scheduler=args.scheduler,
            workers=args.workers,
            in_process=args.in_process,
            progress=not args.quiet,
            plots=not args.no_plots,
        )
    except KeyboardInterrupt:
        info = json.loads((args.out / "interrupted.json").read_text())
        console.print(
            f"interrupted: {info['kept_chunks']} of {info['total_chunks']} chunks "
            f"kept in {args.out}/chunks; continue with --resume"
        )
        return 130
    fmt = (
        "parquet (pyarrow)"
        if rep.results_path and rep.results_path.suffix == ".parquet"
        else "CSV (pyarrow not installed)"
    )
    console.print(
        f"{rep.computed} chunks computed, {rep.kept} kept from before, "
        f"{rep.wall_time_s:.1f} s on {rep.executor}"
    )
    console.print(
        f"results: {rep.results_path} ({fmt}); summary: {args.out / 'summary.json'}",
        markup=False,
    )
    for name, e in rep.summary["controllers"].items():
        r = e["rms_error_norm_ss"]
        p50 = "-" if r["p50"] is None else f"{r['p50']:.4g}"
        p95 = "-" if r["p95"] is None else f"{r['p95']:.4g}"
        console.print(
            f"  {name}: {e['count']} runs, {e['diverged']} diverged, "
            f"RMS error p50 {p50} m, p95 {p95} m"
        )
    return 0
