"""Neighbour predictions over UDP: publish to the neighbours, receive with the paper's delay.

Each agent listens on its own UDP port and sends each prediction (one MAVLink 2 frame,
``agent/prediction_message.py``, signed when a key is set) to every neighbour's port, every
step to those within reach and every ``heartbeat_steps`` steps to those provably out of it
(``publish``'s ``far_ids``, from ``agent.reach``): the traffic grows with the neighbours in
reach, not with N squared.
The receiving side applies the artificial delay of PAPER_NOTES before the NMPC sees a
message: d in [0, d_max] control steps from ``mission.delays.delay_steps`` (seeded, keyed by
sender, receiver and step), so a prediction stamped at step k becomes visible at step
k + 1 + d:
- in lockstep, in simulated time: it is released at the first own step whose time is
  >= stamp + (1 + d) Ts;
- in free run, in wall time: it is released (1 + d) Ts / speedup after it arrived, minus the
  one step the network already took.
The link can also lose, duplicate and reorder messages (seeded; ``LinkFaults``). Released predictions go
to a ``NeighbourTable``, which keeps them by neighbour and drops those older than the timeout.

A prediction that no neighbour of this scenario could have sent is refused and counted
(``LinkStats.implausible``) before anything is computed from it: a sample time other than the
scenario's, a point count other than N + 1 (when ``points`` is given), a sender that is not
one of the ``vehicles``, a stamp off the sample grid or more than ``FUTURE_STEPS`` steps ahead
of the receiver's time, positions beyond ``MAX_POSITION_M``. (One fake prediction with a
sample time of 1e-6 s once made every agent extend it step by step for (t - stamp) / Ts
steps, and the simulated clock stopped.)
"""

from __future__ import annotations

import heapq
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from agent.prediction_message import (
    decode_prediction,
    encode_prediction,
    plain_prediction_rows,
    plain_predictions,
    predictions_from_rows,
)
from controller.neighbours import NeighbourPrediction, NeighbourTable
from mavlink.dialect import ONBOARD_COMPONENT, mavlink, new_codec, reset_parser
from mavlink.signing import enable_signing
from mission.delays import DelayDraws, delay_steps_many

__all__ = ["LinkFaults", "NeighbourLink", "LinkStats", "FUTURE_STEPS", "MAX_POSITION_M"]

FUTURE_STEPS = 2
"""A neighbour may be this many steps ahead of the receiver (its step came first); more is refused."""
MAX_POSITION_M = 1.0e7
"""Farther from the formation's origin than this (10,000 km) is no aircraft of the scenario."""
PLAUSIBLE_AT_ONCE_FROM = 8
"""Predictions of a step judged plausible together; fewer are judged one by one."""


@dataclass(frozen=True)
class LinkFaults:
    """Faults injected on the receiving side, for tests."""

    loss: float = 0.0
    """Probability that a prediction is lost."""
    duplicate: float = 0.0
    """Probability that a prediction comes twice."""
    reorder: float = 0.0
    """Probability that a prediction is held 1-2 control steps longer, so that later ones overtake it."""

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"LinkFaults.{name} must be within [0, 1], got {getattr(self, name)}")


@dataclass
class LinkStats:
    """What the link sent, received, dropped and released; ``delays`` holds every drawn delay in steps."""

    sent: int = 0
    received: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    refused: int = 0
    bad: int = 0
    implausible: int = 0
    released: int = 0
    held_back: int = 0
    """Predictions not sent to a neighbour out of reach (between heartbeats)."""
    delays: list = field(default_factory=list)


class NeighbourLink:
    """One agent's side of the exchange: ``publish`` after each solve, ``poll`` before each step."""

    def __init__(self, vehicle_id: int, *, listen_port: int, peers: list[tuple[str, int]], seed: int,
                 max_delay_steps: int, timeout_s: float, lockstep: bool = True, speedup: float = 1.0,
                 faults: LinkFaults = LinkFaults(), signing_key: bytes | None = None, host: str = "127.0.0.1",
                 points: int | None = None, vehicles: int | None = None, peer_ids: list[int] | None = None,
                 heartbeat_steps: int = 1) -> None:
        if peer_ids is not None and len(peer_ids) != len(peers):
            raise ValueError(f"peer_ids must name every peer: {len(peer_ids)} ids for {len(peers)} peers")
        if heartbeat_steps < 1:
            raise ValueError(f"heartbeat_steps must be >= 1, got {heartbeat_steps}")
        self.vehicle_id = vehicle_id
        self.peers = peers
        self.peer_ids = peer_ids
        self.heartbeat_steps = heartbeat_steps
        self.seed = seed
        self.max_delay_steps = max_delay_steps
        self.lockstep = lockstep
        self.speedup = speedup
        self.faults = faults
        self.points = points
        self.vehicles = vehicles
        self.table = NeighbourTable(vehicle_id, timeout_s)
        self.stats = LinkStats()
        self._rng = np.random.default_rng([seed, 2, vehicle_id])
        self._held: list[tuple[float, int, NeighbourPrediction]] = []  # (release time, order, message)
        self._order = 0
        self._draws = DelayDraws(seed, vehicle_id, vehicles, max_delay_steps) if vehicles else None
        self.codec = new_codec(vehicle_id + 1, ONBOARD_COMPONENT)
        if signing_key is not None:
            enable_signing(self.codec, signing_key, allow_unsigned=frozenset())
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.bind((host, listen_port))
        except OSError as exc:
            self.sock.close()
            raise OSError(f"UAV{vehicle_id + 1}: cannot bind the neighbour port udp {host}:{listen_port}: "
                          f"{exc.strerror}") from None
        self.sock.setblocking(False)

    def publish(self, prediction: NeighbourPrediction, far_ids: frozenset[int] = frozenset()) -> None:
        """Send ``prediction`` to every neighbour (one that is not listening is the network's loss); to those of
        ``far_ids`` (out of reach; needs ``peer_ids``) only on the heartbeat steps."""
        frame = encode_prediction(self.codec, prediction).pack(self.codec)
        step = int(round(prediction.stamp_s / prediction.sample_time_s))
        heartbeat = step % self.heartbeat_steps == 0
        for i, peer in enumerate(self.peers):
            if not heartbeat and self.peer_ids is not None and self.peer_ids[i] in far_ids:
                self.stats.held_back += 1
                continue
            try:
                self.sock.sendto(frame, peer)
                self.stats.sent += 1
            except OSError:
                pass  # a neighbour that is not listening (yet, or any more) is the network's loss

    def take_in(self, now_s: float, sample_time_s: float) -> int:
        """Read what arrived (judged plausible against ``now_s``) into the delay queue; returns ``stats.received``.

        The seeded delays are drawn for many messages at once (the same d as one by one): those of every sender
        for 16 steps ahead when the scenario's ``vehicles`` are known (``mission.delays.DelayDraws``), else those
        of everything read now.
        """
        datagrams = []
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            datagrams.append(data)
        arrived = self._decoded(datagrams, sample_time_s, now_s)
        if arrived:
            steps = [int(round(p.stamp_s / sample_time_s)) for p in arrived]
            senders = [p.vehicle_id for p in arrived]
            if self._draws is not None:  # every sender plausible: one of the vehicles
                delays = self._draws.delays(senders, steps)
            else:
                delays = delay_steps_many(self.seed, senders, self.vehicle_id, steps, self.max_delay_steps).tolist()
            for prediction, d in zip(arrived, delays):
                self._hold(prediction, d, sample_time_s)
        return self.stats.received

    def poll(self, now_s: float, sample_time_s: float) -> list[NeighbourPrediction]:
        """Take in what arrived, release what is due at ``now_s``; returns the table's fresh predictions."""
        self.take_in(now_s, sample_time_s)
        clock = now_s if self.lockstep else time.monotonic()
        while self._held and self._held[0][0] <= clock + 1e-9:
            _, _, prediction = heapq.heappop(self._held)
            self.stats.released += 1
            self.table.receive(prediction)
        return self.table.fresh(now_s)

    def _plausible(self, p: NeighbourPrediction, sample_time_s: float, now_s: float) -> bool:
        """Whether ``p`` could come from a neighbour of this scenario (see the module's doc)."""
        if abs(p.sample_time_s - sample_time_s) > 1e-9 * sample_time_s:
            return False
        if self.points is not None and len(p.positions_ne) != self.points:
            return False
        if self.vehicles is not None and not 0 <= p.vehicle_id < self.vehicles:
            return False
        steps = p.stamp_s / sample_time_s
        if abs(steps - round(steps)) > 1e-3 or p.stamp_s > now_s + FUTURE_STEPS * sample_time_s + 1e-9:
            return False
        return bool(np.abs(p.positions_ne).max() <= MAX_POSITION_M)

    def _decoded(self, datagrams: list[bytes], sample_time_s: float, now_s: float) -> list[NeighbourPrediction]:
        """The plausible predictions of the datagrams from the neighbours, in order (the rest counted as refused, bad
        or implausible). Unsigned predictions and nothing else in a datagram take the fast path: a step's datagrams
        read as one table when each is one full prediction frame (``plain_predictions``), else all such datagrams'
        frames read at once (``predictions_from_rows``), the same predictions either way; any other datagram
        pymavlink's."""
        fast = self.codec.signing.secret_key is None
        candidates = plain_predictions(datagrams) if fast else None
        if candidates is None:
            candidates, rows = [], []
            for data in datagrams:
                plain = plain_prediction_rows(data) if fast else None
                if plain is not None:
                    rows.extend(plain)
                    continue
                candidates.extend(predictions_from_rows(rows))  # those before this datagram first: the order kept
                rows = []
                candidates.extend(self._parsed(data))
            candidates.extend(predictions_from_rows(rows))
        others = []
        for prediction in candidates:
            if prediction is None or prediction.vehicle_id < 0:  # system id 0 is no vehicle
                self.stats.bad += 1
            elif prediction.vehicle_id != self.vehicle_id:
                others.append(prediction)
        out = [p for p, ok in zip(others, self._plausible_all(others, sample_time_s, now_s)) if ok]
        self.stats.implausible += len(others) - len(out)
        return out

    def _plausible_all(self, predictions: list[NeighbourPrediction], sample_time_s: float, now_s: float) -> list[bool]:
        """``_plausible`` of each of ``predictions``: the same answers, all at once from ``PLAUSIBLE_AT_ONCE_FROM`` on
        (46 predictions of a 50-aircraft formation's step: 55 against 147 us one by one)."""
        if len(predictions) < PLAUSIBLE_AT_ONCE_FROM:
            return [self._plausible(p, sample_time_s, now_s) for p in predictions]
        counts = [len(p.positions_ne) for p in predictions]
        ids = np.array([p.vehicle_id for p in predictions])
        stamps = np.array([p.stamp_s for p in predictions])
        steps = stamps / sample_time_s
        refused = (np.abs(np.array([p.sample_time_s for p in predictions]) - sample_time_s) > 1e-9 * sample_time_s) \
            | (np.abs(steps - np.round(steps)) > 1e-3) | (stamps > now_s + FUTURE_STEPS * sample_time_s + 1e-9)
        if self.points is not None:
            refused |= np.array(counts) != self.points
        if self.vehicles is not None:
            refused |= (ids < 0) | (ids >= self.vehicles)
        if min(counts) == max(counts):
            farthest = np.abs(np.array([p.positions_ne for p in predictions])).max(axis=(1, 2))
        else:
            farthest = np.array([np.abs(p.positions_ne).max() for p in predictions])
        return (~refused & (farthest <= MAX_POSITION_M)).tolist()

    def _parsed(self, data: bytes) -> list[NeighbourPrediction | None]:
        """What pymavlink parses of one datagram, as predictions (None: a message that is none); bad data and refused
        signatures counted."""
        try:
            messages = self.codec.parse_buffer(data) or []
        except Exception:
            self.stats.bad += 1
            messages = []
        reset_parser(self.codec)
        out = []
        for msg in messages:
            if isinstance(msg, mavlink.MAVLink_bad_data):
                if msg.reason == "Invalid signature":
                    self.stats.refused += 1
                else:
                    self.stats.bad += 1
                continue
            out.append(decode_prediction(msg))
        return out

    def _hold(self, prediction: NeighbourPrediction, d: int, sample_time_s: float) -> None:
        """Queue one plausible prediction, its seeded delay ``d``, for release (after the injected faults)."""
        self.stats.received += 1
        if self.faults.loss and self._rng.random() < self.faults.loss:
            self.stats.lost += 1
            return
        copies = 2 if self.faults.duplicate and self._rng.random() < self.faults.duplicate else 1
        self.stats.duplicated += copies - 1
        self.stats.delays.append(d)
        if self.faults.reorder and self._rng.random() < self.faults.reorder:
            self.stats.reordered += 1
            d += int(self._rng.integers(1, 3))
        if self.lockstep:
            release = prediction.stamp_s + (1 + d) * sample_time_s
        else:
            release = time.monotonic() + d * sample_time_s / self.speedup
        for _ in range(copies):
            heapq.heappush(self._held, (release, self._order, prediction))
            self._order += 1

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()
