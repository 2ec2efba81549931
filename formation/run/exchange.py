"""The in-memory network between vehicles, with the delay semantics of PAPER_NOTES.

A message published at step k reaches each other vehicle at step k + 1 + d, with d from
``mission.delays.delay_steps`` (seeded, keyed by sender, receiver and step: the UDP exchange
of the agents draws the same d). Messages are immutable values (what a network could
carry); nothing else is shared.
"""

from __future__ import annotations

from collections import defaultdict

from mission.delays import delay_steps

__all__ = ["DelayedExchange"]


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

    def publish(self, step: int, sender: int, message) -> None:
        """Send ``message`` from ``sender`` at ``step`` to every other vehicle, each due at step + 1 + d."""
        for receiver in self.vehicle_ids:
            if receiver == sender:
                continue
            d = delay_steps(self.seed, sender, receiver, step, self.max_delay_steps)
            self.delays.append(d)
            self._pending[(step + 1 + d, receiver)].append(message)
            self.sent += 1

    def deliver(self, step: int, receiver: int) -> list:
        """Messages arriving at ``receiver`` at ``step`` (each is delivered once)."""
        return self._pending.pop((step, receiver), [])
