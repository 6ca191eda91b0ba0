"""Connection strings as mavutil writes them, parsed and validated in one place.

========================  =============================================================
``udp:HOST:PORT``         listen on HOST:PORT (same as ``udpin:``); replies go to the sender
``udpin:HOST:PORT``       listen
``udpout:HOST:PORT``      send to HOST:PORT (replies are received on the same socket)
``tcp:HOST:PORT``         connect to a TCP server (reconnects)
``tcpin:HOST:PORT``       accept TCP clients
``/dev/ttyX[:BAUD]``      serial device (also ``/dev/ttyX,BAUD`` and ``serial:/dev/ttyX:BAUD``)
========================  =============================================================

IPv6 hosts are written in brackets: ``udpin:[::1]:14550``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["LinkUrl", "LinkUrlError", "parse_link_url"]

Kind = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]

DEFAULT_BAUD = 57600


class LinkUrlError(ValueError):
    """A connection string that cannot be used; the message says what was expected."""


@dataclass(frozen=True, slots=True)
class LinkUrl:
    """A parsed connection string."""

    kind: Kind
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device}:{self.baud}"
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.kind}:{host}:{self.port}"


def _host_port(rest: str, text: str) -> tuple[str, int]:
    if rest.startswith("["):
        end = rest.find("]")
        if end < 0 or rest[end + 1 : end + 2] != ":":
            raise LinkUrlError(f"{text!r}: expected [IPV6]:PORT")
        host, port_s = rest[1:end], rest[end + 2 :]
    else:
        host, sep, port_s = rest.rpartition(":")
        if not sep:
            raise LinkUrlError(f"{text!r}: expected HOST:PORT after the scheme")
    if not host:
        raise LinkUrlError(f"{text!r}: the host is empty")
    try:
        port = int(port_s)
    except ValueError:
        raise LinkUrlError(f"{text!r}: port {port_s!r} is not a number") from None
    if not 0 < port < 65536:
        raise LinkUrlError(f"{text!r}: port {port} is outside 1-65535")
    return host, port


def parse_link_url(text: str) -> LinkUrl:
    """Parse a mavutil-style connection string.

    Raises
    ------
    LinkUrlError
        With a message naming the string and what was wrong.
    """
    s = text.strip()
    if not s:
        raise LinkUrlError("empty connection string: expected e.g. udp:127.0.0.1:14550")
    if s.startswith("serial:"):
        s = s[len("serial:") :]
    if s.startswith("/") or s.upper().startswith("COM"):
        dev, baud_s = s, ""
        for sep in (",", ":"):
            if sep in s:
                dev, _, baud_s = s.rpartition(sep)
                break
        baud = DEFAULT_BAUD
        if baud_s:
            try:
                baud = int(baud_s)
            except ValueError:
                raise LinkUrlError(f"{text!r}: baud rate {baud_s!r} is not a number") from None
            if baud <= 0:
                raise LinkUrlError(f"{text!r}: baud rate must be > 0")
        return LinkUrl("serial", device=dev, baud=baud)
    scheme, sep, rest = s.partition(":")
    if not sep:
        raise LinkUrlError(
            f"{text!r}: expected SCHEME:HOST:PORT with SCHEME one of udp, udpin, udpout, tcp, "
            "tcpin, or a serial device path"
        )
    kinds: dict[str, Kind] = {
        "udp": "udpin",
        "udpin": "udpin",
        "udpout": "udpout",
        "tcp": "tcp",
        "tcpin": "tcpin",
    }
    if scheme not in kinds:
        raise LinkUrlError(
            f"{text!r}: unknown scheme {scheme!r} (expected udp, udpin, udpout, tcp, tcpin or a "
            "serial device path)"
        )
    host, port = _host_port(rest, text)
    return LinkUrl(kinds[scheme], host=host, port=port)
