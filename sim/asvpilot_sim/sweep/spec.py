"""The sweep file: what is sampled, over which base scenario (``docs/sweep.md``)."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np

from asvpilot.config import Ctx, load_dataclass, load_yaml_file, param, split_key
from asvpilot.control.factory import ControllerConfig
from asvpilot_sim.scenario import ScenarioConfig

__all__ = ["DERIVED", "FIXED_KEYS", "MAX_SAMPLES", "Distribution", "SweepConfig", "load_sweep"]

MAX_SAMPLES = 1_000_000
#: Scenario keys every run of a batch shares: sweeping them would split the batch.
FIXED_KEYS = (
    "name",
    "description",
    "duration",
    "control_rate_hz",
    "physics_rate_hz",
    "stiffness_guard",
    "metrics",
    "sitl",
    "controllers",
)
#: Parameters that are not a scenario key: (meaning, unit).
DERIVED = {
    "current.speed": ("water speed (with current.direction: velocity_ned)", "m/s"),
    "current.direction": ("direction the water flows to, NED", "rad"),
    "initial.distance": ("start this far from the base initial position", "m"),
    "initial.bearing": ("... in this direction, NED (default 0)", "rad"),
    "disturbance.scale": ("factor on every disturbance's scale / bound / tau_d", ""),
    "disturbance.seed": ("seed of every random disturbance", ""),
}
_KINDS = ("uniform", "normal", "choice", "grid")


@dataclass(frozen=True)
class Distribution:
    """One swept parameter: ``uniform [lo, hi]``, ``normal [mean, std]``, ``choice`` or
    ``grid`` (a list of values; grid values are crossed with every sample)."""

    key: str
    kind: str
    values: tuple[Any, ...]

    def draw(self, rng: np.random.Generator) -> Any:
        if self.kind == "uniform":
            return float(rng.uniform(self.values[0], self.values[1]))
        if self.kind == "normal":
            return float(rng.normal(self.values[0], self.values[1]))
        return self.values[int(rng.integers(len(self.values)))]

    def column_type(self) -> str:
        """Arrow type of its ``in.`` column: ``float64``, ``int64``, ``bool`` or ``string``."""
        if self.kind in ("uniform", "normal"):
            return "float64"
        vals = self.values
        if all(isinstance(v, bool) for v in vals):
            return "bool"
        if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
            return "int64"
        if all(_number(v) for v in vals):
            return "float64"
        return "string"


def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _parameters(value: Any, ctx: Ctx) -> tuple[Distribution, ...]:
    if not isinstance(value, dict) or not value:
        ctx.fail("a mapping of scenario key to distribution ({uniform|normal|choice|grid: ...})")
    out = []
    for key, spec in value.items():
        sub = ctx.child(str(key))
        check_key(str(key), sub)
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in _KINDS:
            sub.fail("a mapping with one of " + ", ".join(_KINDS), spec)
        kind, vals = next(iter(spec.items()))
        s2 = sub.child(kind)
        if kind in ("uniform", "normal"):
            if not isinstance(vals, list) or len(vals) != 2 or not all(map(_number, vals)):
                s2.fail(
                    "a list of 2 finite numbers"
                    + (" [lo, hi]" if kind == "uniform" else " [mean, std]"),
                    vals,
                )
            if kind == "uniform" and not vals[0] <= vals[1]:
                s2.fail("[lo, hi] with lo <= hi", vals)
            if kind == "normal" and not vals[1] >= 0:
                s2.fail("[mean, std] with std >= 0", vals)
            out.append(Distribution(str(key), kind, (float(vals[0]), float(vals[1]))))
        else:
            if not isinstance(vals, list) or not vals:
                s2.fail("a non-empty list of values", vals)
            for i, v in enumerate(vals):
                if not (_number(v) or isinstance(v, str | bool)):
                    s2.child(i).fail("a finite number, string or true/false", v)
            out.append(Distribution(str(key), kind, tuple(vals)))
    return tuple(out)


def check_key(key: str, ctx: Ctx) -> None:
    """A parameter key: derived, ``controllers.NAME.FIELD...`` or a scenario key path that
    may vary between the runs of a batch (the key's existence is checked when planning)."""
    if key in DERIVED:
        return
    try:
        tokens = split_key(key)
    except ValueError:
        ctx.fail(
            "a scenario key path like plant.mass_scale, initial.eta[2] or controllers.NAME.K_c[0]"
        )
    head = tokens[0]
    if head == "controllers":
        if len(tokens) < 3 or tokens[1].startswith("[") or tokens[2].startswith("["):
            ctx.fail("controllers.NAME.FIELD (a controller is picked by its name)")
        if tokens[2] in ("type", "name"):
            ctx.fail("a controller number (type and name cannot be swept)")
        return
    if head in FIXED_KEYS:
        ctx.fail(f"a key that may vary between runs ({head} is shared by every run of a batch)")
    if tokens[-1] == "type":
        ctx.fail("a number (a 'type' changes the structure of a run and cannot be swept)")


@dataclass(frozen=True, kw_only=True)
class SweepConfig:
    """A robustness sweep over a base scenario."""

    name: str = param(doc="sweep name")
    description: str = param("", doc="free text")
    base: str = param(doc="base scenario file, relative to the sweep file")
    samples: int = param(100, ge=1, le=MAX_SAMPLES, doc="random samples (--n overrides)")
    seed: int = param(0, ge=0, doc="seed: same seed, same samples")
    chunk_size: int = param(
        0,
        ge=0,
        le=100_000,
        doc="runs per task, each with every controller; 0 = from the cluster's threads",
    )
    controllers: tuple[ControllerConfig, ...] | None = param(
        None, doc="controllers to compare (default: the base scenario's)"
    )
    parameters: tuple[Distribution, ...] = param(
        parse=_parameters,
        type_doc="mapping of scenario key to {uniform, normal, choice or grid: values}",
        doc="distributions over the base scenario's numbers",
    )


def load_sweep(path: str) -> tuple[SweepConfig, dict[str, Any]]:
    """Load and validate a sweep file (errors name the file and the key); also its raw
    mapping (the controller entries are patched from it)."""
    data = load_yaml_file(path)
    cfg = load_dataclass(SweepConfig, data, source=str(path))
    return cfg, data


def unit_of(key: str) -> str:
    """Unit of a parameter (from the config classes' metadata; '' when it has none)."""
    if key in DERIVED:
        return DERIVED[key][1]
    tokens = [t for t in split_key(key) if not t.startswith("[")]
    if tokens[0] == "controllers":
        return ""  # depends on the controller's type: see docs/config.md
    cls: Any = ScenarioConfig
    unit = ""
    for tok in tokens:
        if cls is None or not dataclasses.is_dataclass(cls):
            return unit
        f = next((f for f in dataclasses.fields(cls) if f.name == tok), None)
        if f is None:
            return ""
        unit = str(f.metadata.get("unit", ""))
        tp = typing.get_type_hints(cls)[tok]
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        cls = tp if dataclasses.is_dataclass(tp) else (args[0] if len(args) == 1 else None)
    return unit
