"""The test harness itself: a service a test leaves running is killed after it."""

from __future__ import annotations

from ..sitl.helpers import free_udp_port
from .helpers import ServiceProc, reap_services


def test_a_service_left_running_is_reaped() -> None:
    # no vehicle ever answers: tracking time never reaches --duration, the process would live on
    svc = ServiceProc(["--connect", f"udpin:127.0.0.1:{free_udp_port()}", "--no-log",
                       "--duration", "1"])  # fmt: skip
    svc.wait_ready()
    assert svc.proc.poll() is None
    assert reap_services() == 1
    assert svc.proc.returncode is not None
    assert reap_services() == 0  # nothing left to reap
