"""Shared test helpers, and how CI's two workers share the suite (below)."""

from __future__ import annotations

import contextlib
import os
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


# --- CI's workers ------------------------------------------------------------------------------
# ``.ci/run`` runs ``pytest -n 2 --dist loadgroup`` (pytest-xdist): every test in one xdist group
# runs on one worker, one after another. A test whose assertions judge timing or tracking
# quality in wall-clock time (a rate, a latency, an RMS against the offline runner, a failsafe
# that must not happen) is REALTIME: all of them are in the group "realtime", so they run one at
# a time as in a serial run, and never beside each other. Every other test (also one that starts
# a SITL, a service, MAVProxy or MAVSDK but asserts a protocol or behaviour: routing, signing,
# identity, handshakes, exit codes, lockstep equivalence, which bounded waits make independent of
# the load) is in its file's group and runs on whichever worker is free, beside the real-time
# ones. The rule, per test, from what it asserts:
#
# - a test marked ``sitl`` (real processes on loopback) is real-time unless its file (or the
#   test) is in LOAD_INDEPENDENT: a new SITL test is serialised until someone decides otherwise;
# - a test without the marker is real-time only if it is in REALTIME.
#
# Two more rules keep the real-time tests as undisturbed as in a serial run: the group
# "realtime" is handed out first (it is the longest: ~10 minutes of live runs one after another,
# so it must not start late), and a worker lowers its CPU priority (``os.nice``) before the
# first test that is not real-time, so the CPU-bound tests beside a live loop yield the CPU to
# it whenever it wakes (a live loop needs ~0.3 of a core, on time; the rest is theirs).

LOAD_INDEPENDENT = frozenset(
    {
        # lockstep: the SITL waits for each setpoint (lockstep_timeout_s 1 s), so the
        # step-by-step equivalence with the offline chain holds at any load
        "tests/service/test_actuators_loop.py",
        "tests/service/test_sitl_loop.py::test_lockstep_service_computes_what_the_core_computes",
        "tests/sitl/test_lockstep.py",
        # exit codes, one-line errors, help: no timing at all
        "tests/service/test_cli_args.py",
        "tests/sitl/test_cli.py",
        "tests/service/test_check.py",
        "tests/service/test_service_safety.py",  # failsafe order and latches, bounded waits
        # protocol against the SITL or the service with bounded waits: routing, signing, GCS
        # identity, real MAVProxy / MAVSDK handshakes, per-client parsers and rates
        "tests/sitl/test_routing.py",
        "tests/sitl/test_signing.py",
        "tests/sitl/test_gcs_identity.py",
        "tests/sitl/test_mavproxy.py",
        "tests/sitl/test_mavsdk.py",
        "tests/sitl/test_gcs.py::test_bad_url_and_busy_port_exit_2",
        "tests/sitl/test_gcs.py::test_tcp_server_link",
        "tests/sitl/test_tcp_clients.py::test_each_tcp_client_has_its_own_parser",
        "tests/service/test_link_trust.py",  # in-process SITL on a virtual clock: a ratio
        # the scripted vehicle: rejections counted, never a rate
        "tests/faults/test_bad_state.py::"
        "test_nan_inf_absurd_and_backwards_state_never_reach_the_thrusters",
        "tests/faults/test_bad_state.py::test_unsigned_state_is_ignored_when_signing_is_on",
    }
)
"""``sitl`` tests (files, or single tests as ``path::name``) whose assertions do not depend on
the load. Still serialised (not listed, on purpose): the live loops (test_sitl_loop's real-time
one, test_default_rover, test_underactuated_loop, test_noisy_sitl, tests/faults/
test_network_faults), the demo (~40 Hz rows), the flood test (50 Hz kept, missed ticks), the
GCS session (stream rates, failsafe within RC_OVERRIDE_TIME), test_ardupilot_like (40 Hz,
ARM refused within the pre-arm period), test_attack (one parameter list per second), and the TCP
clients that come and go while a service tracks (no SITL failsafe, ~50 Hz of setpoints)."""

REALTIME = frozenset(
    {
        # a real Dask cluster (scheduler, two workers: both cores) with a worker killed
        # mid-run: beside a live loop it would take the cores the loop needs on time
        "tests/sweep/test_sweep_cluster.py",
        # service + SITL vehicle in one process in real time: steps per second, a failsafe
        # within about a second
        "tests/faults/test_memory_loop.py",
    }
)
"""Tests without the ``sitl`` marker that judge wall-clock time or take both cores."""

LONG_FILES = (
    "tests/test_scenarios.py",
    "tests/test_underactuated.py",
    "tests/test_realism.py",
    "tests/test_tools.py",
    "tests/sweep/test_bench_sweep.py",
    "tests/test_outofclass.py",
    "tests/sweep/test_tune.py",
    "tests/faults/test_fuzz.py",
)
"""Files that take long for their few tests (the slowest of the last CI's durations): handed
out right after "realtime", so that none of them starts last and runs alone at the end. Order
only: a file missing here or renamed changes nothing but the tail."""

GROUP = "realtime"
NICE = 10
"""How much a worker lowers its priority before its first test that is not real-time."""
BASE_NICE = os.getpriority(os.PRIO_PROCESS, 0)
"""The priority the worker was started with (``nice -n 15 pytest ...`` stays nice 15)."""
REALTIME_KEY = pytest.StashKey[bool]()


def _listed(nodeid: str, names: frozenset[str]) -> bool:
    path, _, rest = nodeid.partition("::")
    name = rest.split("[", 1)[0]
    return path in names or f"{path}::{name}" in names


def is_realtime(item: pytest.Item) -> bool:
    """The rule above, for one collected test."""
    nodeid = item.nodeid
    if item.get_closest_marker("sitl") is not None:
        return not _listed(nodeid, LOAD_INDEPENDENT)
    return _listed(nodeid, REALTIME)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every real-time test in the group "realtime", every other one in its file's group.
    Without xdist the groups mean nothing (a serial run)."""
    for item in items:
        item.stash[REALTIME_KEY] = realtime = is_realtime(item)
        group = GROUP if realtime else item.nodeid.split("::", 1)[0]
        item.add_marker(pytest.mark.xdist_group(group))


def pytest_runtest_setup(item: pytest.Item) -> None:
    """On a CI worker: lower the priority once before the first test that is not real-time
    (its subprocesses inherit it). The group "realtime" is one unit handed out first, so on
    its worker every real-time test runs before any other; should one come later, the
    priority is raised back to the worker's own where the system allows (root, as in CI)."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    low = min(19, BASE_NICE + NICE)
    now = os.getpriority(os.PRIO_PROCESS, 0)
    if not item.stash.get(REALTIME_KEY, False):
        if now < low:
            os.setpriority(os.PRIO_PROCESS, 0, low)
    elif now > BASE_NICE:
        with contextlib.suppress(PermissionError):
            os.setpriority(os.PRIO_PROCESS, 0, BASE_NICE)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """``--dist loadgroup`` with the group "realtime" handed out first, then
    :data:`LONG_FILES` (xdist orders the groups by their number of tests, and these have few
    long ones)."""
    if config.getvalue("dist") != "loadgroup":
        return None
    from xdist.scheduler import LoadGroupScheduling

    class RealtimeFirst(LoadGroupScheduling):
        def _assign_work_unit(self, node: Any) -> None:
            for name in (*reversed(LONG_FILES), GROUP):
                if name in self.workqueue:
                    self.workqueue.move_to_end(name, last=False)
            super()._assign_work_unit(node)

    return RealtimeFirst(config, log)
