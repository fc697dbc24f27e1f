"""MAVLink 2 signing keys: the file format the CLI takes (``--signing-key FILE``)."""

from __future__ import annotations

import os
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
