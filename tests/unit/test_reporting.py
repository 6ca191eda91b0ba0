"""Log hygiene and STATUSTEXT chunks (issue 21), in virtual time."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot.service.messages import statustext as statustext_chunks
from asvpilot.service.reporting import ReasonReporter, cause_key


def test_a_reason_whose_numbers_change_every_tick_is_one_line_plus_summaries() -> None:
    rep = ReasonReporter(summary_s=10.0)
    lines = []
    for k in range(45 * 50):  # 45 s without the vehicle at 50 Hz: the 554 lines
        t = k / 50
        line = rep.update(t, "waiting-for-vehicle", f"vehicle heartbeat lost ({3.0 + t:.1f} s)")
        if line:
            lines.append(line)
    assert len(lines) == 3  # the first, then summaries at 10 s and 30 s (doubling)
    assert lines[0] == "waiting-for-vehicle: vehicle heartbeat lost (3.0 s)"
    assert "(for 10 s, seen 501 times)" in lines[1]
    assert "(for 30 s, seen 1501 times)" in lines[2]


def test_summaries_of_a_long_cause_are_capped_at_a_minute() -> None:
    rep = ReasonReporter()
    said = [t for t in range(3600) if rep.update(float(t), "failsafe", f"pose stale ({t} s)")]
    assert said[:5] == [0, 10, 30, 70, 130] and said[5] - said[4] == 60
    assert len(said) < 70  # an hour: about one a minute, not 360


def test_a_state_change_with_the_same_cause_continues_it() -> None:
    rep = ReasonReporter()
    assert rep.update(0.0, "failsafe", "vehicle heartbeat lost (3.0 s)")
    rep.transition(27.0, "vehicle lost: vehicle heartbeat lost (30.0 s)")
    assert rep.update(27.02, "waiting-for-vehicle", "vehicle heartbeat lost (30.0 s)") is None


def test_a_new_cause_is_said_at_once() -> None:
    rep = ReasonReporter()
    assert rep.update(0.0, "failsafe", "pose stale (0.52 s)") is not None
    assert rep.update(0.02, "failsafe", "pose stale (0.54 s)") is None
    assert rep.update(0.04, "failsafe", "vehicle disarmed") == "failsafe: vehicle disarmed"
    assert cause_key("pose stale (0.52 s)") == cause_key("pose stale (12 s)")


def _roundtrip(msgs: list[object]) -> list[object]:
    tx, rx = MavCodec(sysid=1, compid=191), MavCodec(sysid=255, compid=190)
    out = []
    for m in msgs:
        out += rx.feed(tx.pack(m))
    return out


def test_short_text_is_one_statustext_and_long_text_mavlink2_chunks() -> None:
    (one,) = _roundtrip(statustext_chunks(mavlink.MAV_SEVERITY_INFO, "asvpilot ok", 7))
    assert one.text == "asvpilot ok" and one.chunk_seq == 0
    text = "asvpilot tracking: vehicle armed and ready; stream ATTITUDE at 40 Hz (asked 50)"
    got = _roundtrip(statustext_chunks(mavlink.MAV_SEVERITY_INFO, text, 9))
    assert [m.chunk_seq for m in got] == [0, 1] and {m.id for m in got} == {9}
    assert "".join(m.text for m in got) == text  # nothing lost past 50 characters
    exact = "x" * 100  # a full last chunk: an empty one says the text ended
    got = _roundtrip(statustext_chunks(mavlink.MAV_SEVERITY_INFO, exact, 3))
    assert [len(m.text) for m in got] == [50, 50, 0]
