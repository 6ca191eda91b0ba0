"""Link layer: connection strings, codec counters and signing, setpoint mapping."""

from __future__ import annotations

import os
import random

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec, SigningKeyError, load_signing_key
from asvpilot.link.setpoint import denormalise, norm_from_pwm, normalise, pwm_from_norm
from asvpilot.link.url import LinkUrl, LinkUrlError, parse_link_url


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("udp:127.0.0.1:14550", LinkUrl("udpin", "127.0.0.1", 14550)),
        ("udpin:0.0.0.0:14550", LinkUrl("udpin", "0.0.0.0", 14550)),
        ("udpout:127.0.0.1:14550", LinkUrl("udpout", "127.0.0.1", 14550)),
        ("tcp:localhost:5760", LinkUrl("tcp", "localhost", 5760)),
        ("tcpin:127.0.0.1:5760", LinkUrl("tcpin", "127.0.0.1", 5760)),
        ("udpin:[::1]:14550", LinkUrl("udpin", "::1", 14550)),
        ("/dev/ttyUSB0", LinkUrl("serial", device="/dev/ttyUSB0", baud=57600)),
        ("/dev/ttyAMA0:921600", LinkUrl("serial", device="/dev/ttyAMA0", baud=921600)),
        ("/dev/ttyACM0,115200", LinkUrl("serial", device="/dev/ttyACM0", baud=115200)),
        ("serial:/dev/ttyS1:57600", LinkUrl("serial", device="/dev/ttyS1", baud=57600)),
    ],
)
def test_parse_link_url(text: str, want: LinkUrl) -> None:
    assert parse_link_url(text) == want


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("", "empty"),
        ("udp:127.0.0.1", "HOST:PORT"),
        ("udp:127.0.0.1:0", "outside 1-65535"),
        ("udp:127.0.0.1:70000", "outside 1-65535"),
        ("udp:127.0.0.1:abc", "not a number"),
        ("http://x:80", "unknown scheme"),
        ("udp::14550", "host is empty"),
        ("/dev/ttyUSB0:fast", "baud rate"),
        ("14550", "expected SCHEME"),
    ],
)
def test_bad_link_urls(text: str, msg: str) -> None:
    with pytest.raises(LinkUrlError, match=msg):
        parse_link_url(text)


def _hb() -> mavlink.MAVLink_heartbeat_message:
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)


def test_codec_round_trip_and_loss_count() -> None:
    tx, rx = MavCodec(sysid=7, compid=42), MavCodec(sysid=1, compid=1)
    packets = [tx.pack(_hb()) for _ in range(10)]
    got = rx.feed(b"".join(packets[:3] + packets[5:]))  # two lost in the middle
    assert len(got) == 8
    assert got[0].get_srcSystem() == 7 and got[0].get_srcComponent() == 42
    assert rx.counters.rx_lost == 2 and rx.counters.rx_malformed == 0
    assert tx.counters.tx_packets == 10


def test_codec_counts_and_drops_malformed() -> None:
    tx, rx = MavCodec(sysid=7, compid=42), MavCodec(sysid=1, compid=1)
    good = tx.pack(_hb())
    corrupt = bytearray(good)
    corrupt[12] ^= 0xFF  # payload byte: CRC fails
    noisy = bytes(corrupt) + b"\x00garbage\xfd\x01" + tx.pack(_hb())
    got = rx.feed(noisy, datagram=True)
    assert [m.get_type() for m in got] == ["HEARTBEAT"]
    assert rx.counters.rx_malformed >= 2
    # on a byte stream the good packet behind the false start comes out once bytes follow
    stream = MavCodec(sysid=1, compid=1)
    got = stream.feed(noisy) + stream.feed(tx.pack(_hb()))
    assert [m.get_type() for m in got] == ["HEARTBEAT", "HEARTBEAT"]


@pytest.mark.parametrize("datagram", [False, True])
def test_boot_text_is_counted_apart_from_corrupted_frames(datagram: bool) -> None:
    """ArduPilot writes "Init Gyro**" and a newline on its MAVLink port while the gyros
    initialise: plain text, not corruption (issue 21)."""
    tx, rx = MavCodec(sysid=1, compid=1), MavCodec(sysid=255, compid=191)
    hb = tx.pack(_hb())
    got = []
    for chunk in (b"Init Gyro**", b"\n", hb, b"Ready to drive.\r\n" + tx.pack(_hb())):
        got += rx.feed(chunk, datagram=datagram)
    assert [m.get_type() for m in got] == ["HEARTBEAT", "HEARTBEAT"]
    c = rx.counters
    assert (c.rx_malformed, c.rx_text) == (0, 3)
    assert c.rx_text_bytes == len(b"Init Gyro**\nReady to drive.\r\n")
    assert c.last_text == "Ready to drive."
    # a corrupted frame is still malformed, and binary junk is not text
    bad = bytearray(tx.pack(_hb()))
    bad[12] ^= 0xFF
    rx.feed(bytes(bad) + b"\x00\x81\x02" + tx.pack(_hb()), datagram=datagram)
    assert c.rx_malformed >= 2 and c.rx_text == 3


def test_plain_text_kept_for_display_is_bounded() -> None:
    rx = MavCodec(sysid=255, compid=191)
    rx.feed(b"A" * 5000 + b"\n")
    assert rx.counters.rx_text == 1 and len(rx.counters.last_text) == 40


@given(st.binary(max_size=600))
def test_codec_never_raises_on_random_bytes(data: bytes) -> None:
    rx = MavCodec(sysid=1, compid=1)
    for m in rx.feed(data):
        assert m.get_type() != "BAD_DATA"


def test_signing_rejects_forged_and_replayed_and_survives_forgery() -> None:
    key = os.urandom(32)
    legit = MavCodec(sysid=255, compid=190, key=key)
    forger = MavCodec(sysid=255, compid=190, key=os.urandom(32))
    forger.mav.signing.timestamp = legit.mav.signing.timestamp + 10**9  # far in the future
    rx = MavCodec(sysid=1, compid=1, key=key)
    forged = rx.feed(forger.pack(_hb()))
    assert len(forged) == 1 and not forged[0].get_signed()
    first = legit.pack(_hb())
    ok = rx.feed(first)
    assert ok[0].get_signed()  # the forgery did not lock the real sender out
    replay = rx.feed(first)
    assert not replay[0].get_signed()
    unsigned = rx.feed(MavCodec(sysid=255, compid=190).pack(_hb()))
    assert not unsigned[0].get_signed()


def test_signing_key_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    raw = os.urandom(32)
    (tmp_path / "k.bin").write_bytes(raw)
    (tmp_path / "k.hex").write_text(raw.hex())
    (tmp_path / "bad").write_text("nope")
    assert load_signing_key(tmp_path / "k.bin") == raw
    assert load_signing_key(tmp_path / "k.hex") == raw
    with pytest.raises(SigningKeyError, match="32 raw bytes") as info:
        load_signing_key(tmp_path / "bad")
    assert "nope" not in str(info.value)
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_signing_key(tmp_path / "missing")


@given(st.floats(-1.0, 1.0))
def test_pwm_round_trip_within_quantisation(u: float) -> None:
    pwm = pwm_from_norm(u)
    assert 1000 <= pwm <= 2000
    assert abs(norm_from_pwm(pwm) - u) <= 1.0 / 1000 + 1e-12


def test_normalise_saturates_and_rejects_non_finite() -> None:
    fmax = (8.0, 4.0, 2.5)
    assert normalise((4.0, -8.0, float("nan")), fmax) == (0.5, -1.0, 0.0)
    assert denormalise((0.5, -2.0, 1.0), fmax) == (4.0, -4.0, 2.5)
    rng = random.Random(1)
    for _ in range(100):
        tau = (rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(-5, 5))
        back = denormalise(normalise(tau, fmax), fmax)
        for b, t, f in zip(back, tau, fmax, strict=True):
            assert b == pytest.approx(max(-f, min(f, t)))


@given(st.lists(st.integers(0, 2000), max_size=300), st.integers(0, 10**6))
def test_seq_tracker_counts_exactly_what_was_dropped(drops: list[int], seed: int) -> None:
    """Send 2000 sequence numbers (mod 256) with some dropped and the rest shuffled locally
    (by at most 20 places): the tracker reports exactly the drops between the first and the
    last number received."""
    from asvpilot.link.codec import SeqTracker

    rng = random.Random(seed)
    drop = set(drops)
    kept = [k for k in range(2000) if k not in drop]
    if not kept:
        return
    # local reordering: sort by index plus a bounded random offset (the first stays first)
    order = [kept[0], *sorted(kept[1:], key=lambda k: k + rng.uniform(0, 20))]
    tr = SeqTracker(window=64)
    for k in order:
        tr.add(k % 256)
    assert tr.total == len({k for k in drop if kept[0] < k < kept[-1]})
    assert tr.duplicates == 0
