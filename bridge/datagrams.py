"""MAVLink frames gathered into UDP datagrams, as ArduPilot's UDP link sends what its buffer holds.

A vehicle's messages of one moment go out as few datagrams as possible, each at most
``DATAGRAM_BYTES_MAX`` bytes and holding whole frames in their order: a frame never spans
datagrams (the receiving side, pymavlink or the endpoint itself, drops a datagram's
truncated tail). Each datagram costs the sender a ``sendto`` and wakes the receiver once:
one frame a datagram was 32 system calls a control step for five vehicles, a third of the
bridge's time outside JSBSim.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

__all__ = ["DATAGRAM_BYTES_MAX", "datagrams"]

DATAGRAM_BYTES_MAX = 1472
"""The largest UDP payload an Ethernet frame carries unfragmented (1500 - 20 IP - 8 UDP): a datagram that crosses
to another host (the bridge and the agents on different machines) is never split by IP."""


def datagrams(frames: Iterable[bytes], limit: int = DATAGRAM_BYTES_MAX) -> Iterator[bytes]:
    """``frames`` joined in order into datagrams of at most ``limit`` bytes (a larger frame goes alone)."""
    if limit <= 0:
        raise ValueError(f"datagram limit must be > 0 bytes, got {limit!r}")
    batch: list[bytes] = []
    size = 0
    for frame in frames:
        if batch and size + len(frame) > limit:
            yield b"".join(batch)
            batch, size = [], 0
        batch.append(frame)
        size += len(frame)
    if batch:
        yield b"".join(batch)
