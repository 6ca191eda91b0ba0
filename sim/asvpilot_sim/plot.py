"""Turn an ``asvpilot-sim run`` output folder into PNG figures like the paper's Figs 3-8.

    asvpilot-sim plot DIR [--out FIGDIR]

Needs the optional plotting extra (``pip install 'asvpilot[plots]'``). Writes, per controller,
``<name>-trajectory.png`` (Figs 3/7), ``<name>-errors.png`` (Fig 4), ``<name>-velocities.png``
(Fig 5), ``<name>-forces.png`` (Fig 6: surge, sway, yaw; commanded dashed, applied solid, the
plant's saturation limits dotted), ``<name>-w-norm.png`` (the NN weight norm ||W||, for
controllers that learn), and ``error-norm.png`` comparing every controller's error norm (41)
(Fig 8). Legends sit outside the axes, never on the data; the reference is drawn over the
track so that it stays visible where the vessel follows it.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from asvpilot.runlog import error_norm


def _load(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def plot_dir(run_dir: Path, out_dir: Path) -> list[Path]:
    """Write the figures for every ``*.csv`` in ``run_dir``; return the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    runs = {p.stem: _load(p) for p in sorted(run_dir.glob("*.csv"))}
    if not runs:
        raise FileNotFoundError(f"{run_dir}: no <controller>.csv files")
    metrics_path = run_dir / "metrics.json"
    metrics = json.loads(metrics_path.read_text()) if metrics_path.exists() else {}

    def save(fig: Any, name: str) -> None:
        path = out_dir / name
        if not fig.get_tight_layout() and fig.legends == []:
            fig.tight_layout()
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        written.append(path)

    def panels(
        t: np.ndarray,
        curves: list[list[tuple[np.ndarray, str, dict[str, Any]]]],
        labels: tuple[str, str, str],
        title: str,
        fname: str,
        legend: bool = False,
        hlines: list[list[float]] | None = None,
    ) -> None:
        """Three stacked time plots sharing t (one per axis); ``hlines`` per axis (limits)."""
        fig, axes = plt.subplots(3, 1, figsize=(8, 6.6), sharex=True)
        for i, (ax, lines, label) in enumerate(zip(axes, curves, labels, strict=True)):
            for y, style, kw in lines:
                ax.plot(t, y, style, **kw)
            for k, level in enumerate(hlines[i] if hlines else []):
                ax.axhline(
                    level, color="C3", ls=":", lw=1.2, label="saturation limit" if k == 0 else None
                )
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title(title)
        if legend:  # above the axes, outside the data
            handles, names = axes[0].get_legend_handles_labels()
            fig.legend(
                handles,
                names,
                loc="lower center",
                ncol=len(names),
                frameon=False,
                bbox_to_anchor=(0.5, 0.0),
            )
            fig.tight_layout(rect=(0, 0.05, 1, 1))
        save(fig, fname)

    for name, d in runs.items():
        t = d["t"]
        # NED: north up, east to the right. The track first, the reference over it (dashed,
        # thinner, on top): where the vessel follows it, the reference still shows.
        fig, ax = plt.subplots(figsize=(6.4, 6.8))
        ax.plot(d["y"], d["x"], "C0", lw=2.4, alpha=0.75, label=name, zorder=2)
        ax.plot(d["y_d"], d["x_d"], "k--", lw=1.1, label="reference", zorder=3)
        ax.plot(d["y"][0], d["x"][0], "o", color="C3", label="start", zorder=4)
        ax.set_xlabel("east y [m]")
        ax.set_ylabel("north x [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, frameon=False)
        ax.set_title(f"{name}: trajectory")
        save(fig, f"{name}-trajectory.png")

        panels(
            t,
            [[(d[c], "C0", {})] for c in ("e_x", "e_y", "e_psi")],
            ("x_e [m]", "y_e [m]", "psi_e [rad]"),
            f"{name}: tracking errors (earth frame)",
            f"{name}-errors.png",
        )
        panels(
            t,
            [[(d[c], "C0", {})] for c in ("u", "v", "r")],
            ("u [m/s]", "v [m/s]", "r [rad/s]"),
            f"{name}: body velocities",
            f"{name}-velocities.png",
        )
        panels(
            t,
            [
                [
                    (d[f"tau_cmd_{a}"], "C1--", {"lw": 1, "label": "commanded"}),
                    (d[f"tau_{a}"], "C0", {"lw": 1.3, "label": "applied"}),
                ]
                for a in "uvr"
            ],
            ("surge X [N]", "sway Y [N]", "yaw N [N m]"),
            f"{name}: control forces (body frame)",
            f"{name}-forces.png",
            legend=True,
            hlines=_limits(metrics.get(name, {})),
        )
        if np.any(d["w_norm"] != 0.0):  # only controllers that have NN weights
            fig, ax = plt.subplots(figsize=(8, 3.2))
            ax.plot(t, d["w_norm"], "C2", lw=1.3)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("||W||")
            ax.grid(alpha=0.3)
            ax.set_title(f"{name}: NN weight norm")
            save(fig, f"{name}-w-norm.png")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i, (name, d) in enumerate(runs.items()):
        norm = error_norm(d["e_x"], d["e_y"], d["e_psi"])
        m = metrics.get(name, {})
        label = name
        if m.get("rms_error_norm_ss") is not None:
            label += f" (RMS ss {m['rms_error_norm_ss']:.3g})"
        elif m.get("diverged"):
            label += " (diverged)"
        ax.semilogy(d["t"], np.maximum(norm, 1e-6), f"C{i}", label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("error norm (41) [m, rad]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize="small")
    ax.set_title("error norm comparison")
    save(fig, "error-norm.png")
    return written


def _limits(m: dict[str, Any]) -> list[list[float]]:
    """Per axis the finite saturation limits recorded in metrics.json (``tau_limits``)."""
    lim = m.get("tau_limits") or {}
    lo, hi = lim.get("min") or [None] * 3, lim.get("max") or [None] * 3
    return [[x for x in (lo[i], hi[i]) if x is not None] for i in range(3)]


MISSING_MATPLOTLIB = (
    "plotting needs matplotlib, an optional extra: pip install 'asvpilot[plots]' "
    "(or pip install matplotlib)"
)
