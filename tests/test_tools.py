"""The tools under tools/ run and produce what they promise."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from .conftest import ROOT, SCENARIOS


def test_bench_quick_emits_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "tools.bench", "--quick", "--json", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    data = json.loads(out.read_text())
    assert json.loads(proc.stdout) == data
    step = data["controller_step_us"]
    for key in ("step_median_us", "default_median_us", "numpy_median_us"):
        assert step[key] > 0.0
    assert step["speedup_vs_numpy"] == pytest.approx(
        step["numpy_median_us"] / step["step_median_us"]
    )
    assert data["rk4_step_us"]["rk4_step_median_us"] > 0.0
    # one allocation per control tick, offline and in the service core, no forward model
    counts = data["allocations_per_tick"]
    assert set(counts) == {
        "offline_realistic-circle-thrusters",
        "offline_realistic-circle-cybership2",
        "service_core_omni",
    }
    for part in counts.values():
        assert part["ticks"] > 100
        assert part["allocate_per_tick"] == 1.0
        assert part["forward_per_tick"] == 0.0


def test_plot_writes_the_figures(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    run = tmp_path / "run"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "asvpilot_sim.cli",
            "run",
            str(SCENARIOS / "realistic-lawnmower.yaml"),
            "--duration",
            "10",
            "--quiet",
            "--out",
            str(run),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    proc = subprocess.run(
        [sys.executable, "-m", "asvpilot_sim.cli", "plot", str(run)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    figs = sorted((run / "figures").glob("*.png"))
    names = {p.name for p in figs}
    for ctl in ("nn", "pid", "smc"):
        for kind in ("trajectory", "errors", "velocities", "forces"):
            assert f"{ctl}-{kind}.png" in names
    assert "error-norm.png" in names
    assert all(p.stat().st_size > 10_000 for p in figs)  # real pictures, not empty files
    assert len(proc.stdout.splitlines()) == len(figs)


def test_plot_reports_missing_input(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    proc = subprocess.run(
        [sys.executable, "-m", "asvpilot_sim.cli", "plot", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2 and "no <controller>.csv" in proc.stderr


def test_plots_keep_legends_off_the_data_and_draw_the_limits(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 21: legends sat on the data, the reference hid under the track, force axes said
    tau_1/2/3 without the saturation limits, and there was no ||W|| figure."""
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from asvpilot.runlog import COLUMNS
    from asvpilot_sim.plot import plot_dir

    t = np.arange(0.0, 20.0, 0.05)
    data = np.zeros((len(t), len(COLUMNS)))
    col = {c: i for i, c in enumerate(COLUMNS)}
    data[:, col["t"]] = t
    data[:, col["x_d"]], data[:, col["y_d"]] = 10 * np.cos(t / 10), 10 * np.sin(t / 10)
    data[:, col["x"]], data[:, col["y"]] = data[:, col["x_d"]], data[:, col["y_d"]]
    data[:, col["tau_u"]] = data[:, col["tau_cmd_u"]] = 8.0 * np.sin(t)
    data[:, col["w_norm"]] = t
    run = tmp_path / "run"
    run.mkdir()
    np.savetxt(run / "nn.csv", data, delimiter=",", header=",".join(COLUMNS), comments="")
    limits = {"min": [-8.0, -4.0, None], "max": [8.0, 4.0, None]}
    (run / "metrics.json").write_text(json.dumps({"nn": {"tau_limits": limits}}))
    kept: dict[str, Any] = {}
    real_savefig = matplotlib.figure.Figure.savefig

    def savefig(fig: Any, path: Any, **kw: Any) -> None:
        kept[Path(path).name] = fig
        real_savefig(fig, path, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    monkeypatch.setattr(plt, "close", lambda fig=None: None)
    plot_dir(run, tmp_path / "fig")
    assert "nn-w-norm.png" in kept

    def outside(fig: Any) -> None:
        fig.canvas.draw()
        legends = [*fig.legends, *(a.get_legend() for a in fig.axes)]
        legends = [lg for lg in legends if lg is not None]
        assert legends
        r = fig.canvas.get_renderer()
        for lg in legends:
            box = lg.get_window_extent(r)
            for ax in fig.axes:
                assert not box.overlaps(ax.get_window_extent(r)), fig

    for name in ("nn-trajectory.png", "nn-forces.png", "error-norm.png"):
        outside(kept[name])
    traj = kept["nn-trajectory.png"].axes[0]
    by_label = {ln.get_label(): ln for ln in traj.get_lines()}
    assert by_label["reference"].get_zorder() > by_label["nn"].get_zorder()  # drawn on top
    axes = kept["nn-forces.png"].axes
    assert [a.get_ylabel() for a in axes] == ["surge X [N]", "sway Y [N]", "yaw N [N m]"]
    flat = [
        sorted(
            ln.get_ydata()[0]
            for ln in a.get_lines()
            if ln.get_label() != "commanded" and ln.get_linestyle() == ":"
        )
        for a in axes
    ]
    assert flat == [[-8.0, 8.0], [-4.0, 4.0], []]
