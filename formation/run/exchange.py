"""The in-memory network between vehicles, with the delay semantics of PAPER_NOTES.

A message published at step k reaches each other vehicle at step k + 1 + d, with d from
``mission.delays.delay_steps`` (seeded, keyed by sender, receiver and step: the UDP exchange
of the agents draws the same d), drawn for a block of steps at once (``delay_steps_many``).
Messages are immutable values (what a network could carry); nothing else is shared.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from mission.delays import delay_steps_many

__all__ = ["DelayedExchange"]


_KEYS_AT_ONCE = 512
_MAX_BLOCK_STEPS = 64


class DelayedExchange:
    """The messages in flight between ``vehicle_ids``, each due at the step its delay says.

    ``sent`` counts deliveries scheduled (one per receiver) and ``delays`` lists their d, in
    the order they were drawn. ``max_delay_steps`` < 0 is refused (ValueError).
    """

    def __init__(self, vehicle_ids: tuple[int, ...], max_delay_steps: int, seed: int) -> None:
        if max_delay_steps < 0:
            raise ValueError(f"max_delay_steps must be >= 0, got {max_delay_steps}")
        self.vehicle_ids = vehicle_ids
        self.max_delay_steps = max_delay_steps
        self.seed = seed
        self._pending: dict[tuple[int, int], list] = defaultdict(list)  # (step, receiver) -> messages
        self.sent = 0
        self.delays: list[int] = []
        self._step_delays: tuple[int, np.ndarray] | None = None  # (first step, d [step, sender, receiver] of a block)

    def publish(self, step: int, sender: int, message) -> None:
        """Send ``message`` from ``sender`` at ``step`` to every other vehicle, each due at step + 1 + d."""
        if sender in self.vehicle_ids:
            row = self._delays_at(step)[self.vehicle_ids.index(sender)]
        else:  # a sender outside the table: its own row
            row = delay_steps_many(self.seed, sender, np.asarray(self.vehicle_ids, dtype=np.int64), step,
                                   self.max_delay_steps)
        for receiver, d in zip(self.vehicle_ids, row.tolist()):
            if receiver == sender:
                continue
            self.delays.append(d)
            self._pending[(step + 1 + d, receiver)].append(message)
            self.sent += 1

    def _delays_at(self, step: int) -> np.ndarray:
        """d of every (sender, receiver) of ``vehicle_ids`` at ``step``, drawn for a block of steps at once (at
        least ``_KEYS_AT_ONCE`` keys: the arrays' fixed cost, about 190 us, was most of a small fleet's step)."""
        if self._step_delays is None or not self._step_delays[0] <= step < self._step_delays[0] + len(self._step_delays[1]):
            ids = np.asarray(self.vehicle_ids, dtype=np.int64)
            block = max(1, min(_MAX_BLOCK_STEPS, -(-_KEYS_AT_ONCE // ids.size ** 2)))
            steps = np.arange(step, step + block, dtype=np.int64)
            self._step_delays = (step, delay_steps_many(self.seed, ids[None, :, None], ids[None, None, :],
                                                         steps[:, None, None], self.max_delay_steps))
        first, table = self._step_delays
        return table[step - first]

    def deliver(self, step: int, receiver: int) -> list:
        """Messages arriving at ``receiver`` at ``step`` (each is delivered once)."""
        return self._pending.pop((step, receiver), [])
