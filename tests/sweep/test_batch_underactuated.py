"""The batch simulator runs the underactuated controllers on the twin-thruster hull (issue 19)
and equals the scalar runner, vessel by vessel, to 1e-9; shaft lag is refused cleanly."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from asvpilot.runlog import COLUMNS
from asvpilot_sim.batch import UnsupportedOptionError, run_batch
from asvpilot_sim.scenario import ScenarioConfig, load_scenario, run_controller

from ..conftest import SCENARIOS

TOL = 1e-9


def _otter(duration: float) -> ScenarioConfig:
    cfg = load_scenario(SCENARIOS / "otter-circle-current.yaml")
    act = dataclasses.replace(
        cfg.actuators, twin=dataclasses.replace(cfg.actuators.twin, tau_n_s=0.0)
    )
    return dataclasses.replace(cfg, duration=duration, actuators=act)


def test_twin_hull_batch_equals_scalar() -> None:
    cfg = _otter(20.0)
    ctls = list(cfg.controllers)
    res = run_batch([cfg] * len(ctls), ctls, trace=range(len(ctls)))
    for i, c in enumerate(ctls):
        log = run_controller(cfg, c)
        assert not log.diverged and not res.diverged[i]
        got = res.traces[i][: log.data.shape[0]]
        assert np.all(np.abs(got - log.data) <= TOL * (1.0 + np.abs(log.data))), c.name
        # and the limits held: both thrusts in range at every step of the batch run
        tau = got[:, [COLUMNS.index("tau_u"), COLUMNS.index("tau_r")]]
        b = cfg.actuators.twin.b
        tp, ts = 0.5 * (tau[:, 0] + tau[:, 1] / b), 0.5 * (tau[:, 0] - tau[:, 1] / b)
        lim = cfg.actuators.twin
        for t in (tp, ts):
            assert t.max() <= lim.thrust_max * (1 + 1e-12)
            assert t.min() >= -lim.thrust_rev * (1 + 1e-12)


def test_twin_hull_with_shaft_lag_is_refused() -> None:
    cfg = load_scenario(SCENARIOS / "otter-circle-current.yaml")
    with pytest.raises(UnsupportedOptionError, match="tau_n_s"):
        run_batch([cfg], [cfg.controllers[0]])
