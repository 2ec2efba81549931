"""The artificial network delay of PAPER_NOTES, as a pure function every transport shares.

A prediction that UAV ``sender`` computes at control step k reaches UAV ``receiver`` at step
k + 1 + d, with d drawn uniformly in [0, d_max] from a generator keyed by (seed, sender,
receiver, k). Keying by the message, not by a shared sequence, gives the in-process exchange
and the UDP exchange of separate agent processes the same delays for the same seed.

The generator is numpy's: ``default_rng([seed, 1, sender, receiver, k]).integers(0, d_max + 1)``
(a SeedSequence, PCG64, Lemire's bounded integers). Made for each message it costs 14 us, and
a step of N aircraft sends N (N - 1) messages: a sixth of a 20-aircraft run in one process.
:func:`delay_steps_many` computes the same algorithm for many keys at once with numpy's
integer arrays (250 us for 380 keys, 200 us for 19; fewer than 16 keys are drawn one by one).
A key it cannot do so (a step beyond 32 bits, or the rare first draw that Lemire's method
rejects, a chance of (2**32 - 1 - d_max) mod (d_max + 1) in 2**32) goes to numpy's own
generator, so every d is the same as :func:`delay_steps`'s (``tests/mission/test_delays.py``
compares them on 30,000 keys).
"""

from __future__ import annotations

import numpy as np

__all__ = ["delay_steps", "delay_steps_many", "DelayDraws"]

_U32, _U64 = np.uint32, np.uint64
_LOW32 = _U64(0xFFFFFFFF)
# numpy's SeedSequence (bit_generator.pyx) and PCG64 (pcg64.h) constants
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = _U32(0xCA01F9DD), _U32(0x4973F715)
_PCG_HI, _PCG_LO = _U64(2549297995355413924), _U64(4865540595714422341)
_BATCH_FROM = 16  # keys; fewer are drawn one by one (the arrays' ~190 us of fixed cost is 14 of numpy's 14 us draws)


def _check(max_delay_steps: int, *ids: int) -> None:
    if max_delay_steps < 0:
        raise ValueError(f"max_delay_steps must be >= 0, got {max_delay_steps}")
    if min(ids) < 0:
        raise ValueError(f"seed, sender, receiver and step must be >= 0, got {ids}")


def delay_steps(seed: int, sender: int, receiver: int, step: int, max_delay_steps: int) -> int:
    """d_k in [0, max_delay_steps] for the message ``sender`` -> ``receiver`` stamped at ``step``."""
    _check(max_delay_steps, seed, sender, receiver, step)
    if max_delay_steps == 0:
        return 0
    return int(np.random.default_rng([seed, 1, sender, receiver, step]).integers(0, max_delay_steps + 1))


def delay_steps_many(seed: int, senders, receivers, steps, max_delay_steps: int) -> np.ndarray:
    """``delay_steps`` for every key of the broadcast arrays ``senders``, ``receivers``, ``steps`` (int64 array)."""
    s, r, k = (np.asarray(a, dtype=np.int64) for a in (senders, receivers, steps))
    s, r, k = np.broadcast_arrays(s, r, k)
    shape = s.shape
    s, r, k = s.ravel(), r.ravel(), k.ravel()
    if s.size == 0:
        return np.zeros(shape, dtype=np.int64)
    _check(max_delay_steps, seed, int(s.min()), int(r.min()), int(k.min()))
    if max_delay_steps == 0:
        return np.zeros(shape, dtype=np.int64)
    if s.size < _BATCH_FROM:
        return np.array([delay_steps(seed, a, b, c, max_delay_steps) for a, b, c in zip(s.tolist(), r.tolist(),
                                                                                         k.tolist())],
                        dtype=np.int64).reshape(shape)
    words = [np.full(s.size, w, dtype=_U32) for w in _uint32_words(seed)]
    entropy = [*words, np.ones(s.size, dtype=_U32), s.astype(_U32), r.astype(_U32), k.astype(_U32)]
    first = _first_draw(_seed_state(entropy))
    excl = max_delay_steps + 1
    scaled = (first & _LOW32) * _U64(excl)
    out = (scaled >> _U64(32)).astype(np.int64)
    threshold = (0xFFFFFFFF - max_delay_steps) % excl
    for i in np.flatnonzero(((scaled & _LOW32) < _U64(threshold)) | (k >= 2**32) | (s >= 2**32) | (r >= 2**32)):
        out[i] = delay_steps(seed, int(s[i]), int(r[i]), int(k[i]), max_delay_steps)
    return out.reshape(shape)


class DelayDraws:
    """``delay_steps`` of the messages from ``senders`` vehicles (ids 0..senders - 1) to one receiver, drawn for
    ``block_steps`` steps of every sender at once and kept.

    An agent receives up to N - 1 messages a step; drawn as they come, each step paid the arrays' fixed cost
    again (200 us at 50 aircraft: 4 us a message). A block of 16 steps of 49 senders costs about 0.5 us a key.
    """

    def __init__(self, seed: int, receiver: int, senders: int, max_delay_steps: int, block_steps: int = 16) -> None:
        _check(max_delay_steps, seed, receiver)
        if senders < 1 or block_steps < 1:
            raise ValueError(f"senders and block_steps must be >= 1, got {senders}, {block_steps}")
        self.seed, self.receiver, self.senders = seed, receiver, senders
        self.max_delay_steps, self.block_steps = max_delay_steps, block_steps
        self._rows: dict[int, list[int]] = {}  # step -> d of each sender

    def delays(self, senders: list[int], steps: list[int]) -> list[int]:
        """d of each (sender, step) pair; a sender outside 0..senders - 1 raises IndexError."""
        out = []
        for sender, step in zip(senders, steps):
            row = self._rows.get(step)
            if row is None:
                row = self._draw_from(step)
            if not 0 <= sender < self.senders:
                raise IndexError(f"sender {sender} is not one of the {self.senders} vehicles")
            out.append(row[sender])
        return out

    def _draw_from(self, step: int) -> list[int]:
        """Draw the block of steps from ``step`` on (forgetting the steps a block before it); ``step``'s row."""
        steps = np.arange(step, step + self.block_steps)
        table = delay_steps_many(self.seed, np.arange(self.senders)[None, :], self.receiver, steps[:, None],
                                 self.max_delay_steps)
        self._rows = {k: row for k, row in self._rows.items() if k >= step - self.block_steps}
        self._rows.update(zip(steps.tolist(), table.tolist()))
        return self._rows[step]


def _uint32_words(n: int) -> list[int]:
    """An int as numpy's SeedSequence takes it: its 32-bit words, least significant first ([0] for 0)."""
    out = [n & 0xFFFFFFFF]
    n >>= 32
    while n:
        out.append(n & 0xFFFFFFFF)
        n >>= 32
    return out


def _seed_state(entropy: list[np.ndarray]) -> list[np.ndarray]:
    """SeedSequence(entropy, pool_size=4).generate_state(4, uint64), one key per element of the arrays."""
    hash_const = _INIT_A

    def hashmix(value):
        nonlocal hash_const
        value = value ^ _U32(hash_const)
        hash_const = (hash_const * _MULT_A) & 0xFFFFFFFF
        value = value * _U32(hash_const)
        return value ^ (value >> _U32(16))

    def mix(x, y):
        result = _MIX_L * x - _MIX_R * y
        return result ^ (result >> _U32(16))

    pool = [hashmix(entropy[i]) for i in range(4)]
    for src in range(4):
        for dst in range(4):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    for src in range(4, len(entropy)):
        for dst in range(4):
            pool[dst] = mix(pool[dst], hashmix(entropy[src]))
    hash_b, words = _INIT_B, []
    for i in range(8):
        value = pool[i % 4] ^ _U32(hash_b)
        hash_b = (hash_b * _MULT_B) & 0xFFFFFFFF
        value = value * _U32(hash_b)
        words.append((value ^ (value >> _U32(16))).astype(_U64))
    return [words[2 * i] | (words[2 * i + 1] << _U64(32)) for i in range(4)]


def _first_draw(state: list[np.ndarray]) -> np.ndarray:
    """PCG64 (XSL-RR) seeded with ``state`` as numpy seeds it: its first 64-bit output."""
    seed_hi, seed_lo, seq_hi, seq_lo = state
    inc_hi, inc_lo = (seq_hi << _U64(1)) | (seq_lo >> _U64(63)), (seq_lo << _U64(1)) | _U64(1)
    hi, lo = _add128(inc_hi, inc_lo, seed_hi, seed_lo)  # state 0, one step (0 * a + inc), plus the seed
    hi, lo = _lcg_step(hi, lo, inc_hi, inc_lo)
    hi, lo = _lcg_step(hi, lo, inc_hi, inc_lo)  # the step of the first draw
    x = hi ^ lo
    rot = hi >> _U64(58)
    return (x >> rot) | (x << ((_U64(64) - rot) & _U64(63)))


def _add128(a_hi, a_lo, b_hi, b_lo):
    lo = a_lo + b_lo
    return a_hi + b_hi + (lo < a_lo).astype(_U64), lo


def _lcg_step(hi, lo, inc_hi, inc_lo):
    """(hi, lo) * PCG's multiplier + inc, mod 2**128."""
    a0, a1 = lo & _LOW32, lo >> _U64(32)
    b0, b1 = _PCG_LO & _LOW32, _PCG_LO >> _U64(32)
    p00, p01, p10, p11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    mid = (p00 >> _U64(32)) + (p01 & _LOW32) + (p10 & _LOW32)
    prod_lo = (p00 & _LOW32) | (mid << _U64(32))
    prod_hi = p11 + (p01 >> _U64(32)) + (p10 >> _U64(32)) + (mid >> _U64(32)) + hi * _PCG_LO + lo * _PCG_HI
    return _add128(prod_hi, prod_lo, inc_hi, inc_lo)
