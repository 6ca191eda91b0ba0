"""The files ``asvpilot-sim sitl --config FILE`` reads.

A full scenario file (its trajectory, duration and controllers are ignored) or a plant file:
a scenario file without ``duration``, ``trajectory``, ``controllers`` and ``metrics``. Both
may have a ``sitl:`` section. A plant file without ``actuator_limits`` gets the realistic
Cybership II limits [-4, 8] N, +/-4 N, +/-2.5 N m.

This module builds on the scenario schema (:mod:`asvpilot_sim.scenario`), which includes the
``sitl:`` section of :mod:`asvpilot_sim.sitl.config`: the dependency goes one way.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from asvpilot.config import ConfigError, load_dataclass, load_yaml_file
from asvpilot_sim.scenario import ScenarioConfig

__all__ = ["SCENARIO_ONLY", "load_sitl_file"]

SCENARIO_ONLY = ("duration", "trajectory", "metrics")
"""Keys a plant file must not have."""


def load_sitl_file(path: str | Path | None) -> ScenarioConfig:
    """Load a scenario or plant file for the SITL (None: defaults, realistic limits)."""
    if path is None:
        data: Any = {}
        source = "<defaults>"
    else:
        data = load_yaml_file(path)
        source = str(path)
    if isinstance(data, dict) and "controllers" in data:
        return load_dataclass(ScenarioConfig, data, source=source)
    # A plant file: complete it into a scenario with a placeholder trajectory and controller
    # so that every plant key is validated by exactly the scenario schema.
    plant_keys = dict(data) if isinstance(data, dict) else ({} if data is None else data)
    if isinstance(plant_keys, dict):
        for key in SCENARIO_ONLY:
            if key in plant_keys:
                raise ConfigError(
                    source,
                    key,
                    "no such key in a plant file (a scenario file, "
                    "which may have it, also needs 'controllers')",
                )
        # the name shows in the start line ("sitl: NAME: sysid 1, ..."): say which plant
        plant_keys.setdefault("name", Path(path).stem if path is not None else "cybership2")
        plant_keys.setdefault("control_rate_hz", 50.0)
        plant_keys.setdefault(
            "actuator_limits", {"tau_max": [8.0, 4.0, 2.5], "tau_min": [-4.0, -4.0, -2.5]}
        )
        plant_keys.update(
            duration=1.0,
            trajectory={"type": "station_keeping", "position": [0.0, 0.0]},
            controllers=[{"type": "nn"}],
        )
    return load_dataclass(ScenarioConfig, plant_keys, source=source)
