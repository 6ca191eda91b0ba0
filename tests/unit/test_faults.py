"""The fault model of the proxy: seeded, and doing what each knob says."""

from __future__ import annotations

import pytest

from asvpilot_sim.faults import FaultConfig, Faults

PKT = bytes.fromhex("fd09000000012a000000000000000000060800040335f1")


def _run(cfg: FaultConfig, seed: int = 1, n: int = 20000) -> tuple[Faults, list]:  # type: ignore[type-arg]
    f = Faults(cfg, seed)
    return f, [f.apply(PKT, k * 0.01) for k in range(n)]


def test_same_seed_same_faults() -> None:
    cfg = FaultConfig(loss=0.2, jitter_ms=50, duplicate=0.05, bitflip=0.05)
    assert _run(cfg, 3)[1] == _run(cfg, 3)[1]
    assert _run(cfg, 3)[1] != _run(cfg, 4)[1]


def test_uniform_loss_rate_and_counters() -> None:
    f, outs = _run(FaultConfig(loss=0.2))
    lost = sum(1 for o in outs if not o)
    assert lost == f.counters.dropped
    assert lost / len(outs) == pytest.approx(0.2, abs=0.01)


def test_bursty_loss_comes_in_runs() -> None:
    _, outs = _run(FaultConfig(burst_enter=0.02, burst_exit=0.2))
    runs, cur = [], 0
    for o in outs:
        if not o:
            cur += 1
        elif cur:
            runs.append(cur)
            cur = 0
    assert sum(runs) / len(runs) == pytest.approx(1 / 0.2, rel=0.15)  # mean burst 1/exit


def test_delay_jitter_duplication_corruption_truncation_outage() -> None:
    f, outs = _run(FaultConfig(delay_ms=10, jitter_ms=50, duplicate=0.1), n=5000)
    delays = [d for o in outs for d, _ in o]
    assert min(delays) >= 0.010 and max(delays) <= 0.060
    assert f.counters.duplicated == sum(1 for o in outs if len(o) == 2) > 300
    f, outs = _run(FaultConfig(bitflip=1.0), n=200)
    for o in outs:
        diff = [a ^ b for a, b in zip(o[0][1], PKT, strict=True)]
        assert sum(bin(x).count("1") for x in diff) == 1  # exactly one bit flipped
    f, outs = _run(FaultConfig(truncate=1.0), n=200)
    assert all(0 < len(o[0][1]) < len(PKT) for o in outs)
    f, outs = _run(FaultConfig(outages=((5.0, 2.0),)), n=1000)
    down = [k for k, o in enumerate(outs) if not o]
    assert down == list(range(500, 700)) and f.counters.dropped_outage == 200
