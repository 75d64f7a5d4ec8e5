"""The MAVLink link: pymavlink (MAVLink 2, the ``common`` dialect), addresses, and signing keys.

Every socket is bound to the loopback address unless the caller allows another
interface (``allow_remote``): an address whose host is not a loopback address is
refused otherwise, for listening (``udpin:``, ``tcpin:``) and for sending
(``udpout:``, ``tcp:``) alike.
"""

from __future__ import annotations

import hashlib
import ipaddress
import os
import socket
from pathlib import Path

from auvtrack.errors import ConfigurationError
from auvtrack.optional import require

__all__ = ["mavlink_module", "mavutil_module", "check_address", "check_host", "is_loopback", "signing_key"]

KINDS = ("udpin", "udpout", "tcpin", "tcp")


def mavutil_module():
    """pymavlink's ``mavutil``, set to MAVLink 2 (signing needs it)."""
    os.environ.setdefault("MAVLINK20", "1")
    return require("pymavlink.mavutil", "live", "live missions (auvtrack serve)")


def mavlink_module():
    """The MAVLink 2 ``common`` dialect module of pymavlink (message classes, enums, constants)."""
    mavutil_module()
    return require("pymavlink.dialects.v20.common", "live", "live missions (auvtrack serve)")


def check_address(address: str, *, allow_remote: bool = False) -> str:
    """The address, checked: ``KIND:HOST:PORT`` with KIND one of udpin, udpout, tcpin, tcp, a port in 1..65535,
    and a loopback HOST unless ``allow_remote``.

    Raises
    ------
    ConfigurationError
        Naming what is wrong (``field`` ``"mavlink"``).
    """
    parts = str(address).split(":")
    allowed = "KIND:HOST:PORT, KIND one of udpin, udpout, tcpin, tcp (e.g. udpout:127.0.0.1:14550)"
    if len(parts) != 3 or parts[0] not in KINDS:
        raise ConfigurationError(f"--mavlink {address!r}; allowed: {allowed}", field="mavlink")
    kind, host, port = parts
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ConfigurationError(f"--mavlink {address!r}: port {port!r}; allowed: 1 to 65535", field="mavlink")
    check_host(host, address, "mavlink", "the vehicle listens and sends", allow_remote=allow_remote)
    return f"{kind}:{host}:{port}"


def is_loopback(host: str) -> bool | None:
    """Whether ``host`` resolves to a loopback address; None when it cannot be resolved."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return None


def check_host(host: str, address: str, option: str, what: str, *, allow_remote: bool) -> None:
    """Refuse a ``host`` that cannot be resolved, or that is not a loopback address unless ``allow_remote``.

    Raises
    ------
    ConfigurationError
        ``--OPTION ADDRESS: ...`` with ``what`` the vehicle does there (``field`` ``option``).
    """
    loopback = is_loopback(host)
    if loopback is None:
        raise ConfigurationError(f"--{option} {address!r}: host {host!r} cannot be resolved", field=option)
    if not loopback and not allow_remote:
        raise ConfigurationError(f"--{option} {address!r}: {host} is not a loopback address; {what} on loopback "
                                 "only unless --allow-remote is given", field=option)


def signing_key(path: str | Path) -> bytes:
    """The 32-byte MAVLink 2 signing key of a key file: SHA-256 of its passphrase (its first line, stripped), as
    MAVProxy's ``signing setup`` and QGroundControl derive it.

    Raises
    ------
    ConfigurationError
        For a file that cannot be read or holds no passphrase (``field`` ``"signing_key"``).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"--signing-key {path}: cannot be read ({exc.__class__.__name__}: {exc})",
                                 field="signing_key") from None
    lines = text.splitlines()
    phrase = lines[0].strip() if lines else ""
    if not phrase:
        raise ConfigurationError(f"--signing-key {path}: no passphrase on its first line", field="signing_key")
    return hashlib.sha256(phrase.encode("utf-8")).digest()
