"""A hole in the vehicle's pose stream (the vehicle goes on, its messages do not come) against
a jump of its clock, in virtual time.

The live noisy-SITL test lost 27-47 % of its RMS in runs where the SITL stalled ~100 ms
(docs/sensors.md, "Live against offline"). A stall of the SITL is a hole in its streams:
the plant goes on under the held force, the next pose's ``time_boot_ms`` is 100+ ms later,
more than ``control.max_gap_periods`` periods: a controller gap. Two things made each such
gap cost far more than 100 ms of held force:

- the on_state trajectory clock skipped the gap (it is there for a jump of the vehicle's
  clock): after a hole the reference ran behind the vehicle's time by the hole, ~4 cm along
  the track at 0.5 m/s;
- the Kalman filter started again from one raw noisy measurement (a kick in tau).

The closed loop below (the service's core, a plant, the scenario's sensor model) measures it
deterministically: its ten 100 ms holes in 20 s cost +202 % RMS and 3.3-4x the tau TV before
the fix, +3.2 % and within 2.3 % after.
"""

from __future__ import annotations

import dataclasses
import itertools
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.frames import body_to_earth
from asvpilot.link.setpoint import denormalise
from asvpilot.metrics import error_norm
from asvpilot.runlog import SEGMENT_COLUMNS
from asvpilot.service.core import BridgeCore
from asvpilot.service.tracking import VehicleClock
from asvpilot_sim.scenario import build_plant, load_scenario
from asvpilot_sim.sensors import SensorModel

from .test_noisy_sitl import _scenario
from .virtual import Script, config, drive, heartbeat, make

FORCE_MAX = (8.0, 4.0, 2.5)


def test_the_trajectory_clock_runs_over_a_hole_and_skips_a_jump() -> None:
    """A hole: stamps and receive times both move on by 120 ms; the trajectory time is the
    vehicle's time since the start. A jump: the stamps move on by 3 h in 20 ms of receive
    time; the trajectory time moves by the 20 ms."""
    clock = VehicleClock(0.02)
    clock.start(0.0, 5000)
    for k in range(10):
        clock.advance(0.02 * k, 5000 + 20 * k, 0.1)
    dt, t = clock.advance(0.18 + 0.12, 5000 + 180 + 120, 0.1)
    assert dt == pytest.approx(0.12)
    assert t == pytest.approx(0.30)  # not 0.20: the vehicle went on for those 120 ms
    assert not clock.jumped
    dt, t = clock.advance(0.32, 5000 + 320 + 3 * 3600 * 1000, 0.1)
    assert dt > 3 * 3600 and clock.jumped
    assert t == pytest.approx(0.32)


def test_a_hole_in_the_pose_stream_keeps_the_trajectory_on_the_vehicles_time() -> None:
    run = make(config(control={"schedule": "on_state"}))
    script = Script(pose=(-5.0, -7.0, 0.78), silent=lambda t: 2.0 <= t < 2.12)
    drive(run, script, 0.0, 3.0)
    assert run.core.tracker.gaps == 1  # 140 ms between poses > 5 periods
    ts = [r[0] for r in run.rows]
    steps = [b - a for a, b in itertools.pairwise(ts)]
    # the hole (120 ms silent, 140-160 ms between the poses on either side of it) is in the
    # trajectory time; skipped it would leave one step of 20-40 ms
    assert 0.14 - 1e-6 <= max(steps) <= 0.16 + 1e-6


# --------------------------------------------------------------------------- the closed loop


def _f32(x: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


Windows = Sequence[tuple[float, float]]


def _closed_loop(
    tmp: Path,
    holes: Windows,
    duration: float,
    stalls: Windows = (),  # type: ignore[assignment]
) -> tuple[Any, ...]:
    """The service's core (on_state, the estimator, the NN) against realism-circle-rtk's plant
    and sensor model (the live test's scenario: on the circle, moving with the reference), 2 ms
    frames of virtual time, the pose pair at 50 Hz on a fixed grid (so that a hole does not
    change which noise is published), the setpoint applied from the frame it is sent in.
    ``holes``: (start, length) of vehicle time without pose messages; ``stalls``: of the
    service not running (what the vehicle sends queues and is handled at the end of the
    stall, at once). Returns (true-state RMS, tau TV per axis, gaps) over ``duration / 4`` to
    ``duration``."""
    path, _data = _scenario(tmp)  # the live test's: on the circle, moving with the reference
    scen = load_scenario(path)
    scen = dataclasses.replace(
        scen,
        duration=duration,
        metrics=dataclasses.replace(scen.metrics, ss_window=(duration / 4, duration)),
    )
    assert scen.sensors is not None
    cfg = config(
        control={
            "rate_hz": 50.0,
            "schedule": "on_state",
            "controller": scen.controllers[0],
            "sensors": scen.sensors,
        },
        encoder={"type": "actuator_control", "force_max": FORCE_MAX},
        duration=duration,  # type: ignore[arg-type]
    )
    rows: list[tuple[float, ...]] = []
    core = BridgeCore(cfg, log=lambda _s: None, started=0.0)
    core.tracker.on_row = rows.append
    slots = cfg.encoder.actuator_slots
    plant = build_plant(scen)
    frame = 0.002
    sensors = SensorModel(scen.sensors, frame)
    tau = (0.0, 0.0, 0.0)
    truth: dict[tuple[float, float], tuple[float, float, float]] = {}
    next_pose = next_hb = next_tick = 0.0
    queued: list[Any] = []
    for k in range(round((duration + 0.5) / frame)):
        t = k * frame
        seen = sensors.measure(plant.eta, plant.nu, t)  # every frame: the same draws
        quiet = any(a <= t < a + n for a, n in holes)
        msgs: list[Any] = []
        if t + 1e-9 >= next_hb:
            next_hb += 1.0
            msgs.append(heartbeat())
        if t + 1e-9 >= next_pose:
            next_pose += 0.02
            if not quiet:
                (x, y, psi), (u, v, r) = seen
                vn, ve = body_to_earth(psi, u, v)
                ms = round(t * 1000)
                truth[(_f32(x), _f32(y))] = (plant.x, plant.y, plant.psi)
                msgs.append(mavlink.MAVLink_local_position_ned_message(ms, x, y, 0, vn, ve, 0))
                msgs.append(mavlink.MAVLink_attitude_message(ms, 0, 0, psi, 0, 0, r))
        queued += msgs
        if any(a <= t < a + n for a, n in stalls):
            plant.advance(tau, frame)
            continue
        outs = [core.on_message(m, t) for m in queued]
        queued = []
        if t + 1e-9 >= next_tick:
            next_tick += 0.05
            outs.append(core.tick(t))
        for out in outs:
            for m in out.messages:
                if m.get_type() == "SET_ACTUATOR_CONTROL_TARGET":
                    c = m.controls
                    tau = denormalise((c[slots.surge], c[slots.sway], c[slots.yaw]), FORCE_MAX)
        plant.advance(tau, frame)
    live = np.array(rows)
    col = SEGMENT_COLUMNS.index
    assert set(live[:, col("segment")].tolist()) == {1.0}
    tr = np.array([truth[(_f32(r[col("x")]), _f32(r[col("y")]))] for r in rows])
    ep = np.angle(np.exp(1j * (tr[:, 2] - live[:, col("psi_d")])))
    en = error_norm(tr[:, 0] - live[:, col("x_d")], tr[:, 1] - live[:, col("y_d")], ep)
    t_row = live[:, col("t")]
    sel = t_row >= duration / 4
    tau_rows = live[sel][:, [col(c) for c in ("tau_u", "tau_v", "tau_r")]]
    tv = np.abs(np.diff(tau_rows, axis=0)).sum(axis=0) / (t_row[sel][-1] - t_row[sel][0])
    return float(np.sqrt(np.mean(en[sel] ** 2))), tv, core.tracker.gaps


@pytest.mark.slow
def test_holes_in_the_pose_stream_cost_what_the_held_force_costs(tmp_path: Path) -> None:
    """Ten 100 ms holes (each a controller gap at 50 Hz) in 15 s of tracking: the true-state
    RMS and every tau TV within 5 % of the same run without holes (the same noise draws)."""
    duration = 20.0
    holes = [(6.0 + 1.4 * i, 0.1) for i in range(10)]
    rms0, tv0, gaps0 = _closed_loop(tmp_path, [], duration)
    rms, tv, gaps = _closed_loop(tmp_path, holes, duration)
    assert gaps0 == 0 and gaps == len(holes)
    assert abs(rms / rms0 - 1.0) <= 0.05, (rms, rms0)
    for axis in range(3):
        assert abs(tv[axis] / tv0[axis] - 1.0) <= 0.05, (axis, tv, tv0)


@pytest.mark.slow
def test_stalls_of_the_service_cost_what_the_held_force_costs(tmp_path: Path) -> None:
    """Ten 100 ms stalls of the service (the vehicle's poses queue and are stepped in a burst
    on their own stamps): the same figures within 5 % of the run without."""
    duration = 20.0
    stalls = [(6.0 + 1.4 * i, 0.1) for i in range(10)]
    rms0, tv0, _ = _closed_loop(tmp_path, [], duration)
    rms, tv, gaps = _closed_loop(tmp_path, [], duration, stalls)
    assert gaps == 0
    assert abs(rms / rms0 - 1.0) <= 0.05, (rms, rms0)
    for axis in range(3):
        assert abs(tv[axis] / tv0[axis] - 1.0) <= 0.05, (axis, tv, tv0)
