"""``asvpilot-sim sweep``: the command line (registered by :mod:`asvpilot_sim.cli`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import yaml

from asvpilot.config import ConfigError
from asvpilot_sim.sweep.execute import SchedulerUnreachableError, run_sweep
from asvpilot_sim.sweep.plan import plan_sweep, scenario_document
from asvpilot_sim.sweep.spec import MAX_SAMPLES

EXIT_UNREACHABLE = 3


def add_parser(sub: Any) -> None:
    """Register ``asvpilot-sim sweep`` on an argparse subparsers object."""
    sw = sub.add_parser(
        "sweep",
        help="robustness sweep: many runs of a scenario, batched, in-process or on Dask",
        description="Sample SWEEP's distributions, run every controller on every sample with "
        "the batch simulator (tasks of runs on a Dask cluster, default an embedded "
        "LocalCluster; in-process without Dask) and write OUT/results.parquet, "
        "OUT/summary.json and OUT/plots/. Ctrl-C keeps finished chunks; --resume continues; "
        "--export RUN DIR writes one run as a scenario file. Exit 0 done, 2 bad file or "
        "folder, 3 scheduler unreachable, 130 interrupted.",
    )
    sw.add_argument("sweep", type=Path, help="sweep YAML (see docs/sweep.md)")
    sw.add_argument("--out", type=Path, default=None, help="output folder")
    sw.add_argument(
        "--n",
        type=int,
        default=None,
        help=f"samples, 1..{MAX_SAMPLES} (overrides the file)",
    )
    sw.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="runs per task (each with every controller; default: two tasks per worker thread)",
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
    sw.add_argument("--in-process", action="store_true", help="no Dask: run tasks here")
    sw.add_argument(
        "--dashboard", action="store_true", help="LocalCluster: Dask's dashboard on :8787"
    )
    sw.add_argument("--no-plots", action="store_true", help="skip the figures")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.add_argument(
        "--export",
        nargs=2,
        metavar=("RUN", "DIR"),
        default=None,
        help="write run RUN (the 'run' column) as DIR/<sweep>-run-RUN.yaml for asvpilot-sim run",
    )


def cmd_sweep(args: Any, console: Any) -> int:
    """``asvpilot-sim sweep``: 0 done, 2 bad input, 3 no scheduler, 130 interrupted."""
    if args.chunk_size is not None and args.chunk_size < 1:
        raise ConfigError("command line", "--chunk-size", "an integer >= 1", args.chunk_size)
    if args.workers is not None and args.workers < 1:
        raise ConfigError("command line", "--workers", "an integer >= 1", args.workers)
    if args.n is not None and not 1 <= args.n <= MAX_SAMPLES:
        raise ConfigError("command line", "--n", f"an integer >= 1 and <= {MAX_SAMPLES}", args.n)
    spec = plan_sweep(args.sweep, n=args.n)
    if args.export is not None:
        return _export(spec, args.export, console)
    if args.out is None:
        raise ConfigError("command line", "--out", "an output folder")
    try:
        rep = run_sweep(
            spec,
            args.out,
            resume=args.resume,
            chunk_size=args.chunk_size,
            scheduler=args.scheduler,
            workers=args.workers,
            in_process=args.in_process,
            dashboard=args.dashboard,
            progress=not args.quiet,
            plots=not args.no_plots,
        )
    except SchedulerUnreachableError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_UNREACHABLE
    except KeyboardInterrupt:
        kept = len(list((args.out / "chunks").glob("*.parquet")))
        console.print(
            f"interrupted: {kept} finished chunks kept in {args.out}/chunks; continue with --resume"
        )
        return 130
    console.print(
        f"{rep.computed} chunks of {rep.chunk_size} runs computed, {rep.kept} kept from "
        f"before, {rep.wall_time_s:.1f} s on {rep.executor}"
    )
    console.print(
        f"results: {rep.results_path}; summary: {args.out / 'summary.json'}", markup=False
    )
    for name, e in rep.summary["controllers"].items():
        r = e["rms_error_norm_ss"]
        p50 = "-" if r["p50"] is None else f"{r['p50']:.4g}"
        p95 = "-" if r["p95"] is None else f"{r['p95']:.4g}"
        console.print(
            f"  {name}: {e['count']} runs, {e['diverged']} diverged, {e['invalid']} invalid, "
            f"RMS error p50 {p50} m, p95 {p95} m"
        )
    return 0


def _export(spec: Any, export: list[str], console: Any) -> int:
    run_s, folder = export
    try:
        run = int(run_s)
    except ValueError:
        raise ConfigError(
            "command line", "--export", "RUN DIR with RUN an integer", run_s
        ) from None
    if not 0 <= run < spec.n_runs:
        raise ConfigError(
            "command line", "--export", f"a run in 0..{spec.n_runs - 1} (the 'run' column)", run
        )
    doc = scenario_document(spec, run)
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{doc['name']}.yaml"
    path.write_text(
        f"# {doc['description']}\n# asvpilot-sim run {path}\n"
        + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)
    )
    console.print(f"run {run} written to {path}", markup=False)
    return 0
