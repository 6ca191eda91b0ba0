"""One MAVLink 2 codec per link: pack, parse with counters, optional signing.

pymavlink's :class:`MAVLink` object holds sequence numbers, parser state and signing state,
so each socket gets its own. Parsing is robust: bytes that are not a valid packet (bad CRC,
unknown message, truncated, garbage) are counted as malformed and dropped, never raised.
Lost packets are counted per (sysid, compid) from sequence numbers by :class:`SeqTracker`
(reordering within 64 packets is not loss; duplicates are counted apart).

Signing (MAVLink 2): a 32-byte secret key; outgoing packets are signed, incoming signatures
are checked by pymavlink (including its replay protection: timestamps must increase per
(link id, sysid, compid)). Unsigned or badly signed packets still reach the caller with
``msg.get_signed() == False`` so that the caller can apply its own policy and count them;
the key itself is never logged or shown.
"""

from __future__ import annotations

import hashlib
import hmac
import stat
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.config import NotRegularFileError, read_regular_file

__all__ = ["LinkCounters", "MavCodec", "SigningKeyError", "load_signing_key", "mavlink"]

MAX_SEQ_PEERS = 32
"""Sequence trackers kept (least recently heard dropped first)."""

# Signing timestamps count 10 us since 2015-01-01 00:00:00 UTC.
_SIGNING_EPOCH = 1420070400


class SigningKeyError(ValueError):
    """A signing key file that cannot be used (the message never contains the key)."""


def load_signing_key(path: str | Path, *, warn: Callable[[str], None] | None = None) -> bytes:
    """Read a 32-byte MAVLink 2 signing key: 32 raw bytes, or 64 hex digits in a text file.

    Only a regular file is read, and at most 130 bytes of it (:func:`read_regular_file`: a
    FIFO cannot hang us, ``/dev/zero`` is never read). A key file that its group or others
    may access gets a warning through ``warn`` (default: a line on stderr). Errors name the
    path and what was expected, never the key.
    """
    p = Path(path)
    try:
        data, st = read_regular_file(p, _KEY_FILE_MAX_BYTES)
    except NotRegularFileError:
        raise SigningKeyError(
            f"{p}: signing key: expected a regular file with 32 raw bytes or 64 hex digits"
        ) from None
    except OSError as exc:
        raise SigningKeyError(f"{p}: cannot read signing key ({exc.strerror})") from None
    key: bytes | None = None
    if len(data) == 32:
        key = data
    elif len(data) <= _KEY_FILE_MAX_BYTES:
        text = data.decode("ascii", errors="replace").strip()
        if len(text) == 64:
            try:
                key = bytes.fromhex(text)
            except ValueError:
                key = None
    if key is None:
        size = f"{len(data)} bytes" if len(data) <= _KEY_FILE_MAX_BYTES else "a larger file"
        raise SigningKeyError(
            f"{p}: signing key: expected 32 raw bytes or 64 hex digits, got {size}"
        )
    mode = st.st_mode
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        (warn or _warn_stderr)(
            f"warning: {p}: signing key file is accessible to group/others "
            f"(mode {stat.S_IMODE(mode):04o}); restrict it with chmod 600"
        )
    return key


# 64 hex digits plus generous whitespace / line endings: anything longer is not a key file.
_KEY_FILE_MAX_BYTES = 130


def _warn_stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


#: How much of the latest plain-text run is kept (bounded: the link is hostile).
TEXT_KEEP = 40
_TEXT_BYTES = frozenset(range(0x20, 0x7F)) | {0x09, 0x0A, 0x0D}


def _is_text(data: bytes) -> bool:
    """Printable ASCII (and tab / CR / LF) only: what a console line looks like."""
    return bool(data) and all(b in _TEXT_BYTES for b in data)


@dataclass
class LinkCounters:
    """What crossed one link."""

    rx_bytes: int = 0
    rx_packets: int = 0
    rx_malformed: int = 0
    """Corrupted or impossible frames, and non-text bytes outside frames."""
    rx_text: int = 0
    """Runs of plain printable text between frames (an autopilot's boot messages such as
    ArduPilot's "Init Gyro**"): not corruption, counted apart."""
    rx_text_bytes: int = 0
    last_text: str = ""
    """The latest such run, at most :data:`TEXT_KEEP` characters (for the operator)."""
    rx_lost: int = 0
    tx_packets: int = 0
    tx_bytes: int = 0
    tx_dropped: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def reject(self, reason: str) -> None:
        self.rejected[reason] = self.rejected.get(reason, 0) + 1

    @property
    def rx_rejected(self) -> int:
        return sum(self.rejected.values())


class SeqTracker:
    """Loss from MAVLink sequence numbers, robust to reordering and duplicates.

    Sequence numbers are unwrapped against the highest one seen. :attr:`total` is the
    settled losses (numbers that fell more than ``window`` behind the highest without
    arriving) plus the gaps still open inside the window (a late arrival closes its gap, so
    reordering within the window is not loss). Repeats count as :attr:`duplicates`.
    """

    __slots__ = ("duplicates", "hi", "seen", "settled", "start", "window")

    def __init__(self, window: int = 64) -> None:
        self.window = window
        self.hi = 0
        self.start: int | None = None
        self.seen: set[int] = set()
        self.settled = 0
        self.duplicates = 0

    @property
    def total(self) -> int:
        if self.start is None:
            return 0
        lo = max(self.start, self.hi - self.window)
        return self.settled + (self.hi - lo + 1) - len(self.seen)

    def add(self, seq: int) -> None:
        """Record one received sequence number (0-255)."""
        if self.start is None:
            self.start = self.hi = seq
            self.seen = {seq}
            return
        d = (seq - self.hi) % 256
        s = self.hi + d if d < 128 else self.hi - (256 - d)
        lo = max(self.start, self.hi - self.window)
        if s < lo:
            return  # too late: already settled as lost (or before the stream began)
        if s in self.seen:
            self.duplicates += 1
            return
        self.seen.add(s)
        if s > self.hi:
            self.hi = s
            new_lo = max(self.start, s - self.window)
            for k in range(lo, new_lo):
                if k in self.seen:
                    self.seen.discard(k)
                else:
                    self.settled += 1


class MavCodec:
    """Packs and parses MAVLink 2 for one link, counting what happens.

    Parameters
    ----------
    sysid, compid : int
        Our identity in outgoing packets.
    key : bytes or None
        32-byte signing key; None disables signing.
    link_id : int
        Signing link id of outgoing packets.
    """

    def __init__(
        self, *, sysid: int, compid: int, key: bytes | None = None, link_id: int = 0
    ) -> None:
        if not (0 < sysid < 256 and 0 <= compid < 256):
            raise ValueError(f"sysid must be 1-255 and compid 0-255, got {sysid}, {compid}")
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.counters = LinkCounters()
        self._seq: dict[tuple[int, int], SeqTracker] = {}
        self.signing = key is not None
        if key is not None:
            if len(key) != 32:
                raise ValueError("a MAVLink 2 signing key has 32 bytes")
            s = self.mav.signing
            s.secret_key = key
            s.link_id = link_id
            s.sign_outgoing = True
            s.timestamp = int((time.time() - _SIGNING_EPOCH) * 1e5)
            # Let unsigned / badly signed packets through the parser: the caller decides.
            s.allow_unsigned_callback = lambda _mav, _msgid: True
            # pymavlink 2.4.x records a stream's timestamp *before* it checks the signature,
            # so one forged packet with a future timestamp locks the real sender out (its
            # packets then look like replays). Check the signature first.
            self.mav.check_signature = self._check_signature

    def _check_signature(self, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        """Signature, then replay protection; only an authentic packet moves timestamps."""
        s = self.mav.signing
        key = s.secret_key
        if key is None:
            return False
        digest = hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(digest, bytes(msgbuf[-6:])):
            return False
        tlow, thigh = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], src_system, src_component)
        last = s.stream_timestamps.get(stream)
        if last is not None:
            if timestamp <= last:
                return False  # replayed or reordered
        elif timestamp + 6_000_000 < s.timestamp:
            return False  # a "new" stream more than a minute in the past
        s.stream_timestamps[stream] = timestamp
        s.timestamp = max(s.timestamp, timestamp)
        return True

    def stream_parser(self) -> MavCodec:
        """A codec for one more byte stream (one TCP client): its own parser state (so that
        one sender's bytes can never complete another's frame), sharing this codec's identity,
        signing state (key and replay protection), counters and loss tracking."""
        child = MavCodec.__new__(MavCodec)
        child.mav = mavlink.MAVLink(None, srcSystem=self.sysid, srcComponent=self.compid)
        child.mav.robust_parsing = True
        child.mav.signing = self.mav.signing
        if self.signing:
            child.mav.check_signature = self._check_signature
        child.counters = self.counters
        child._seq = self._seq
        child.signing = self.signing
        return child

    @property
    def sysid(self) -> int:
        return int(self.mav.srcSystem)

    @property
    def compid(self) -> int:
        return int(self.mav.srcComponent)

    def pack(self, msg: Any) -> bytes:
        """Serialise ``msg`` with our identity and the next sequence number."""
        buf: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.counters.tx_packets += 1
        self.counters.tx_bytes += len(buf)
        return buf

    def feed(self, data: bytes, *, datagram: bool = False) -> list[Any]:
        """Parse received bytes; return the valid messages, count and drop the rest.

        When a frame fails (bad CRC, impossible length, unknown id) the parser resumes at the
        byte after that frame's start marker, so a stray 0xFD/0xFE in line noise costs only
        the bytes it corrupts, not the good packets behind it (important on serial links).
        With ``datagram=True`` (UDP: a datagram holds whole packets) an unfinished frame at
        the end of the datagram is garbage too and is rescanned the same way.
        """
        c = self.counters
        c.rx_bytes += len(data)
        mav = self.mav
        out = []
        pending = data
        resyncs = 0
        while True:
            try:
                m = mav.parse_char(pending)
            except Exception:  # pymavlink raises for a few inputs even when robust
                c.rx_malformed += 1
                self._reset_parser()
                break
            pending = b""
            if m is None:
                left = mav.buf_len()
                if datagram and left > 0 and resyncs < 256:
                    c.rx_malformed += 1
                    pending = bytes(mav.buf[mav.buf_index + 1 :])
                    self._reset_parser()
                    resyncs += 1
                    if pending:
                        continue
                break
            if m.get_type() == "BAD_DATA":
                frame = bytes(m.data)
                if m.reason == "Bad prefix" and _is_text(frame):
                    c.rx_text += 1
                    c.rx_text_bytes += len(frame)
                    line = frame.decode("ascii").strip()
                    if line:
                        c.last_text = line[-TEXT_KEEP:]
                    continue
                c.rx_malformed += 1
                if m.reason != "Bad prefix" and len(frame) > 1 and resyncs < 256:
                    rest = frame[1:] + bytes(mav.buf[mav.buf_index :])
                    self._reset_parser()
                    pending = rest
                    resyncs += 1
                continue
            c.rx_packets += 1
            key = (m.get_srcSystem(), m.get_srcComponent())
            tracker = self._seq.pop(key, None)  # re-inserted last: the table is LRU-ordered
            if tracker is None:
                tracker = SeqTracker()
            self._seq[key] = tracker
            if len(self._seq) > MAX_SEQ_PEERS:  # bounded: strangers cannot grow it
                del self._seq[next(iter(self._seq))]
            before = tracker.total
            tracker.add(m.get_seq())
            c.rx_lost += tracker.total - before
            out.append(m)
        return out

    def _reset_parser(self) -> None:
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2

    def forget_peer(self, sysid: int, compid: int) -> None:
        """Reset sequence tracking for a peer (it rebooted)."""
        self._seq.pop((sysid, compid), None)
