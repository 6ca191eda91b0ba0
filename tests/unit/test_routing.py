"""MAVLink routing between the SITL's links (sim/asvpilot_sim/sitl/routing.py), virtual time.

The router alone (pure, time passed in), then the vehicle with capturing links: what a GCS on
one link receives of a companion's traffic on another, signatures intact.
"""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.params import FAST_BOOT
from asvpilot_sim.sitl.plantfile import load_sitl_file
from asvpilot_sim.sitl.routing import NO_TARGET, Inbound, Router, inbound_from_message
from asvpilot_sim.sitl.vehicle import SitlLink, SitlVehicle

KEY = bytes(range(32))


def _msg(codec: MavCodec, msg: Any) -> Any:
    """``msg`` as the SITL's parser hands it over (sent by ``codec``, parsed by a fresh one)."""
    (m,) = MavCodec(sysid=1, compid=1, key=KEY if codec.signing else None).feed(
        codec.pack(msg), datagram=True
    )
    return m


def _statustext(text: str = "asvpilot: TRACKING") -> Any:
    return mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, text.encode())


def _hb(kind: int = mavlink.MAV_TYPE_ONBOARD_CONTROLLER) -> Any:
    return mavlink.MAVLink_heartbeat_message(kind, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def _cmd(target_system: int, target_component: int) -> Any:
    return mavlink.MAVLink_command_long_message(
        target_system, target_component, 400, 0, 1, 0, 0, 0, 0, 0, 0
    )


def _pkt(link: int, sysid: int, compid: int, msgid: int = 253, **kw: Any) -> Inbound:
    base: dict[str, Any] = dict(
        target_system=NO_TARGET,
        target_component=NO_TARGET,
        size_bytes=60,
        authentic=True,
        verified=True,
    )
    base.update(kw)
    return Inbound(link=link, sysid=sysid, compid=compid, msgid=msgid, **base)


def _router(links: int = 3, **kw: Any) -> Router:
    r = Router(1, 1, **kw)
    for _ in range(links):
        r.add_link()
    return r


COMPANION = MavCodec(sysid=255, compid=191)
GCS = MavCodec(sysid=255, compid=190)


def _seen(r: Router, link: int, codec: MavCodec) -> None:
    """A heartbeat from ``codec`` on ``link`` (the router learns the route)."""
    r.route(inbound_from_message(_msg(codec, _hb()), link, signing=False), 0.0)


# ---------------------------------------------------------------------------- the rules
def test_broadcast_goes_to_the_other_active_links_only() -> None:
    r = _router(3)
    _seen(r, 1, GCS)  # link 1: MAVProxy; link 2: nobody has spoken there yet
    pkt = inbound_from_message(_msg(COMPANION, _statustext()), 0, signing=False)
    assert (pkt.target_system, pkt.target_component) == (NO_TARGET, NO_TARGET)
    assert r.route(pkt, 0.0) == [1]  # not back to link 0, not to the silent link 2
    assert r.for_us(pkt)  # broadcast: the vehicle handles it too
    nvf = mavlink.MAVLink_named_value_float_message(1000, b"E_POS", 0.25)
    assert r.route(inbound_from_message(_msg(COMPANION, nvf), 0, signing=False), 0.0) == [1]


def test_a_message_for_the_vehicle_is_handled_not_forwarded() -> None:
    r = _router(3)
    _seen(r, 0, COMPANION)
    _seen(r, 2, MavCodec(sysid=1, compid=100))  # another component of our system
    pkt = inbound_from_message(_msg(GCS, _cmd(1, 1)), 1, signing=False)
    assert r.for_us(pkt) and r.route(pkt, 0.0) == []
    # for our system, any component: handled, and sent to our other component's link
    pkt = inbound_from_message(_msg(GCS, _cmd(1, 0)), 1, signing=False)
    assert r.for_us(pkt) and r.route(pkt, 0.0) == [2]
    # for our camera only: forwarded there, not ours
    pkt = inbound_from_message(_msg(GCS, _cmd(1, 100)), 1, signing=False)
    assert not r.for_us(pkt) and r.route(pkt, 0.0) == [2]


def test_a_message_for_another_system_goes_where_it_was_seen() -> None:
    r = _router(3)
    _seen(r, 0, COMPANION)
    _seen(r, 1, MavCodec(sysid=200, compid=190))
    _seen(r, 2, MavCodec(sysid=200, compid=1))
    pkt = inbound_from_message(_msg(GCS, _cmd(255, 191)), 1, signing=False)
    assert not r.for_us(pkt) and r.route(pkt, 0.0) == [0]
    # another system: every link where any of its components was seen, but not back
    pkt = inbound_from_message(_msg(COMPANION, _cmd(200, 7)), 1, signing=False)
    assert r.route(pkt, 0.0) == [2]
    # a system nobody has seen: nowhere (and not for us)
    pkt = inbound_from_message(_msg(GCS, _cmd(42, 1)), 1, signing=False)
    assert r.route(pkt, 0.0) == [] and not r.for_us(pkt)


def test_heartbeat_skips_links_where_its_sender_is_known() -> None:
    r = _router(3)
    _seen(r, 1, GCS)
    _seen(r, 2, MavCodec(sysid=9, compid=1))
    hb = inbound_from_message(_msg(COMPANION, _hb()), 0, signing=False)
    assert r.route(hb, 0.0) == [1, 2]
    _seen(r, 2, COMPANION)  # the companion is also reachable on link 2 (e.g. a second radio)
    assert r.route(hb, 0.0) == [1]


def test_radio_status_and_our_own_packets_are_not_forwarded() -> None:
    r = _router(2)
    _seen(r, 1, GCS)
    radio = mavlink.MAVLink_radio_status_message(200, 190, 0, 100, 90, 0, 0)
    assert r.route(inbound_from_message(_msg(COMPANION, radio), 0, signing=False), 0.0) == []
    own = MavCodec(sysid=1, compid=1)  # a loopback of the vehicle's own packets
    assert r.route(inbound_from_message(_msg(own, _statustext()), 0, signing=False), 0.0) == []
    assert r.counters.loopback == 1
    assert all(s != 1 or c != 1 for s, c, _ in r.routes)


def test_manual_control_has_no_target_system_so_it_is_a_broadcast() -> None:
    """mavgen (and so ArduPilot's get_targets) knows only fields named target_system."""
    pkt = inbound_from_message(
        _msg(COMPANION, mavlink.MAVLink_manual_control_message(1, 100, 0, 500, 0, 0)),
        0,
        signing=False,
    )
    assert pkt.target_system == NO_TARGET


# ---------------------------------------------------------------------------- the bounds
def test_unsigned_and_unknown_packets_are_never_forwarded_nor_learned() -> None:
    r = _router(2)
    _seen(r, 1, GCS)
    n = len(r.routes)
    assert r.route(_pkt(0, 66, 1, authentic=False), 0.0) == []
    assert r.route(_pkt(0, 67, 1, verified=False), 0.0) == []
    assert len(r.routes) == n and r.counters.not_authentic == 1 and r.counters.unverified == 1
    # a message id outside our dialect: pymavlink did not check its CRC
    raw = bytearray(COMPANION.pack(_statustext()))
    raw[7:10] = (60000).to_bytes(3, "little")  # msgid -> unknown; CRC now meaningless
    (m,) = MavCodec(sysid=1, compid=1).feed(bytes(raw), datagram=True)
    assert m.get_type().startswith("UNKNOWN")
    assert not inbound_from_message(m, 0, signing=False).verified


def test_route_table_is_bounded_and_evicts_the_least_recently_seen() -> None:
    r = _router(2, capacity=8, budget_bytes_per_s=1e6)
    _seen(r, 0, COMPANION)
    for sysid in range(2, 200):  # strangers with every sysid
        r.route(_pkt(1, sysid, 1), 0.0)
        _seen(r, 0, COMPANION)  # the companion keeps talking
    assert len(r.routes) == 8
    assert r.counters.routes_evicted == r.counters.routes_learned - 8
    assert (255, 191, 0) in r.routes  # seen recently: kept
    assert r.route(inbound_from_message(_msg(GCS, _cmd(255, 191)), 1, signing=False), 0.0) == [0]
    # broadcasts still reach link 1 although none of its routes are left in the table
    r.route(_pkt(1, 77, 1), 0.0)
    for sysid in range(2, 20):
        r.route(_pkt(0, sysid, 5), 0.0)
    assert all(link == 0 for _s, _c, link in r.routes)
    assert r.route(_pkt(0, 255, 191), 0.0) == [1]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, 2), st.integers(0, 255), st.integers(0, 255)), max_size=400)
)
def test_route_table_never_exceeds_its_capacity(senders: list[tuple[int, int, int]]) -> None:
    r = _router(3, capacity=5)
    for link, sysid, compid in senders:
        out = r.route(_pkt(link, sysid, compid), 0.0)
        assert link not in out
        assert len(r.routes) <= 5
    c = r.counters
    assert c.routes_learned - c.routes_evicted == len(r.routes)


def test_forwarded_bytes_per_link_stay_within_the_budget() -> None:
    r = _router(3, budget_bytes_per_s=1000)
    _seen(r, 1, GCS)
    _seen(r, 2, MavCodec(sysid=250, compid=190))
    t = 0.0
    sent = [0, 0, 0]
    for _ in range(2000):  # 100 packets/s of 60 bytes for 20 s of virtual time
        for link in r.route(_pkt(0, 255, 191), t):
            sent[link] += 1
        t += 0.01
    c = r.counters
    for link in (1, 2):
        # one second's worth of burst plus 1000 B/s; 120 kB were offered
        assert 20_000 <= 60 * sent[link] <= 1000 * (1 + 20)
        assert c.over_budget[link] == 2000 - sent[link] > 1000
    assert c.forwarded_packets[0] == 0
    # the budget refills: after a quiet second a packet goes through again
    assert r.route(_pkt(0, 255, 191), t + 1.0) == [1, 2]


def test_a_flood_on_one_link_does_not_use_up_what_another_link_may_forward() -> None:
    r = _router(3, budget_bytes_per_s=1000)
    _seen(r, 0, COMPANION)
    _seen(r, 1, GCS)
    for _ in range(500):  # a stranger on link 2 floods broadcasts at t = 0
        r.route(_pkt(2, 66, 1), 0.0)
    c = r.counters
    assert c.forwarded_bytes[1] <= 1000 and c.over_budget[1] > 400
    # the companion's packets on link 0 still reach the GCS on link 1 at once
    assert r.route(_pkt(0, 255, 191), 0.0) == [1, 2]


# ---------------------------------------------------------------------------- in the vehicle
class Capture:
    def __init__(self, key: bytes | None = None) -> None:
        self.sent: list[bytes] = []
        self.key = key

    def __call__(self, data: bytes) -> bool:
        self.sent.append(data)
        return True

    def messages(self, mtype: str) -> list[Any]:
        rx = MavCodec(sysid=255, compid=190, key=self.key)
        out = [m for d in self.sent for m in rx.feed(d, datagram=True)]
        return [m for m in out if m.get_type() == mtype]


def _vehicle(key: bytes | None = None, *, allow_unsigned: bool = False) -> Any:
    cfg = load_sitl_file(None)
    v = SitlVehicle(
        build_plant(cfg),
        cfg.sitl,
        (8.0, 4.0, 2.5),
        sign_required=key is not None and not allow_unsigned,
        log=lambda s: None,
        params=FAST_BOOT,
    )
    caps = []
    for i in range(2):
        cap = Capture(key)
        link = SitlLink(f"l{i}", MavCodec(sysid=1, compid=1, key=key, link_id=i), cap)
        v.add_link(link)
        caps.append(cap)
    return v, caps


def _deliver(v: SitlVehicle, i: int, data: bytes) -> None:
    link = v.links[i]
    for m in link.codec.feed(data, datagram=True):
        v.on_message(link, m, 0.0)


def test_vehicle_forwards_the_companions_statustext_to_the_gcs_link() -> None:
    v, (cap0, cap1) = _vehicle()
    _deliver(v, 1, GCS.pack(_hb(mavlink.MAV_TYPE_GCS)))  # the GCS speaks on link 1
    comp = MavCodec(sysid=255, compid=191)
    data = comp.pack(_statustext("asvpilot: TRACKING (converged)"))
    _deliver(v, 0, data)
    assert data in cap1.sent  # byte for byte: the companion's ids and sequence number
    (st_msg,) = cap1.messages("STATUSTEXT")
    assert st_msg.get_srcSystem() == 255 and st_msg.get_srcComponent() == 191
    assert st_msg.text == "asvpilot: TRACKING (converged)"
    assert cap0.messages("STATUSTEXT") == []  # never back where it came from
    # the GCS's command for the vehicle is handled (ACK on link 1), not sent to the companion
    _deliver(v, 1, GCS.pack(_cmd(1, 1)))
    assert v.armed and cap1.messages("COMMAND_ACK") and not cap0.messages("COMMAND_LONG")


def test_signed_packets_keep_their_signature_and_unsigned_ones_are_not_forwarded() -> None:
    v, (_cap0, cap1) = _vehicle(KEY, allow_unsigned=True)
    gcs = MavCodec(sysid=255, compid=190, key=KEY, link_id=7)
    _deliver(v, 1, gcs.pack(_hb(mavlink.MAV_TYPE_GCS)))
    comp = MavCodec(sysid=255, compid=191, key=KEY, link_id=3)
    signed = comp.pack(_statustext("signed"))
    _deliver(v, 0, signed)
    assert signed in cap1.sent
    (m,) = cap1.messages("STATUSTEXT")  # the GCS checks the companion's own signature
    assert m.get_signed() and m.text == "signed"
    unsigned = MavCodec(sysid=255, compid=191).pack(_statustext("unsigned"))
    _deliver(v, 0, unsigned)  # accepted by the vehicle (allow_unsigned), but not forwarded
    assert unsigned not in cap1.sent
    assert v.router.counters.not_authentic == 1
    forged = bytearray(MavCodec(sysid=255, compid=191, key=bytes(32)).pack(_statustext("x")))
    _deliver(v, 0, bytes(forged))  # signed with another key
    assert bytes(forged) not in cap1.sent and v.router.counters.not_authentic == 2


def test_vehicle_with_signing_required_never_learns_from_unsigned_packets() -> None:
    v, (_cap0, cap1) = _vehicle(KEY)
    _deliver(v, 1, MavCodec(sysid=255, compid=190, key=KEY).pack(_hb(mavlink.MAV_TYPE_GCS)))
    for sysid in range(2, 60):
        _deliver(v, 0, MavCodec(sysid=sysid, compid=1).pack(_hb()))
    assert all(s == 255 for s, _c, _l in v.router.routes)
    assert not any(d for d in cap1.sent if d[5] != 1)  # link 1 got only the vehicle's own


def test_log_line_reports_routing_counters() -> None:
    v, _caps = _vehicle()
    assert "routing[" not in v.log_line(0.0)
    _deliver(v, 1, GCS.pack(_hb(mavlink.MAV_TYPE_GCS)))
    _deliver(v, 0, COMPANION.pack(_statustext()))
    line = v.log_line(0.0)
    assert "routing[" in line and "fwd=1" in line, line  # the text (link 0 was silent
    # when the GCS heartbeat came, so that went nowhere)


@pytest.mark.parametrize("capacity, budget", [(0, 10.0), (4, 0.0)])
def test_router_refuses_nonsense_bounds(capacity: int, budget: float) -> None:
    with pytest.raises(ValueError):
        Router(1, 1, capacity=capacity, budget_bytes_per_s=budget)


def test_nobody_can_put_a_vehicle_pose_on_the_companions_link() -> None:
    v, (cap0, _cap1) = _vehicle()
    _deliver(v, 0, COMPANION.pack(_hb()))  # the companion is on link 0
    fake = MavCodec(sysid=1, compid=1)  # a stranger on link 1 with the vehicle's ids
    _deliver(v, 1, fake.pack(mavlink.MAVLink_local_position_ned_message(0, 5, 5, 0, 0, 0, 0)))
    _deliver(v, 1, fake.pack(_hb(mavlink.MAV_TYPE_SURFACE_BOAT)))
    assert cap0.messages("LOCAL_POSITION_NED") == [] and cap0.messages("HEARTBEAT") == []
    assert v.router.counters.loopback == 2


# ---------------------------------------------------------------- links that go away (issue 17)


def test_a_removed_link_takes_its_routes_and_the_others_keep_their_keys() -> None:
    r = _router(3)
    r.route(_pkt(0, 255, 190), 0.0)  # the GCS on link 0
    r.route(_pkt(1, 42, 1), 0.0)  # a TCP client on link 1
    r.route(_pkt(2, 255, 191), 0.0)  # the companion on link 2
    r.remove_link(1)
    assert all(link != 1 for _s, _c, link in r.routes)
    assert r.counters.routes_dropped == 1
    # a broadcast from the companion reaches the GCS, not the departed link
    assert r.route(_pkt(2, 255, 191), 0.1) == [0]
    # a message for the departed system now goes nowhere, and the departed key is unknown
    assert r.route(_pkt(0, 255, 190, msgid=76, target_system=42, target_component=1), 0.1) == []
    with pytest.raises(ValueError):
        r.route(_pkt(1, 42, 1), 0.2)
    new = r.add_link()
    assert new == 3  # never a reused key
    r.route(_pkt(new, 7, 1), 0.2)
    assert r.route(_pkt(2, 255, 191), 0.3) == [0, 3]
    r.remove_link(1)  # twice: nothing happens
    assert "routes=3" in r.counters.summary()


def test_forwarded_counts_of_a_removed_link_stay_in_the_totals_and_tables_stay_small() -> None:
    r = _router(1)
    r.route(_pkt(0, 255, 190), 0.0)
    fwd = 0
    for k in range(200):  # clients that come, speak, are forwarded to, and leave
        key = r.add_link()
        r.route(_pkt(key, 100, 1), float(k))
        fwd += len(r.route(_pkt(0, 255, 190), float(k)))
        r.remove_link(key)
    assert fwd == 200 and f"fwd={fwd + 200}" in r.counters.summary()
    assert len(r.counters.forwarded_packets) == 1 and len(r.active) == 1
    assert len(r.routes) == 1


def test_vehicle_routes_by_link_not_by_position_after_a_link_leaves() -> None:
    """Three links, the middle one leaves: the vehicle neither raises nor loses what the
    others send (on main the router kept the link and the vehicle indexed by position)."""
    v, (cap0, cap1) = _vehicle()
    cap2 = Capture(None)
    third = SitlLink("l2", MavCodec(sysid=1, compid=1, link_id=2), cap2)
    v.add_link(third)
    _deliver(v, 0, GCS.pack(_hb(mavlink.MAV_TYPE_GCS)))  # the GCS on link 0
    _deliver(v, 1, MavCodec(sysid=42, compid=190).pack(_hb(mavlink.MAV_TYPE_GCS)))
    v.remove_link(v.links[1])
    assert len(v.links) == 2 and v.links[1] is third
    for m in third.codec.feed(COMPANION.pack(_statustext("after")), datagram=True):
        v.on_message(third, m, 0.0)
    assert [m.text for m in cap0.messages("STATUSTEXT")] == ["after"]
    cap1.sent.clear()
    for m in third.codec.feed(GCS.pack(_cmd(1, 1)), datagram=True):
        v.on_message(third, m, 0.0)  # handled: the ACK goes back on the link it came from
    assert v.armed and cap2.messages("COMMAND_ACK") and cap1.sent == []


def test_a_message_is_handled_even_when_forwarding_it_fails() -> None:
    v, (_cap0, _cap1) = _vehicle()
    _deliver(v, 1, GCS.pack(_hb(mavlink.MAV_TYPE_GCS)))

    def broken(data: bytes) -> bool:
        raise OSError("gone")

    _deliver(v, 0, GCS.pack(_cmd(1, 1)))
    v.links[1].send_bytes = broken
    sp = mavlink.MAVLink_manual_control_message(1, 500, 0, 0, 0, 0)
    with pytest.raises(OSError):
        _deliver(v, 0, COMPANION.pack(sp))  # forwarded (a broadcast) to the broken link
    assert v.tau()[0] == pytest.approx(4.0)  # but applied first
