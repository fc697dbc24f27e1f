"""MAVLink 2 signing: the key file the CLI takes (``--signing-key FILE``), and the
counts of what signing refused."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from bcaca_mav.errors import ConfigError


def load_signing_key(path: str | os.PathLike) -> bytes:
    """The 32-byte key in a text file of exactly 64 hex characters (whitespace allowed)."""
    try:
        text = Path(path).read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the signing key ({exc})") from exc
    hexdigits = "".join(text.split())
    if len(hexdigits) != 64:
        raise ConfigError(f"{path}: a signing key is 64 hex characters (32 bytes), found {len(hexdigits)}")
    try:
        return bytes.fromhex(hexdigits)
    except ValueError as exc:
        raise ConfigError(f"{path}: the signing key is not hexadecimal") from exc


@dataclass(frozen=True)
class SigningCounters:
    """Frames the link's MAVLink 2 signing let through or refused, since it opened.

    ``replayed``: a correct signature on a timestamp no newer than the last one of
    that stream (link id, system, component), or a new stream over a minute old."""

    accepted: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0

    @property
    def refused(self) -> int:
        return self.unsigned + self.bad_signature + self.replayed
