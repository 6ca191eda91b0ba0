"""Issue 18: the service with the noisy SITL in real time tracks as the offline runner does.

The SITL publishes LOCAL_POSITION_NED / ATTITUDE through the scenario's seeded sensor model
(RTK-grade noise) and writes the plant's truth to ``--truth-log``; the service runs the same
estimator as the offline runner (``control.sensors`` / ``control.estimator``). The figures
compared are the offline ones: the true-state error norm (41) RMS and the applied force's total
variation per second per axis, over the same window of the same scenario at the same rate.

The comparator is the offline runner fed the noise the service was given: one 30 s window
of one noise realisation is a draw (eight offline seeds: 0.0064-0.0090 m, CV 11 %), so a
live run compared with other draws passes or fails 20 % by luck. Each service row says
what the service saw, the truth log what the plant was when it was published; their
difference, step by step, is added to the offline runner's true state (``run_controller``'s
``measure``), from the plant's state when tracking started. Live and offline then differ by
the loop only: the real-time schedule, the link, the stalls (docs/sensors.md, "Live against
offline").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from asvpilot.frames import earth_to_body, wrap_pi
from asvpilot.metrics import error_norm
from asvpilot.runlog import COLUMNS, SEGMENT_COLUMNS
from asvpilot.trajectory import build_trajectory
from asvpilot_sim.scenario import ScenarioConfig, load_scenario, run_controller
from asvpilot_sim.sitl.runner import TRUTH_COLUMNS

from ..sitl.helpers import ROOT, free_udp_port, sitl
from .helpers import ServiceProc, service_config

pytestmark = pytest.mark.sitl

RTK = ROOT / "config" / "scenarios" / "realism-circle-rtk.yaml"
DURATION = 40.0
WINDOW = (10.0, 40.0)
RATE_HZ = 50.0
TAU = ("tau_u", "tau_v", "tau_r")
SEEDS = (18, 1, 2, 3, 4, 5, 6, 7)
"""Offline draws for scale (:func:`offline_draws`, docs/sensors.md)."""
SCHEDULE = "on_state"


def _scenario(tmp: Path) -> tuple[Path, dict[str, Any]]:
    """realism-circle-rtk started on the circle at the reference's pose and velocity, 40 s.

    Not at rest: from rest the boat is 0.5 m/s behind a moving reference, and the approach
    (0.29 m RMS over 0-5 s, 0.020 m still over 10-15 s, offline, six seeds) would dominate a
    10-40 s window whose steady state is ~0.007 m: the figure would be how fast the saturated
    approach decayed, which any stall in the first seconds changes, not how the loop tracks.
    Moving with the reference the error is at its steady level from ~10 s on."""
    data = yaml.safe_load(RTK.read_text())
    ref0 = build_trajectory(load_scenario(RTK).trajectory).reference(0.0)
    u0, v0 = earth_to_body(ref0.psi_d, ref0.x_d_dot, ref0.y_d_dot)
    data.update(
        duration=DURATION,
        control_rate_hz=RATE_HZ,
        initial={"eta": [ref0.x_d, ref0.y_d, ref0.psi_d], "nu": [u0, v0, ref0.r_d]},
        metrics={"ss_window": list(WINDOW)},
    )
    path = tmp / "rtk-on-circle.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, data


def _f32(a: np.ndarray) -> np.ndarray:
    return a.astype(np.float32)


def _figures(t: np.ndarray, en: np.ndarray, tau: np.ndarray) -> tuple[float, np.ndarray]:
    """(RMS of the error norm, total variation of tau per second per axis) over WINDOW."""
    sel = (t >= WINDOW[0] - 1e-9) & (t <= WINDOW[1] + 1e-9)
    rms = float(np.sqrt(np.mean(en[sel] ** 2)))
    tv = np.abs(np.diff(tau[sel], axis=0)).sum(axis=0) / (t[sel][-1] - t[sel][0])
    return rms, tv


def _true_error(live: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The true-state error norm of each service row: the plant's pose when the SITL
    published the position the row used (matched by its float32 value: ATTITUDE may leave
    on another frame than LOCAL_POSITION_NED, as an autopilot's streams do), against the row's
    reference (nan where no frame matched); and the truth row of each service row (-1: none)."""
    col = SEGMENT_COLUMNS.index
    tcol = TRUTH_COLUMNS.index
    seen = {
        (a, b): i
        for i, (a, b) in enumerate(
            zip(
                _f32(truth[:, tcol("x_seen")]).tolist(),
                _f32(truth[:, tcol("y_seen")]).tolist(),
                strict=True,
            )
        )
    }
    keys = zip(_f32(live[:, col("x")]).tolist(), _f32(live[:, col("y")]).tolist(), strict=True)
    idx = np.array([seen.get(k, -1) for k in keys])
    ok = idx >= 0
    tr = truth[np.where(ok, idx, 0)]
    ex = tr[:, tcol("x")] - live[:, col("x_d")]
    ey = tr[:, tcol("y")] - live[:, col("y_d")]
    ep = np.angle(np.exp(1j * (tr[:, tcol("psi")] - live[:, col("psi_d")])))
    en = np.where(ok, error_norm(ex, ey, ep), math.nan)
    return en, idx


STATE = ("x", "y", "psi", "u", "v", "r")


def _replayed(
    live: np.ndarray, truth: np.ndarray, idx: np.ndarray, steps: int, dt: float
) -> tuple[np.ndarray, float]:
    """What the service's sensors added to the truth, per offline step: (steps, 6) of
    (x, y, psi, u, v, r) seen minus true (nan where the service had no pose for the step),
    and the share of steps that have one. Row i takes step round(t_i / dt), or the one after
    the previous row's: the stamps are the SITL's frame times, and its stream grid moves on
    after a late frame."""
    col = SEGMENT_COLUMNS.index
    tcol = TRUTH_COLUMNS.index
    noise = np.full((steps, 6), np.nan)
    k = -1
    for i in range(live.shape[0]):
        k = max(k + 1, round(float(live[i, col("t")]) / dt))
        if k >= steps:
            break
        if idx[i] >= 0:
            e = live[i, [col(c) for c in STATE]] - truth[idx[i], [tcol(c) for c in STATE]]
            e[2] = wrap_pi(float(e[2]))
            noise[k] = e
    return noise, float(np.isfinite(noise[:, 0]).mean())


Vec3 = tuple[float, float, float]


def _replay(noise: np.ndarray) -> Callable[[Vec3, Vec3], tuple[Vec3, Vec3]]:
    """``run_controller``'s ``measure``: the true state plus the step's replayed noise; on a
    step the service had no pose for, the last measurement again (the filter then takes no
    new sample and predicts, as the service's did not step: a held error would be a bias
    the live run never saw)."""
    k = [0]
    last: list[tuple[Vec3, Vec3]] = []

    def measure(eta: Vec3, nu: Vec3) -> tuple[Vec3, Vec3]:
        e = noise[min(k[0], noise.shape[0] - 1)]
        k[0] += 1
        if not np.isfinite(e[0]):
            return last[0] if last else (eta, nu)
        seen = (
            (eta[0] + e[0], eta[1] + e[1], wrap_pi(eta[2] + e[2])),
            (nu[0] + e[3], nu[1] + e[4], nu[2] + e[5]),
        )
        last[:] = [seen]
        return seen

    return measure


def _offline_figures(
    scen: ScenarioConfig, measure: Callable[[Vec3, Vec3], tuple[Vec3, Vec3]] | None = None
) -> tuple[float, np.ndarray]:
    off = run_controller(scen, scen.controllers[0], measure=measure)
    en = error_norm(off.column("e_x"), off.column("e_y"), off.column("e_psi"))
    c = COLUMNS.index
    return _figures(off.column("t"), en, off.data[:, [c(n) for n in TAU]])


def run_live(tmp_path: Path, schedule: str = SCHEDULE) -> tuple[Path, np.ndarray, np.ndarray, str]:
    """The SITL in real time with the scenario's noise and the service behind the estimator,
    DURATION s of tracking: (scenario file, service rows, truth rows, service output)."""
    scen_path, data = _scenario(tmp_path)
    port = free_udp_port()
    cfg = service_config(
        tmp_path,
        link={"stream_hz": RATE_HZ},
        control={
            "rate_hz": RATE_HZ,
            "schedule": schedule,
            "controller": {"type": "nn", "name": "nn"},
            "sensors": data["sensors"],
        },
        encoder={"type": "actuator_control", "force_max": [8.0, 4.0, 2.5]},
        safety={"arm": True, "set_manual": True},
        log={"run_dir": str(tmp_path / "runs"), "tlog": False},
    )
    svc = ServiceProc(
        ["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg), "--duration", str(DURATION)]
    )
    svc.wait_ready()
    truth_path = tmp_path / "truth.csv"
    args = ["--config", str(scen_path), "--out", f"udpout:127.0.0.1:{port}"]
    with sitl([*args, "--truth-log", str(truth_path)]):
        assert svc.wait(timeout=DURATION + 60) == 0, svc.errors + svc.output
    (run,) = list((tmp_path / "runs").iterdir())
    live = np.loadtxt(run / "service.csv", delimiter=",", skiprows=1).reshape(
        -1, len(SEGMENT_COLUMNS)
    )
    truth = np.loadtxt(truth_path, delimiter=",", skiprows=1).reshape(-1, len(TRUTH_COLUMNS))
    return scen_path, live, truth, svc.output


def offline_draws(
    scen: ScenarioConfig, seeds: tuple[int, ...] = SEEDS
) -> list[tuple[float, np.ndarray]]:
    """(RMS, tau TV) over WINDOW of the offline runner's own noise draws, one per seed: the
    draw-to-draw spread the paired comparator removes (docs/sensors.md)."""
    assert scen.sensors is not None
    return [
        _offline_figures(
            dataclasses.replace(scen, sensors=dataclasses.replace(scen.sensors, seed=seed))
        )
        for seed in seeds
    ]


def compare(
    scen_path: Path, live: np.ndarray, truth: np.ndarray, seeds: tuple[int, ...] = ()
) -> dict[str, Any]:
    """The live figures, the paired offline ones (the live run's noise replayed, from its
    start state) and, for scale, the offline runner's own draws of ``seeds``."""
    col = SEGMENT_COLUMNS.index
    tcol = TRUTH_COLUMNS.index
    en_live, idx = _true_error(live, truth)
    keep = np.isfinite(en_live)
    t_live = live[:, col("t")]
    tau_live = live[:, [col(c) for c in TAU]]
    rms_live, tv_live = _figures(t_live[keep], en_live[keep], tau_live[keep])
    measured = error_norm(live[:, col("e_x")], live[:, col("e_y")], live[:, col("e_psi")])
    scen = load_scenario(scen_path)
    assert scen.sensors is not None
    dt = 1.0 / scen.control_rate_hz
    steps = round(scen.duration / dt) + 1
    noise, cover = _replayed(live, truth, idx, steps, dt)
    start = truth[idx[0]] if idx[0] >= 0 else truth[0]
    paired = dataclasses.replace(
        scen,
        initial=dataclasses.replace(
            scen.initial,
            eta=tuple(float(start[tcol(c)]) for c in STATE[:3]),
            nu=tuple(float(start[tcol(c)]) for c in STATE[3:]),
        ),
    )
    rms_off, tv_off = _offline_figures(paired, _replay(noise))
    draws = offline_draws(scen, seeds)
    return {
        "rms_live": rms_live,
        "tv_live": tv_live,
        "rms_off": rms_off,
        "tv_off": tv_off,
        "matched": float(keep.mean()),
        "cover": cover,
        "t_start": float(start[tcol("t")]),
        "noise_rms": float(np.sqrt(np.mean((measured[keep] - en_live[keep]) ** 2))),
        "seeds": seeds,
        "seed_rms": [f[0] for f in draws],
        "seed_tv": [f[1] for f in draws],
        "frame_max_ms": float(np.diff(truth[:, tcol("t")]).max() * 1e3),
        "step_max_ms": float(np.diff(t_live).max() * 1e3),
        "late_steps": int((np.diff(t_live) > 2.5 / RATE_HZ).sum()),
        "segments": np.unique(live[:, col("segment")]).tolist(),
    }


def report(f: dict[str, Any]) -> str:
    draws = ""
    if f["seeds"]:
        rms = f["seed_rms"]
        draws = (
            f"offline draws (seeds {list(f['seeds'])}): RMS {[round(x, 5) for x in rms]} "
            f"(mean {np.mean(rms):.5f}), TV mean {np.round(np.mean(f['seed_tv'], axis=0), 3)}; "
        )
    return (
        f"live vs offline (the live noise replayed) over {WINDOW} s: true-state RMS "
        f"{f['rms_live']:.5f} vs {f['rms_off']:.5f} m ({f['rms_live'] / f['rms_off'] - 1:+.1%}); "
        f"tau TV {np.round(f['tv_live'], 3).tolist()} vs {np.round(f['tv_off'], 3).tolist()} "
        f"(N/s, N/s, N m/s); {f['matched']:.1%} rows matched, {f['cover']:.1%} offline steps "
        f"with a live sample, tracking from sim t {f['t_start']:.2f} s; {draws}stalls: longest "
        f"SITL frame {f['frame_max_ms']:.0f} ms, longest service step {f['step_max_ms']:.0f} ms, "
        f"{f['late_steps']} steps over 2.5 periods; segments {f['segments']}"
    )


@pytest.mark.slow
def test_service_behind_the_estimator_tracks_the_noisy_sitl_as_offline(tmp_path: Path) -> None:
    """SITL in real time with RTK noise + service with the estimator at 50 Hz, 40 s on the
    circle moving with the reference: true-state RMS and tau TV per axis over 10-40 s within
    20 % of the offline runner's on the same scenario with the same noise (docs/sensors.md
    gives the figures)."""
    scen_path, live, truth, output = run_live(tmp_path)
    assert "estimator" in output  # the service says it runs behind the filter
    f = compare(scen_path, live, truth)
    print(report(f))
    assert f["matched"] >= 0.95 and f["cover"] >= 0.95, f
    assert f["noise_rms"] > 0.005  # the SITL published noise: 2 cm on the position
    assert f["t_start"] < 1.0  # the disturbance's phase: the offline plant's clock starts at 0
    failsafes = [line for line in output.splitlines() if "-> failsafe" in line]
    assert len(f["segments"]) == 1, f"a failsafe interrupted tracking: {failsafes}; {report(f)}"
    assert abs(f["rms_live"] / f["rms_off"] - 1.0) <= 0.2, report(f)
    for axis in range(3):
        assert abs(f["tv_live"][axis] / f["tv_off"][axis] - 1.0) <= 0.2, report(f)
