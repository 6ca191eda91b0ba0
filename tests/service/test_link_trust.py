"""The link endpoint against strangers: pinning, conflicts, parse budget, bounded keys, serial
hang-up, TCP backpressure and per-client SITL links. Memory links in virtual time where the
socket adds nothing; real loopback sockets / a pty where only they prove it."""

from __future__ import annotations

import asyncio
import os
import socket
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot.link.endpoint import REJECT_REASONS, LinkEndpoint, PeerFilter
from asvpilot.link.memory import MemoryTransport, memory_link
from asvpilot.link.serial import SerialTransport
from asvpilot.link.transport import TcpServerTransport, open_transport
from asvpilot.link.url import parse_link_url


def _hb() -> Any:
    return mavlink.MAVLink_heartbeat_message(11, 3, 0, 0, 4, 3)


class _Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


def _memory_endpoint(**kw: Any) -> tuple[LinkEndpoint, MemoryTransport, list[Any], list[str]]:
    got: list[Any] = []
    conflicts: list[str] = []
    clock = _Clock()
    holder: dict[str, MemoryTransport] = {}

    def make(on: Any) -> MemoryTransport:
        a, b = memory_link(on, lambda d, s: None, clock=clock)
        a.open = b.open = True
        holder["b"] = b
        return a

    ep = LinkEndpoint(
        make,
        MavCodec(sysid=255, compid=191),
        accept=PeerFilter(1, 1),
        on_message=lambda m, now: got.append(m),
        on_conflict=lambda now, why: conflicts.append(why),
        clock=clock,
        **kw,
    )
    ep.clock_ref = clock  # type: ignore[attr-defined]
    return ep, holder["b"], got, conflicts


def test_a_second_source_with_the_vehicles_ids_is_a_conflict_then_a_repin_after_silence() -> None:
    ep, vehicle, got, conflicts = _memory_endpoint(repin_after_s=0.5)
    clock = ep.clock_ref  # type: ignore[attr-defined]
    real = MavCodec(sysid=1, compid=1)
    fake = MavCodec(sysid=1, compid=1)
    vehicle.send(real.pack(_hb()))
    assert ep.peer == "b" and len(got) == 1
    clock.t = 0.1
    ep.transport.inject(fake.pack(_hb()), ("10.0.0.66", 5555))
    assert len(got) == 1 and ep.counters.rejected["conflicting source"] == 1
    assert conflicts and "second source" in conflicts[0]
    assert ep.transport.peers == ["b"]  # the stranger never became a destination
    clock.t = 1.0  # the real vehicle silent for 0.9 s > 0.5 s: a restart on a new address
    ep.transport.inject(fake.pack(_hb()), ("10.0.0.7", 5555))
    assert ep.peer == ("10.0.0.7", 5555) and ep.repins == 1 and len(got) == 2


def test_interleaved_sequence_numbers_are_a_conflict() -> None:
    _ep, vehicle, _got, conflicts = _memory_endpoint()
    a, b = MavCodec(sysid=1, compid=1), MavCodec(sysid=1, compid=1)
    b.mav.seq = 100
    for _ in range(10):
        vehicle.send(a.pack(_hb()))
        vehicle.send(b.pack(_hb()))
    assert conflicts and "sequence numbers jump" in conflicts[-1]


def test_the_parse_budget_bounds_a_strangers_flood_and_is_counted() -> None:
    ep, vehicle, got, _ = _memory_endpoint()
    clock = ep.clock_ref  # type: ignore[attr-defined]
    real = MavCodec(sysid=1, compid=1)
    vehicle.send(real.pack(_hb()))
    bad = (b"\xfd\x09" + bytes(30)) * 2000  # 64 KB of bad-CRC frames
    for k in range(200):  # 200 per second for one second
        clock.t = k * 0.005
        ep.transport.inject(bad, ("10.0.0.66", 1))
        vehicle.send(real.pack(_hb()))
    c = ep.counters
    # a stranger's datagram is parsed up to 4 KB, and strangers share 200 KB/s (+ burst)
    assert c.rx_bytes <= 200_000 * 1.0 + 50_000 + 201 * 64
    assert c.rejected.get("over parse budget", 0) >= 100 and ep.overloads >= 100
    assert len(got) == 201  # the vehicle's own traffic is not starved by the flood


def test_every_rejection_key_comes_from_a_bounded_set() -> None:
    ep, vehicle, got, _ = _memory_endpoint()
    for sysid in range(1, 256):
        for compid in range(0, 256, 4):
            vehicle.send(MavCodec(sysid=sysid, compid=compid).pack(_hb()))
    assert set(ep.counters.rejected) <= set(REJECT_REASONS)
    assert sum(ep.counters.rejected.values()) == 255 * 64 and got == []


async def _until(pred: Any, timeout: float = 10.0) -> None:
    """Yield to the loop until ``pred()`` holds (a bounded wait, not a timing assertion)."""
    end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < end, "timed out"
        await asyncio.sleep(0.005)


def _drain(s: socket.socket) -> int:
    n = 0
    while True:
        try:
            s.recv(2048)
            n += 1
        except BlockingIOError:
            return n


def test_udp_strangers_never_become_destinations() -> None:
    """Nine strangers write first (garbage and foreign packets); the vehicle writes; every
    setpoint goes to the vehicle and only to it (plumbing on real sockets; waits are on
    conditions, not on time)."""

    async def main() -> tuple[int, list[int]]:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        ep = LinkEndpoint(
            lambda on: open_transport(parse_link_url(f"udpin:127.0.0.1:{port}"), on),
            MavCodec(sysid=255, compid=191),
            accept=PeerFilter(1, 1),
            on_message=lambda m, now: None,
        )
        await ep.start()
        strangers = []
        foreign = MavCodec(sysid=42, compid=1)
        for i in range(9):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setblocking(False)
            s.sendto(b"\x00garbage" if i % 2 else foreign.pack(_hb()), ("127.0.0.1", port))
            strangers.append(s)
        c = ep.counters
        await _until(lambda: c.rejected.get("foreign sysid/compid", 0) == 5)
        veh = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        veh.setblocking(False)
        veh.sendto(MavCodec(sysid=1, compid=1).pack(_hb()), ("127.0.0.1", port))
        await _until(lambda: ep.peer is not None)
        bytes_before = c.rx_bytes
        for s in strangers[:4]:  # strangers keep writing after the vehicle was pinned
            s.sendto(b"\x00more", ("127.0.0.1", port))
        await _until(lambda: c.rx_bytes == bytes_before + 4 * 5)
        for _ in range(50):
            ep.send(mavlink.MAVLink_rc_channels_override_message(1, 1, *([1500] * 8)))
        got_vehicle = 0

        def arrived() -> bool:
            nonlocal got_vehicle
            got_vehicle += _drain(veh)
            return got_vehicle >= 50

        await _until(arrived)
        await asyncio.sleep(0.05)  # let anything misdirected arrive too
        got_vehicle += _drain(veh)
        with_data = [_drain(s) for s in strangers]
        for s in strangers:
            s.close()
        veh.close()
        await ep.close()
        return got_vehicle, with_data

    got, strangers = asyncio.run(main())
    assert got == 50
    assert strangers == [0] * 9


def test_serial_hang_up_is_reported_once_and_the_reader_stops() -> None:
    master, slave = os.openpty()
    name = os.ttyname(slave)

    async def main() -> tuple[list[str], int, int]:
        lost: list[str] = []
        got: list[bytes] = []
        tr = open_transport(parse_link_url(f"{name}:57600"), lambda d, s: got.append(d))
        tr.on_lost = lost.append
        await tr.start()
        assert isinstance(tr, SerialTransport)
        calls = [0]
        readable = tr._readable

        def counted() -> None:
            calls[0] += 1
            readable()

        asyncio.get_running_loop().remove_reader(tr._fd)  # type: ignore[arg-type]
        asyncio.get_running_loop().add_reader(tr._fd, counted)  # type: ignore[arg-type]
        os.write(master, b"hello")
        await _until(lambda: got == [b"hello"])
        os.close(master)  # the device goes away
        os.close(slave)
        await _until(lambda: bool(lost))
        after = calls[0]
        for _ in range(200):  # many loop iterations: a dead fd still watched would fire each
            await asyncio.sleep(0)
        await tr.close()
        return lost, calls[0] - after, len(lost)

    lost, extra_reads, n = asyncio.run(main())
    assert n == 1 and ("read failed" in lost[0] or "end of file" in lost[0])
    assert extra_reads == 0  # the reader was removed: no busy loop on a dead descriptor


def test_tcp_server_drops_for_a_client_that_never_reads() -> None:
    async def main() -> tuple[int, int, int]:
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        tr = open_transport(parse_link_url(f"tcpin:127.0.0.1:{port}"), lambda d, s: None)
        assert isinstance(tr, TcpServerTransport)
        await tr.start()
        _reader, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.transport.pause_reading()  # never reads
        await asyncio.sleep(0.05)
        (cid,) = list(tr._clients)
        tr.pin(cid)
        chunk = bytes(1000)
        for _ in range(20_000):  # 20 MB
            tr.send(chunk)
        await asyncio.sleep(0)
        buffered = tr._clients[cid].transport.get_write_buffer_size()
        dropped = tr.tx_backpressure
        writer.close()
        await tr.close()
        return buffered, dropped, tr.max_buffer_bytes

    buffered, dropped, limit = asyncio.run(main())
    assert buffered <= limit + 1000
    assert dropped > 15_000


@pytest.mark.sitl
def test_sitl_tcpin_gives_each_client_its_own_rates() -> None:
    from asvpilot_sim.sitl.runner import SitlOptions, prepare

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]

    async def main() -> tuple[int, int]:
        _cfg, vehicle, transports, clock = prepare(
            SitlOptions(outs=(f"tcpin:127.0.0.1:{port}",), quiet=True)
        )
        (tr,) = transports
        await tr.start()
        clients = [await asyncio.open_connection("127.0.0.1", port) for _ in range(2)]
        await asyncio.sleep(0.05)
        gcs = MavCodec(sysid=255, compid=190)

        def interval(us: float) -> Any:
            return mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 32, us, 0, 0, 0, 0, 0
            )

        for _r, w in clients:
            w.write(gcs.pack(_hb()))
        # LOCAL_POSITION_NED: client 0 asks 100 Hz (the SITL's cap), client 1 asks 10 Hz
        clients[0][1].write(gcs.pack(interval(10_000)))
        clients[1][1].write(gcs.pack(interval(100_000)))
        await asyncio.sleep(0.05)
        counts = [0, 0]
        rx = [MavCodec(sysid=9, compid=9), MavCodec(sysid=9, compid=9)]
        t_end = time.monotonic() + 1.0
        while time.monotonic() < t_end:
            clock.t += 0.002
            vehicle.tick(clock.t)
            await asyncio.sleep(0.002)
            for i, (r, _w) in enumerate(clients):
                try:
                    data = await asyncio.wait_for(r.read(65536), 0.0001)
                except TimeoutError:
                    continue
                counts[i] += sum(1 for m in rx[i].feed(data) if m.get_msgId() == 32)
        assert len(vehicle.links) == 2
        for _r, w in clients:
            w.close()
        await tr.close()
        return counts[0], counts[1]

    fast_n, other_n = asyncio.run(main())
    assert fast_n > 3 * other_n > 0


def test_sequence_tracking_is_bounded_whatever_the_number_of_senders() -> None:
    rx = MavCodec(sysid=255, compid=191)
    vehicle = MavCodec(sysid=1, compid=1)
    for sysid in range(1, 256):
        rx.feed(vehicle.pack(_hb()))  # the vehicle keeps talking
        for compid in range(0, 256, 16):
            rx.feed(MavCodec(sysid=sysid, compid=compid).pack(_hb()))
    assert len(rx._seq) <= 32
    assert (1, 1) in rx._seq and rx.counters.rx_lost == 0
