"""A real ``dask scheduler`` and two ``dask worker`` processes on loopback: the sweep's
rows equal the in-process ones bit for bit although a worker is SIGKILLed mid-run, and the
progress moves while the first tasks are still running (events from the workers)."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from asvpilot_sim.sweep import plan_sweep, run_sweep

from ..sitl.helpers import free_tcp_port

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

HERE = Path(__file__).resolve().parent
QUIET = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}


def _rows(path: Path) -> list[dict]:  # type: ignore[type-arg]
    return sorted(pq.read_table(path).to_pylist(), key=lambda r: (r["run"], r["controller"]))


def _wait_port(port: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as sock:
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise AssertionError(f"no scheduler on port {port} after {timeout} s")


@pytest.mark.slow
def test_two_workers_one_killed_same_rows_and_early_progress(tmp_path: Path) -> None:
    # tiny-circle stretched to 20 s: tasks of ~1 s or more, so progress inside a task shows
    spec = plan_sweep(HERE / "tiny.yaml", n=8, base_overrides={"duration": 20.0})
    port = free_tcp_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", str(port), "--no-dashboard"],
        **QUIET,
    )  # fmt: skip
    workers: list[subprocess.Popen[bytes]] = []
    events: list[tuple[str, int, int]] = []
    killed: list[int] = []

    def on_chunk(cid: str) -> None:
        events.append(("chunk", 0, 0))
        if not killed and workers[0].poll() is None:
            workers[0].send_signal(signal.SIGKILL)  # mid-run: tasks are left on it
            killed.append(workers[0].pid)

    try:
        _wait_port(port, 60.0)
        for _ in range(2):
            workers.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "distributed.cli.dask_worker",
                        addr,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    **QUIET,
                )
            )
        import distributed

        with distributed.Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=120)
        rep = run_sweep(
            spec,
            tmp_path / "remote",
            scheduler=addr,
            chunk_size=2,
            progress=False,
            plots=False,
            on_chunk=on_chunk,
            on_progress=lambda done, total: events.append(("progress", done, total)),
        )
    finally:
        for proc in (*workers, sched):
            if proc.poll() is None:
                proc.terminate()
                proc.wait(timeout=30)
    assert killed, "a worker should have been killed"
    assert rep.total == 8 and rep.computed == 8
    assert rep.executor == f"dask {addr}"
    first_chunk = next(i for i, e in enumerate(events) if e[0] == "chunk")
    early = [e for e in events[:first_chunk] if e[0] == "progress" and e[1] > 0]
    assert early, "progress should move before the first task ends"
    assert early[0][1] <= 0.1 * early[0][2]  # within the first 10 % of the run
    run_sweep(spec, tmp_path / "here", in_process=True, progress=False, plots=False)
    assert _rows(tmp_path / "remote" / "results.parquet") == _rows(
        tmp_path / "here" / "results.parquet"
    )


@pytest.mark.slow
def test_local_cluster_equals_in_process(tmp_path: Path) -> None:
    spec = plan_sweep(HERE / "tiny.yaml")
    assert spec.n_runs * len(spec.controllers) == 204
    local = run_sweep(spec, tmp_path / "here", in_process=True, progress=False, plots=False)
    dask = run_sweep(spec, tmp_path / "dask", workers=2, progress=False, plots=False)
    assert local.executor == "in-process"
    assert dask.executor == "dask LocalCluster (2 workers)"
    assert _rows(tmp_path / "here" / "results.parquet") == _rows(
        tmp_path / "dask" / "results.parquet"
    )
