"""MAVLink 2 signing keys as users write them (hex or a passphrase), shared by the vehicles and the agents.

Imports no dialect, so that reading a scenario file (which may name a key) does not load pymavlink.
"""

from __future__ import annotations

import hashlib
import re

__all__ = ["parse_signing_key"]

_HEX = re.compile(r"^[0-9a-fA-F]+$")


def parse_signing_key(text: str) -> bytes:
    """32 key bytes from 64 hex digits, or from a passphrase hashed with SHA-256 (as MAVProxy's ``signing setup`` does).

    A run of hex digits that is not 64 long (55 to 73) is refused, not hashed: it is a hex key
    with a digit too many or too few, and hashing it would give a key nobody else holds.
    """
    text = text.strip()
    if not text:
        raise ValueError("empty signing key")
    if _HEX.match(text) and len(text) != 64 and 55 <= len(text) <= 73:
        raise ValueError(f"a hex signing key has 64 digits, this one {len(text)} (a passphrase would not be all hex digits)")
    try:
        raw = bytes.fromhex(text)
    except ValueError:
        raw = b""
    return raw if len(raw) == 32 else hashlib.sha256(text.encode("utf-8")).digest()
