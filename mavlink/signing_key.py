"""MAVLink 2 signing keys as users write them (hex or a passphrase), shared by the vehicles and the agents.

Imports no dialect, so that reading a scenario file (which may name a key) does not load pymavlink.
"""

from __future__ import annotations

import hashlib

__all__ = ["parse_signing_key"]


def parse_signing_key(text: str) -> bytes:
    """32 key bytes from 64 hex digits, or from a passphrase hashed with SHA-256 (as MAVProxy's ``signing setup`` does)."""
    text = text.strip()
    if not text:
        raise ValueError("empty signing key")
    try:
        raw = bytes.fromhex(text)
    except ValueError:
        raw = b""
    return raw if len(raw) == 32 else hashlib.sha256(text.encode("utf-8")).digest()
