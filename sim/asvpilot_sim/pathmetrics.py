"""Path-following figures of a run: cross-track error and control effort.

The error norm (41) compares the whole pose with the reference at the same instant; an
underactuated hull is judged by how far its CG is from the *path* (the heading it must take
in a current is not an error). ``cross_track`` is the distance from each position to the
reference path, sampled finely (``dt_path``) as a polyline: the distance to the nearest
segment, exact for a polyline, within ``(v dt_path)^2 kappa / 8`` of the true curve.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from asvpilot.trajectory import Trajectory

__all__ = ["cross_track", "path_figures", "sample_path"]

Arr = np.ndarray[Any, Any]


def sample_path(traj: Trajectory, duration: float, dt_path: float = 0.05) -> Arr:
    """(K, 2) positions of the reference over [0, duration]."""
    ts = np.arange(0.0, duration + 1e-9, dt_path)
    return np.array([[traj.reference(float(t)).x_d, traj.reference(float(t)).y_d] for t in ts])


def cross_track(points: Arr, path: Arr, chunk: int = 512) -> Arr:
    """Distance of each of the (M, 2) ``points`` to the polyline ``path`` (K, 2)."""
    a = path[:-1]
    ab = path[1:] - a
    L2 = (ab * ab).sum(1)
    L2 = np.where(L2 > 0.0, L2, 1.0)
    out = np.empty(len(points))
    for i in range(0, len(points), chunk):
        p = points[i : i + chunk]
        ap = p[:, None, :] - a[None, :, :]
        s = np.clip((ap * ab[None]).sum(-1) / L2[None], 0.0, 1.0)
        d = ap - s[..., None] * ab[None]
        out[i : i + chunk] = np.sqrt((d * d).sum(-1).min(1))
    return out


def path_figures(
    t: Arr,
    xy: Arr,
    tau: Arr,
    path: Arr,
    window: tuple[float, float],
    full_scale: tuple[float, float],
    select: Arr | None = None,
) -> dict[str, float]:
    """Cross-track RMS / max over the window (and over ``select`` rows, e.g. straight legs),
    and the effort: RMS over the window of ``sqrt((X / X_fs)^2 + (N / N_fs)^2)``."""
    sel = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if select is not None:
        sel &= select
    d = cross_track(xy[sel], path)
    x = tau[sel, 0] / full_scale[0]
    n = tau[sel, 2] / full_scale[1]
    return {
        "cross_track_rms": float(np.sqrt((d * d).mean())),
        "cross_track_max": float(d.max()),
        "effort_rms": float(np.sqrt((x * x + n * n).mean())),
        "tau_u_rms": float(np.sqrt((tau[sel, 0] ** 2).mean())),
        "tau_r_rms": float(np.sqrt((tau[sel, 2] ** 2).mean())),
    }
