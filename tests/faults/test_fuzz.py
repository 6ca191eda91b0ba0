"""Fuzzing the receive paths (fast version; the long one: python -m tools.fuzz --n 1000000)."""

from __future__ import annotations

from tools.fuzz import fuzz


def test_receive_paths_survive_100k_random_and_mutated_inputs() -> None:
    res = fuzz(100_000, seed=12345)
    # nothing escaped (fuzz raises on any exception or on a non-finite / out-of-range output)
    assert res["service"]["handler_errors"] == 0
    # the inputs really exercised both parsers and their handlers
    assert res["service"]["rx_packets"] > 50_000 and res["service"]["malformed"] > 50_000
    assert res["sitl"]["rejected"] > 1_000 and res["service"]["rejected"] > 1_000
    assert res["setpoints_checked"] > 500
