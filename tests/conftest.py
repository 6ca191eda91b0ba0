"""Shared test helpers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

# Property tests judge behaviour, not speed: Hypothesis's per-example deadline (200 ms) is a
# timing threshold, and it failed runs on a loaded machine (test_kinematic, test_link).
settings.register_profile("asvpilot", deadline=None)
settings.load_profile("asvpilot")

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "config" / "scenarios"


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture(autouse=True)
def _reap_services() -> Any:
    """After every test, kill the ``asvpilot`` processes it started and did not stop (a test
    that failed before its ``stop()`` would otherwise leave one running for good)."""
    yield
    from tests.service.helpers import reap_services

    reap_services()


REALTIME_FILES = frozenset({"test_sweep_cluster.py", "test_memory_loop.py"})
"""Files that start real processes and judge them in wall-clock time without the ``sitl``
marker (a real Dask cluster with a worker killed mid-run; the service's memory over a run)."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist's ``--dist loadgroup`` (``.ci/run``): every test that runs real
    processes in real time (``sitl`` marker, :data:`REALTIME_FILES`) is in one group, so such
    tests run one at a time on one worker as in a serial run, while the other worker runs the
    CPU-bound rest; every other file is its own group (a module-scoped fixture is computed
    once). Without xdist the marker means nothing."""
    for item in items:
        path = Path(str(item.fspath))
        realtime = item.get_closest_marker("sitl") is not None or path.name in REALTIME_FILES
        group = "realtime" if realtime else str(path.relative_to(ROOT))
        item.add_marker(pytest.mark.xdist_group(group))
