"""The artificial network delay of PAPER_NOTES, as a pure function every transport shares.

A prediction that UAV ``sender`` computes at control step k reaches UAV ``receiver`` at step
k + 1 + d, with d drawn uniformly in [0, d_max] from a generator keyed by (seed, sender,
receiver, k). Keying by the message, not by a shared sequence, gives the in-process exchange
and the UDP exchange of separate agent processes the same delays for the same seed.
"""

from __future__ import annotations

import numpy as np

__all__ = ["delay_steps"]


def delay_steps(seed: int, sender: int, receiver: int, step: int, max_delay_steps: int) -> int:
    """d_k in [0, max_delay_steps] for the message ``sender`` -> ``receiver`` stamped at ``step``."""
    if max_delay_steps < 0:
        raise ValueError(f"max_delay_steps must be >= 0, got {max_delay_steps}")
    if min(seed, sender, receiver, step) < 0:
        raise ValueError(f"seed, sender, receiver and step must be >= 0, got {(seed, sender, receiver, step)}")
    if max_delay_steps == 0:
        return 0
    return int(np.random.default_rng([seed, 1, sender, receiver, step]).integers(0, max_delay_steps + 1))
