"""Stream negotiation against stand-in autopilots, in virtual time (issue 21)."""

from __future__ import annotations

import itertools

import pytest

from asvpilot.service.negotiation import StreamNegotiator

WANT = {"LOCAL_POSITION_NED": (32, 50.0), "ATTITUDE": (30, 50.0)}
DENIED, ACCEPTED, UNSUPPORTED = 2, 0, 3


class Autopilot:
    """Answers SET_MESSAGE_INTERVAL like ArduPilot: DENIED above ``limit_hz``; delivers
    min(accepted, ``delivers_hz``)."""

    def __init__(self, limit_hz: float, delivers_hz: float = 1e9, default_hz: float = 1.0):
        self.limit_hz = limit_hz
        self.delivers_hz = delivers_hz
        self.rate = {"LOCAL_POSITION_NED": default_hz, "ATTITUDE": default_hz}
        self.requests: list[tuple[str, float]] = []

    def answer(self, name: str, hz: float) -> int:
        self.requests.append((name, hz))
        if hz > self.limit_hz:
            return DENIED
        self.rate[name] = min(hz, self.delivers_hz)
        return ACCEPTED


def _run(ap: Autopilot, seconds: float, neg: StreamNegotiator) -> list[str]:
    notices: list[str] = []
    t = 0.0
    while t < seconds:
        req, got = neg.poll(t, lambda n: ap.rate[n])
        notices += got
        if req is not None:
            notices += neg.on_ack(t + 0.01, ap.answer(req.name, req.hz))
        t += 0.1
    return notices


def test_a_default_rover_denies_50_hz_and_the_service_settles_on_40_telling_once() -> None:
    ap = Autopilot(limit_hz=40.0)  # SCHED_LOOP_RATE 50: 0.8 x 50
    neg = StreamNegotiator(WANT, min_hz=10.0)
    notices = _run(ap, 60.0, neg)
    assert neg.negotiated_hz("LOCAL_POSITION_NED") == 40.0 and neg.planned_hz() == 40.0
    assert notices == [
        "stream LOCAL_POSITION_NED: 40 Hz (asked 50 Hz; 50 Hz DENIED)",
        "stream ATTITUDE: 40 Hz (asked 50 Hz; 50 Hz DENIED)",
    ]
    # one refusal per stream, then quiet: no stream of requests for 60 s (issue: 236 refused)
    assert sorted(ap.requests) == [
        ("ATTITUDE", 40.0),
        ("ATTITUDE", 50.0),
        ("LOCAL_POSITION_NED", 40.0),
        ("LOCAL_POSITION_NED", 50.0),
    ]
    assert neg.below_minimum() == ""


def test_an_autopilot_that_accepts_50_gets_50_and_no_notice() -> None:
    ap = Autopilot(limit_hz=80.0)
    neg = StreamNegotiator(WANT)
    assert _run(ap, 10.0, neg) == [] and neg.planned_hz() == 50.0
    assert len(ap.requests) == 2


def test_accepted_but_not_delivered_is_asked_again_then_stepped_down() -> None:
    ap = Autopilot(limit_hz=100.0, delivers_hz=20.0)  # says yes to 50, sends 20
    neg = StreamNegotiator({"LOCAL_POSITION_NED": (32, 50.0)}, pose=("LOCAL_POSITION_NED",))
    notices = _run(ap, 30.0, neg)
    rates = [hz for _n, hz in ap.requests]
    assert rates[:3] == [50.0, 50.0, 50.0]  # re-requested what it silently did not deliver
    assert neg.negotiated_hz("LOCAL_POSITION_NED") == 25.0  # 20 Hz >= 0.8 x 25
    assert len(notices) == 1 and "25 Hz (asked 50 Hz" in notices[0]
    assert "50 Hz accepted but 20.0 Hz delivered" in notices[0]


def test_below_the_minimum_the_stream_is_named_and_tracking_is_refused() -> None:
    ap = Autopilot(limit_hz=4.0)
    neg = StreamNegotiator(WANT, min_hz=10.0)
    notices = _run(ap, 60.0, neg)
    assert neg.planned_hz() == 2.0
    why = neg.below_minimum()
    assert why == "stream LOCAL_POSITION_NED at 2 Hz, below the minimum 10 Hz"
    assert sum("below the minimum 10 Hz: not tracking" in n for n in notices) == 2  # once each


def test_unsupported_everywhere_ends_the_ladder() -> None:
    class Never(Autopilot):
        def answer(self, name: str, hz: float) -> int:
            self.requests.append((name, hz))
            return UNSUPPORTED

    ap = Never(limit_hz=0.0, default_hz=0.0)  # and nothing arrives
    neg = StreamNegotiator({"LOCAL_POSITION_NED": (32, 50.0)}, pose=("LOCAL_POSITION_NED",),
                           min_hz=1.0)  # fmt: skip
    notices = _run(ap, 60.0, neg)
    assert len(ap.requests) <= 12  # bounded by the ladder
    assert neg.planned_hz() is None
    assert "refused at every rate" in neg.below_minimum()
    assert any("refused at any rate" in n for n in notices)


def test_no_answer_is_retried_then_stepped_down() -> None:
    neg = StreamNegotiator({"ATTITUDE": (30, 50.0)}, pose=("ATTITUDE",), ack_timeout_s=1.0)
    sent = []
    for k in range(100):  # 10 s, nobody answers, nothing arrives
        req, _ = neg.poll(k * 0.1, lambda _n: 0.0)
        if req is not None:
            sent.append(req.hz)
    assert sent[:4] == [50.0, 50.0, 50.0, 40.0]
    assert all(b <= a for a, b in itertools.pairwise(sent))


@pytest.mark.parametrize("late_ack", [True, False])
def test_an_ack_without_a_request_in_flight_changes_nothing(late_ack: bool) -> None:
    neg = StreamNegotiator(WANT)
    assert neg.on_ack(0.0, DENIED) == []
    assert neg.planned_hz() is None
