"""Running a sweep: tasks of runs on Dask (or here), their Arrow results written as they
arrive, resumable.

A task is (spec, first run, end run): it builds its runs (:func:`.plan.build_runs`), runs
every controller on them in one batch and returns an Arrow table, one row per (run,
controller). The client keeps at most two tasks per worker thread in flight and writes each
table to ``DIR/chunks/<id>.parquet`` (atomically) the moment it arrives, so its memory does
not grow with the sample count; ``results.parquet`` is then streamed from the parts in run
order.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asvpilot.config import ConfigError
from asvpilot_sim.batch import run_batch
from asvpilot_sim.batch.runner import METRIC_NAMES
from asvpilot_sim.sweep.plan import SweepSpec, build_runs, code_version

__all__ = [
    "SweepReport",
    "SweepStateError",
    "auto_chunk",
    "chunks_of",
    "open_executor",
    "result_schema",
    "run_sweep",
    "run_task",
]

#: Most runs per task: ~2 KB per vessel, a task of 1000 runs x 4 controllers ~ 8 MB.
MAX_CHUNK = 1000
#: Tasks per worker thread when the chunk size is automatic: one (a batch's throughput per
#: CPU second rises with its size, ~1.2e6 sub-steps at 1,000 vessels, ~2.4e6 at 2,000 and
#: more); progress comes from inside the tasks, so fewer tasks cost no progress resolution.
TASKS_PER_THREAD = 1
#: Tasks in flight per worker thread (bounded: the client holds no more than these).
IN_FLIGHT_PER_THREAD = 2


class SweepStateError(ConfigError):
    """DIR holds another sweep, or a sweep that --resume was not asked to continue."""


class SchedulerUnreachableError(Exception):
    """``--scheduler`` named an address with no Dask scheduler answering."""


def _pa() -> Any:
    try:
        return importlib.import_module("pyarrow")
    except ImportError:
        raise ConfigError(
            "asvpilot-sim sweep", "", "pyarrow installed (pip install 'asvpilot[sweep]')"
        ) from None


def result_schema(spec: SweepSpec) -> Any:
    """The columns of every part (the same for every task, whatever its rows)."""
    pa = _pa()
    cols = [
        ("run", pa.int64()),
        ("sample", pa.int64()),
        ("grid", pa.int64()),
        ("controller", pa.string()),
    ]
    types = {
        "float64": pa.float64(),
        "int64": pa.int64(),
        "bool": pa.bool_(),
        "string": pa.string(),
    }
    cols += [(f"in.{d.key}", types[d.column_type()]) for d in spec.config.parameters]
    cols += [
        ("status", pa.string()),
        ("diverged", pa.bool_()),
        ("diverged_at", pa.float64()),
        ("reason", pa.string()),
    ]
    cols += [(m, pa.float64()) for m in METRIC_NAMES]
    cols += [("substeps", pa.int64()), ("control_steps", pa.int64())]
    return pa.schema(cols)


def _in_value(d_type: str, v: Any) -> Any:
    if d_type == "float64":
        return float(v)
    if d_type == "string":
        return str(v)
    return v


def run_task(
    spec: SweepSpec, a: int, b: int, progress: Callable[[float], None] | None = None
) -> Any:
    """Runs ``a`` to ``b - 1`` with every controller, in one batch; an Arrow table sorted
    by (run, controller in the sweep's order). ``progress(fraction)`` as the batch goes.
    The task's wall and CPU time are in the table's schema metadata."""
    pa = _pa()
    t0, c0 = time.perf_counter(), time.process_time()
    built = build_runs(spec, a, b)
    scenarios = [s for _, s, cs, _ in built if s is not None and cs for _ in cs]
    controllers = [c for _, s, cs, _ in built if s is not None and cs for c in cs]
    duration = spec.base.duration
    res = (
        run_batch(
            scenarios,
            controllers,
            progress=None if progress is None else lambda t: progress(t / duration),
        )
        if scenarios
        else None
    )
    n_ctl = len(spec.controllers)
    rows = len(built) * n_ctl
    col: dict[str, list[Any]] = {n: [] for n in result_schema(spec).names}
    pos = 0  # vessel position in the batch
    params = spec.config.parameters
    for run, _scen, ctls, err in built:
        for j, ctl in enumerate(spec.controllers):
            col["run"].append(run.index)
            col["sample"].append(run.sample)
            col["grid"].append(run.grid)
            col["controller"].append(ctl.name)
            for d in params:
                col[f"in.{d.key}"].append(_in_value(d.column_type(), run.values[d.key]))
            if err:
                col["status"].append("invalid")
                col["diverged"].append(False)
                col["diverged_at"].append(None)
                col["reason"].append(err)
                for m in METRIC_NAMES:
                    col[m].append(None)
                col["substeps"].append(0)
                col["control_steps"].append(0)
                continue
            assert res is not None and ctls is not None
            i = pos
            pos += 1
            div = bool(res.diverged[i])
            col["status"].append("diverged" if div else "ok")
            col["diverged"].append(div)
            at = float(res.diverged_at[i])
            col["diverged_at"].append(None if math.isnan(at) else at)
            col["reason"].append(res.reason[i])
            for m in METRIC_NAMES:
                x = float(res.metrics[m][i])
                col[m].append(None if math.isnan(x) else x)
            col["substeps"].append(int(res.substeps[i]))
            col["control_steps"].append(int(res.control_steps[i]))
            del j
    assert all(len(v) == rows for v in col.values())
    meta = {
        "task_wall_s": repr(time.perf_counter() - t0),
        "task_cpu_s": repr(time.process_time() - c0),
        "runs": f"{a}-{b}",
    }
    return pa.Table.from_pydict(col, schema=result_schema(spec).with_metadata(meta))


def chunks_of(n_runs: int, size: int) -> list[tuple[str, int, int]]:
    """(chunk id, first run, end run) of every task."""
    return [
        (f"runs-{a:07d}-{min(n_runs, a + size):07d}", a, min(n_runs, a + size))
        for a in range(0, n_runs, size)
    ]


def auto_chunk(n_runs: int, threads: int) -> int:
    """Runs per task from the cluster: :data:`TASKS_PER_THREAD` per worker thread (a batch
    step has a fixed cost of a few ms, so tasks should be large), at most :data:`MAX_CHUNK`."""
    return max(1, min(MAX_CHUNK, math.ceil(n_runs / (max(1, threads) * TASKS_PER_THREAD))))


@dataclass
class Executor:
    """Where tasks run: ``client`` None = here, one after the other."""

    client: Any
    name: str
    threads: int
    owns_cluster: bool = False

    def close(self) -> None:
        if self.client is None:
            return
        cluster = getattr(self.client, "cluster", None) if self.owns_cluster else None
        self.client.close()
        if cluster is not None:
            cluster.close()


def open_executor(
    scheduler: str | None, workers: int | None, in_process: bool, dashboard: bool = False
) -> Executor:
    """In-process, a LocalCluster (one single-threaded worker per core) or a scheduler."""
    if in_process:
        return Executor(None, "in-process", 1)
    try:
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        if scheduler:
            raise ConfigError(
                "command line",
                "--scheduler",
                "dask.distributed installed (pip install 'asvpilot[sweep]')",
            ) from None
        return Executor(None, "in-process", 1)
    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerUnreachableError(
                f"no Dask scheduler answers at {scheduler} ({type(exc).__name__}: {exc})"
            ) from None
        if not client.scheduler_info().get("workers"):
            client.wait_for_workers(1, timeout=60)
        info = client.scheduler_info()["workers"]
        threads = sum(int(w.get("nthreads", 1)) for w in info.values())
        return Executor(client, f"dask {scheduler}", threads)
    n = workers or os.cpu_count() or 1
    cluster = distributed.LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        # the scheduler always serves HTTP (health routes): on a free port unless asked
        dashboard_address=":8787" if dashboard else ":0",
        scheduler_kwargs=None if dashboard else {"dashboard": False},
        silence_logs=40,
    )
    client = distributed.Client(cluster)
    return Executor(client, f"dask LocalCluster ({n} workers)", n, owns_cluster=True)


def _progress_on_worker(topic: str, cid: str) -> Callable[[float], None]:
    """A task's progress sent to the client as a Dask event (``log_event``)."""
    worker = importlib.import_module("distributed").get_worker()

    def send(frac: float) -> None:
        worker.log_event(topic, {"cid": cid, "fraction": frac})

    return send


def _remote_task(spec: SweepSpec, cid: str, a: int, b: int, topic: str) -> Any:
    return run_task(spec, a, b, _progress_on_worker(topic, cid))


class _Progress:
    """Vessel control steps done: finished tasks plus the running tasks' fractions."""

    def __init__(self, steps_per_run: int) -> None:
        self.per_run = steps_per_run
        self.lock = threading.Lock()
        self.partial: dict[str, float] = {}
        self.sizes: dict[str, int] = {}
        self.done = 0

    def update(self, cid: str, fraction: float) -> None:
        with self.lock:
            if cid in self.sizes:  # max: a task restarted elsewhere does not count twice
                self.partial[cid] = max(self.partial.get(cid, 0.0), min(1.0, fraction))

    def finish(self, cid: str) -> None:
        with self.lock:
            self.partial.pop(cid, None)
            self.done += self.sizes.pop(cid, 0) * self.per_run

    def value(self) -> int:
        with self.lock:
            return self.done + int(
                sum(f * self.sizes[c] * self.per_run for c, f in self.partial.items())
            )


def _iter_tasks(
    ex: Executor, spec: SweepSpec, todo: list[tuple[str, int, int]], prog: _Progress,
    tick: Callable[[], None],
) -> Iterator[tuple[str, Any]]:  # fmt: skip
    """(chunk id, Arrow table) as tasks finish; at most two per worker thread in flight."""
    for cid, a, b in todo:
        prog.sizes[cid] = (b - a) * len(spec.controllers)
    if ex.client is None:
        for cid, a, b in todo:

            def here(frac: float, cid: str = cid) -> None:
                prog.update(cid, frac)
                tick()

            prog.update(cid, 0.0)
            yield cid, run_task(spec, a, b, here)
        return
    distributed: Any = importlib.import_module("distributed")
    topic = f"asvpilot-sweep-{spec.fingerprint}-{time.time_ns()}"

    def on_event(ev: Any) -> None:
        # every worker event moves the progress at once (the 0.25 s poll alone would show the
        # first movement only where the run already is, however far that is)
        prog.update(ev[1]["cid"], ev[1]["fraction"])
        tick()

    ex.client.subscribe_topic(topic, on_event)
    spec_f = ex.client.scatter(spec, broadcast=True)
    pending = iter(todo)
    futs: dict[Any, str] = {}

    def submit() -> Any:
        nxt = next(pending, None)
        if nxt is None:
            return None
        cid, a, b = nxt
        key = f"sweep-{spec.fingerprint}-{cid}-{time.time_ns()}"
        f = ex.client.submit(_remote_task, spec_f, cid, a, b, topic, key=key, pure=False)
        futs[f] = cid
        prog.update(cid, 0.0)
        return f

    limit = max(1, ex.threads * IN_FLIGHT_PER_THREAD)
    while len(futs) < limit and submit() is not None:
        pass
    ac = distributed.as_completed(list(futs))
    try:
        while futs:
            try:
                fut = next(ac)
            except StopIteration:  # pragma: no cover - every future is in ac
                break
            cid = futs.pop(fut)
            table = fut.result()
            fut.release()
            nxt = submit()
            if nxt is not None:
                ac.add(nxt)
            yield cid, table
    finally:
        for f in futs:
            f.cancel()
        ex.client.unsubscribe_topic(topic)


def _atomic_parquet(table: Any, path: Path) -> None:
    pq = importlib.import_module("pyarrow.parquet")
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)  # a part is complete or absent


@dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    out: Path
    results_path: Path
    kept: int
    computed: int
    total: int
    chunk_size: int
    wall_time_s: float
    executor: str
    summary: dict[str, Any] = field(default_factory=dict)


def _prepare_dir(
    out: Path, spec: SweepSpec, resume: bool, chunk_size: int | None
) -> tuple[Path, int | None]:
    """Check DIR against its manifest; the chunk size of the sweep being resumed."""
    chunks = out / "chunks"
    manifest = out / "sweep.json"
    existing = sorted(chunks.glob("*.parquet")) if chunks.exists() else []
    old = json.loads(manifest.read_text()) if manifest.exists() else None
    if old is not None and (resume or existing):
        if old.get("code_version") != code_version():
            raise SweepStateError(
                str(out),
                "",
                f"results of this code version to resume (they were made by "
                f"{old.get('code_version')}, this is {code_version()}: choose another --out)",
            )
        if old.get("fingerprint") != spec.fingerprint:
            raise SweepStateError(
                str(out),
                "",
                "a folder of this sweep (it holds a different sweep or sample count: "
                "choose another --out)",
            )
        if chunk_size is not None and old.get("chunk_size") != chunk_size:
            raise SweepStateError(
                str(out), "", f"--chunk-size {old.get('chunk_size')} to resume this sweep"
            )
    if existing and not resume:
        raise SweepStateError(
            str(out),
            "",
            f"an empty output folder ({len(existing)} finished chunks there: pass --resume "
            "to continue them)",
        )
    return chunks, (old or {}).get("chunk_size") if resume else None


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    resume: bool = False,
    chunk_size: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    in_process: bool = False,
    dashboard: bool = False,
    progress: bool = True,
    plots: bool = True,
    on_chunk: Callable[[str], None] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> SweepReport:
    """Run the tasks of ``spec`` not yet in ``out/chunks``, then write the results, the
    summary and the plots (:mod:`.report`).

    ``KeyboardInterrupt`` stops the sweep keeping every finished chunk (``--resume``
    continues it) and is re-raised. ``on_progress(done, total)`` in vessel control steps.
    """
    from asvpilot_sim.sweep import report

    out.mkdir(parents=True, exist_ok=True)
    chunks_dir, resumed_size = _prepare_dir(out, spec, resume, chunk_size)
    size = chunk_size or resumed_size or spec.config.chunk_size or None
    t0 = time.perf_counter()
    ex = open_executor(scheduler, workers, in_process, dashboard)
    try:
        if size is None:
            size = auto_chunk(spec.n_runs, ex.threads)
        all_chunks = chunks_of(spec.n_runs, size)
        chunks_dir.mkdir(parents=True, exist_ok=True)
        (out / "sweep.json").write_text(
            json.dumps(
                {
                    "fingerprint": spec.fingerprint,
                    "code_version": code_version(),
                    "sweep": str(spec.path),
                    "samples": spec.samples,
                    "runs_per_controller": spec.n_runs,
                    "controllers": [c.name for c in spec.controllers],
                    "chunk_size": size,
                },
                indent=2,
            )
            + "\n"
        )
        done = {p.stem for p in chunks_dir.glob("*.parquet")}
        todo = [c for c in all_chunks if c[0] not in done]
        steps = round(spec.base.duration * spec.base.control_rate_hz) + 1
        prog = _Progress(steps)
        total = spec.n_runs * len(spec.controllers) * steps
        prog.done = (
            sum((b - a) for c, a, b in all_chunks if c in done) * len(spec.controllers) * steps
        )
        computed = 0
        bar = report.progress_bar(progress)
        with bar:
            task = bar.add_task(
                f"{spec.config.name} [{ex.name}] vessel-steps", total=total, completed=prog.done
            )

            def tick() -> None:
                v = prog.value()
                bar.update(task, completed=v)
                if on_progress is not None:
                    on_progress(v, total)

            stop = threading.Event()
            poller = threading.Thread(target=_poll, args=(stop, tick), daemon=True)
            if ex.client is not None:
                poller.start()
            try:
                for cid, table in _iter_tasks(ex, spec, todo, prog, tick):
                    _atomic_parquet(table, chunks_dir / f"{cid}.parquet")
                    prog.finish(cid)
                    computed += 1
                    tick()
                    if on_chunk is not None:
                        on_chunk(cid)
            finally:
                stop.set()
                if poller.is_alive():
                    poller.join(timeout=5)
    finally:
        ex.close()
    wall = time.perf_counter() - t0
    results = report.write_results(out, spec, [chunks_dir / f"{c}.parquet" for c, *_ in all_chunks])
    summary = report.summarise(out, spec, results, wall, ex.name, chunks_dir, all_chunks)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    if plots:
        report.write_plots(out, spec, results)
    return SweepReport(
        out, results, len(all_chunks) - len(todo), computed, len(all_chunks), size, wall,
        ex.name, summary,
    )  # fmt: skip


def _poll(stop: threading.Event, tick: Callable[[], None]) -> None:
    while not stop.wait(0.25):
        tick()
