"""A finished sweep's outputs, computed from its dataset (Arrow columns, not Python rows):
``results.parquet``, ``summary.json`` (percentiles, worst runs, failures, pairwise
comparisons, units) and ``plots/`` (CDFs and binned percentiles: readable at 1e5 runs)."""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.metrics import METRIC_UNITS
from asvpilot_sim.sweep.plan import SweepSpec, code_version
from asvpilot_sim.sweep.spec import unit_of

__all__ = ["progress_bar", "read_results", "summarise", "write_plots", "write_results"]

#: Figures summarised per controller (the largest axis for the per-axis force figures).
SUMMARY_METRICS = ("rms_error_norm_ss", "max_error_norm_ss", "peak_error_norm", "iae")
PER_AXIS = ("max_abs_tau", "tau_tv", "tau_rms")
WORST = 10
PERCENTILES = (5.0, 50.0, 95.0)


def progress_bar(enabled: bool) -> Any:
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


def write_results(out: Path, spec: SweepSpec, parts: Sequence[Path]) -> Path:
    """``results.parquet``: the parts streamed in run order (one part in memory at a time);
    the same sweep gives the same rows however it was chunked or executed."""
    pq: Any = importlib.import_module("pyarrow.parquet")
    from asvpilot_sim.sweep.execute import result_schema

    path = out / "results.parquet"
    tmp = out / ".results.parquet.tmp"
    schema = result_schema(spec)
    with pq.ParquetWriter(tmp, schema) as wr:
        for p in parts:
            wr.write_table(pq.read_table(p).replace_schema_metadata(None).cast(schema))
    tmp.replace(path)
    return path


def read_results(path: Path, columns: Sequence[str] | None = None) -> Any:
    """The results table (only ``columns`` when given)."""
    pq: Any = importlib.import_module("pyarrow.parquet")
    return pq.read_table(path, columns=list(columns) if columns else None)


def _np(table: Any, col: str) -> np.ndarray[Any, Any]:
    """A float column as numpy (nulls as NaN)."""
    return np.asarray(table.column(col).to_numpy(zero_copy_only=False), dtype=float)


def _pct(a: np.ndarray[Any, Any]) -> dict[str, float | None]:
    a = a[~np.isnan(a)]
    if not a.size:
        return {"p5": None, "p50": None, "p95": None, "max": None}
    p5, p50, p95 = np.percentile(a, PERCENTILES)
    return {"p5": float(p5), "p50": float(p50), "p95": float(p95), "max": float(a.max())}


def _by_run(table: Any, ctl: str, col: str, n_runs: int) -> np.ndarray[Any, Any]:
    """Column ``col`` of controller ``ctl`` indexed by run (NaN where it did not finish)."""
    pc: Any = importlib.import_module("pyarrow.compute")
    mine = table.filter(pc.equal(table.column("controller"), ctl))
    out = np.full(n_runs, math.nan)
    runs = mine.column("run").to_numpy()
    vals = _np(mine, col)
    status = np.asarray(mine.column("status").to_numpy(zero_copy_only=False))
    out[runs] = np.where(status == "ok", vals, math.nan)
    return out


def summarise(
    out: Path,
    spec: SweepSpec,
    results: Path,
    wall_s: float,
    executor: str,
    chunks_dir: Path,
    chunks: Sequence[tuple[str, int, int]],
) -> dict[str, Any]:
    """Per controller: counts, percentiles, the worst runs and the failures; pairwise
    comparisons on the same runs; units; where and how long it ran."""
    pc: Any = importlib.import_module("pyarrow.compute")
    pq: Any = importlib.import_module("pyarrow.parquet")
    inputs = [f"in.{d.key}" for d in spec.config.parameters]
    figures = [*SUMMARY_METRICS, *(f"{k}_{a}" for k in PER_AXIS for a in "uvr")]
    table = read_results(
        results,
        [
            "run",
            "sample",
            "controller",
            "status",
            "reason",
            "diverged_at",
            *inputs,
            *figures,
        ],
    )
    n_runs = spec.n_runs
    per: dict[str, Any] = {}
    for ctl in spec.controllers:
        mine = table.filter(pc.equal(table.column("controller"), ctl.name))
        status = np.asarray(mine.column("status").to_numpy(zero_copy_only=False))
        ok = status == "ok"
        entry: dict[str, Any] = {
            "count": int(status.size),
            "ok": int(ok.sum()),
            "diverged": int((status == "diverged").sum()),
            "invalid": int((status == "invalid").sum()),
        }
        for m in SUMMARY_METRICS:
            entry[m] = _pct(np.where(ok, _np(mine, m), math.nan))
        for k in PER_AXIS:
            axes = np.stack([_np(mine, f"{k}_{a}") for a in "uvr"])
            entry[k] = {a: _pct(np.where(ok, axes[i], math.nan)) for i, a in enumerate("uvr")}
        rms = np.where(ok, _np(mine, "rms_error_norm_ss"), -math.inf)
        worst = np.argsort(-rms, kind="stable")[: min(WORST, int(ok.sum()))]
        entry["worst"] = [_row(mine, int(i), inputs, figures) for i in worst]
        bad = np.flatnonzero(~ok)
        reasons: dict[str, int] = {}
        for r in np.asarray(mine.column("reason").to_numpy(zero_copy_only=False))[bad]:
            key = re.sub(r"\(run \d+, values \{.*\}\)", "(run ...)", str(r))
            key = re.sub(r"[-+]?\d+\.\d+(e[-+]?\d+)?", "#", key)
            reasons[key] = reasons.get(key, 0) + 1
        entry["failures"] = {
            "by_reason": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
            "first": [
                _row(mine, int(i), inputs, ["diverged_at"], extra=("status", "reason"))
                for i in bad[:WORST]
            ],
        }
        per[ctl.name] = entry
    pairs = []
    names = [c.name for c in spec.controllers]
    rms_by = {n: _by_run(table, n, "rms_error_norm_ss", n_runs) for n in names}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ea, eb = rms_by[a], rms_by[b]
            both = ~np.isnan(ea) & ~np.isnan(eb)
            ratio = ea[both] / eb[both]
            pairs.append(
                {
                    "a": a,
                    "b": b,
                    "runs_both_ok": int(both.sum()),
                    "a_better": float(np.mean(ea[both] < eb[both])) if both.any() else None,
                    "rms_ratio_a_over_b": _pct(ratio),
                    "only_a_failed": int((np.isnan(ea) & ~np.isnan(eb)).sum()),
                    "only_b_failed": int((~np.isnan(ea) & np.isnan(eb)).sum()),
                }
            )
    cpu = []
    for cid, *_ in chunks:
        meta = pq.read_schema(chunks_dir / f"{cid}.parquet").metadata or {}
        cpu.append(float(meta.get(b"task_cpu_s", b"nan")))
    return {
        "sweep": spec.config.name,
        "base": spec.base.name,
        "samples": spec.samples,
        "runs_per_controller": n_runs,
        "parameters": {d.key: {d.kind: list(d.values)} for d in spec.config.parameters},
        "seed": spec.config.seed,
        "controllers": per,
        "pairwise": pairs,
        "pairwise_note": "on the runs where both finished: a_better = fraction of runs where "
        "a's steady-state RMS error is lower; rms_ratio_a_over_b percentiles",
        "units": {
            **{k: METRIC_UNITS[k] for k in SUMMARY_METRICS},
            **{f"{k}_u/v/r": METRIC_UNITS[k] for k in PER_AXIS},
            **{f"in.{d.key}": unit_of(d.key) for d in spec.config.parameters},
            "diverged_at": "s",
            "wall_time_s": "s",
        },
        "error_norm_note": "error norm (41) sqrt(x_e^2 + y_e^2 + psi_e^2): m and rad mixed",
        "vessel_control_steps": int(
            pc.sum(read_results(results, ["control_steps"]).column(0)).as_py() or 0
        ),
        "vessel_substeps": int(pc.sum(read_results(results, ["substeps"]).column(0)).as_py() or 0),
        "wall_time_s": wall_s,
        "executor": executor,
        "code_version": code_version(),
        "chunks": len(chunks),
        "chunk_runs": chunks[0][2] - chunks[0][1] if chunks else 0,
        "chunk_cpu_s": sorted(cpu),
        "chunk_cpu_s_note": "CPU time of each task where it ran (load-independent)",
    }


def _row(
    table: Any,
    i: int,
    inputs: Sequence[str],
    figures: Sequence[str],
    extra: Sequence[str] = (),
) -> dict[str, Any]:
    row = {"run": table.column("run")[i].as_py(), "sample": table.column("sample")[i].as_py()}
    row["parameters"] = {c[3:]: table.column(c)[i].as_py() for c in inputs}
    for c in (*extra, *figures):
        v = table.column(c)[i].as_py()
        row[c] = None if isinstance(v, float) and not math.isfinite(v) else v
    return row


def write_plots(out: Path, spec: SweepSpec, results: Path, bins: int = 20) -> list[Path]:
    """CDF of the steady-state error per controller (at most 1000 quantiles drawn) and, per
    numeric parameter, the error's p5-p95 band and median in ``bins`` bins of that
    parameter: readable at any number of runs. Nothing (and no error) without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    pdir = out / "plots"
    pdir.mkdir(exist_ok=True)
    numeric = [d for d in spec.config.parameters if d.column_type() in ("float64", "int64")]
    table = read_results(
        results, ["controller", "status", "rms_error_norm_ss", *(f"in.{d.key}" for d in numeric)]
    )
    pc: Any = importlib.import_module("pyarrow.compute")
    ylabel = "RMS error norm (41), steady state [m]"
    mine = {}
    for ctl in spec.controllers:
        t = table.filter(
            pc.and_(
                pc.equal(table.column("controller"), ctl.name),
                pc.equal(table.column("status"), "ok"),
            )
        )
        mine[ctl.name] = t
    paths = []
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    q = np.linspace(0.0, 1.0, 1001)
    for name, t in mine.items():
        e = _np(t, "rms_error_norm_ss")
        if e.size:
            ax.plot(np.quantile(e, q), q, label=f"{name} ({e.size} runs)")
    ax.set_xscale("log")
    ax.set_xlabel(ylabel)
    ax.set_ylabel("fraction of runs")
    ax.set_title(f"{spec.config.name}: {spec.n_runs} runs per controller")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(pdir / "cdf_rms_error.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    for d in numeric:
        col = f"in.{d.key}"
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for name, t in mine.items():
            x, e = _np(t, col), _np(t, "rms_error_norm_ss")
            if not x.size:
                continue
            edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, bins + 1)))
            if edges.size < 2:
                continue
            which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
            mid, lo, med, hi = [], [], [], []
            for k in range(edges.size - 1):
                sel = e[which == k]
                if sel.size:
                    p = np.percentile(sel, PERCENTILES)
                    mid.append(0.5 * (edges[k] + edges[k + 1]))
                    lo.append(p[0])
                    med.append(p[1])
                    hi.append(p[2])
            (line,) = ax.plot(mid, med, marker="o", ms=3, label=f"{name} median")
            ax.fill_between(mid, lo, hi, color=line.get_color(), alpha=0.2)
        ax.set_yscale("log")
        unit = unit_of(d.key)
        ax.set_xlabel(f"{d.key} [{unit}]" if unit else d.key)
        ax.set_ylabel(ylabel)
        ax.set_title(f"binned: median and p5-p95 band, {bins} bins")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        safe = re.sub(r"[^A-Za-z0-9_.]+", "_", d.key)
        paths.append(pdir / f"error_vs_{safe}.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
