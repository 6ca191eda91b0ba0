"""Robustness sweeps: ``asvpilot-sim sweep SWEEP.yaml --out DIR``.

A sweep file names a base scenario and distributions over its numbers; every run is the
base with the sampled values written in, loaded by the same strict loader as a scenario
file, run once per controller with the batch simulator (:mod:`asvpilot_sim.batch`).

- :mod:`.spec`: the sweep file (distributions, which keys may vary);
- :mod:`.plan`: the spec a task carries and each run built from it alone;
- :mod:`.execute`: tasks on Dask or here, results written as they arrive, resume;
- :mod:`.report`: ``results.parquet``, ``summary.json`` and ``plots/`` from the dataset;
- :mod:`.command`: the ``asvpilot-sim sweep`` command line.

See ``docs/sweep.md``.
"""

from asvpilot_sim.sweep.execute import SweepReport, run_sweep, run_task
from asvpilot_sim.sweep.plan import Run, SweepSpec, build_runs, plan_sweep, scenario_document
from asvpilot_sim.sweep.spec import Distribution, SweepConfig, load_sweep

__all__ = [
    "Distribution",
    "Run",
    "SweepConfig",
    "SweepReport",
    "SweepSpec",
    "build_runs",
    "chunk_inputs",
    "load_sweep",
    "plan_sweep",
    "run_sweep",
    "run_task",
    "scenario_document",
]


def chunk_inputs(spec: SweepSpec, a: int, b: int) -> tuple[list, list, list]:  # type: ignore[type-arg]
    """Runs ``a`` to ``b - 1`` as batch inputs, controller by controller (scenarios,
    controllers, runs), for benchmarks and tests that call :func:`run_batch` directly."""
    built = [x for x in build_runs(spec, a, b) if not x[3]]
    scen, ctls, runs = [], [], []
    for j in range(len(spec.controllers)):
        for run, s, cs, _ in built:
            scen.append(s)
            ctls.append(cs[j])  # type: ignore[index]
            runs.append(run)
    return scen, ctls, runs
