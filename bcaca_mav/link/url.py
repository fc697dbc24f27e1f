"""Link URLs as ``Bridge.connect`` takes them, checked before pymavlink sees them."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from bcaca_mav.errors import ConfigError

_NETWORK_SCHEMES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")


@dataclass(frozen=True)
class LinkUrl:
    """A link as ``Bridge.connect`` takes it: scheme (udpin, udpout, udp, udpbcast, tcp,
    tcpin, or serial), host and port (network), device and baud (serial)."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 57600

    @property
    def listens(self) -> bool:
        """Whether we bind a socket that others send to (pymavlink's udp: is udpin:)."""
        return self.scheme in ("udpin", "udp", "tcpin")

    @property
    def reaches_other_machines(self) -> bool:
        """Listening on, or broadcasting to, an address other than this machine's loopback."""
        if self.scheme == "udpbcast":
            return True
        return self.listens and not is_loopback(self.host)

    @property
    def pymavlink_device(self) -> str:
        if self.scheme == "serial":
            return self.device
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{self.scheme}:{host}:{self.port}"


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def parse_link_url(url: str, baud: int = 57600) -> LinkUrl:
    """Check a link's URL before pymavlink sees it (it raises bare ValueErrors, or
    OverflowError for a port past 65535); ConfigError says what is valid."""
    usage = (
        "use udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT "
        "or a serial device such as /dev/ttyUSB0 (optionally :BAUD)"
    )
    device = url.removeprefix("serial:")
    if not device.startswith(_NETWORK_SCHEMES):
        if not device.startswith(("/", "COM")):
            raise ConfigError(f"{url}: unknown link; {usage}")
        head, _, tail = device.rpartition(":")
        if head and head.startswith(("/", "COM")):
            if not tail.isdigit() or int(tail) <= 0:
                raise ConfigError(f"{url}: the baud rate after the device must be a whole number > 0, got {tail!r}")
            device, baud = head, int(tail)  # /dev/ttyUSB0:57600
        return LinkUrl("serial", device=device, baud=baud)
    scheme, _, rest = device.partition(":")
    host, sep, port_text = rest.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    if not sep or not host:
        raise ConfigError(f"{url}: expected {scheme}:HOST:PORT, e.g. {scheme}:127.0.0.1:14550")
    if ":" in host:
        raise ConfigError(f"{url}: pymavlink's network links take IPv4 addresses or host names, not IPv6")
    lowest = 0 if scheme in ("udpin", "udp", "tcpin") else 1
    if not (port_text.isascii() and port_text.isdigit()) or not lowest <= int(port_text) <= 65535:
        raise ConfigError(f"{url}: the port must be a whole number in {lowest}..65535, got {port_text!r}")
    if _looks_numeric(host) and not _is_ip(host):
        raise ConfigError(f"{url}: {host!r} is not an IPv4 address (four numbers 0..255, e.g. 127.0.0.1)")
    if scheme in ("udpin", "udp", "tcpin") and not _is_ip(host) and host != "localhost":
        raise ConfigError(f"{url}: a listening address must be an IP address or localhost, got {host!r}")
    return LinkUrl(scheme, host=host, port=int(port_text), baud=baud)


def _looks_numeric(host: str) -> bool:
    """Digits and dots only: meant as an IPv4 address, never a host name to look up."""
    return all(part.isascii() and part.isdigit() for part in host.split("."))


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True
