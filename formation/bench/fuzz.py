"""Fuzzing the bridge and the tlog reader: generated hostile input, and what it did (``formation fuzz``).

Inputs, drawn with a seed:
- random bytes;
- valid frames of every message id of the dialect, their fields drawn from boundary values
  (0, the type's extremes, NaN, +-infinity, huge floats) and random ones, addressed to the
  vehicle, to another system or to everyone;
- valid frames cut short, and several frames in one datagram.

Against a running bridge (free run, streaming from the start) the report counts: crashes of the
world's loop, stalls (a vehicle silent for more than ``STALL_S``), aircraft whose targets left
their limits, and inputs unaccounted for (datagrams sent but neither read nor counted as
dropped by the kernel). Against the tlog reader: damaged copies of a real-looking log (bit
flips, cuts, insertions), each of which must be read or refused with ``TlogError``, never raise
anything else.
"""

from __future__ import annotations

import math
import random
import select
import socket
import tempfile
import threading
import time
from pathlib import Path
from typing import Iterator, TextIO

from formation.run.sitl import SitlOptions, build_world
from formation.scenario import Scenario
from mavlink.dialect import GCS_COMPONENT, GCS_SYSTEM, mavlink, new_codec
from mavlink.tlog import TlogError, TlogWriter, read_tlog

__all__ = ["STALL_S", "hostile_inputs", "fuzz_bridge", "fuzz_tlog_reader", "run_fuzz"]

STALL_S = 1.0
"""A vehicle that sends nothing for longer than this (it streams at 10 Hz or more) has stalled."""

_INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
               "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
               "uint64_t": (0, 2**64 - 1), "uint8_t_mavlink_version": (0, 255)}
_FLOATS = (0.0, -0.0, math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, 1.0, -1.0)


def _value(kind: str, rng: random.Random, target: int):
    """One numeric field value of MAVLink type ``kind``: a boundary or a random one (char fields: ``_frame``)."""
    if kind in ("float", "double"):
        return rng.choice(_FLOATS) if rng.random() < 0.6 else rng.uniform(-1e6, 1e6)
    low, high = _INT_RANGES[kind]
    return rng.choice((low, high, 0, 1, target, rng.randint(low, high)))


def _frame(codec, cls, rng: random.Random, target: int) -> bytes:
    """A valid frame of message class ``cls`` with drawn fields (packed by ``codec``)."""
    args = []
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # array_lengths follow the wire order
    for name, kind in zip(cls.fieldnames, cls.fieldtypes):
        length = lengths[name]
        if name in ("target_system",):
            args.append(rng.choice((target, 0, target + 1)))
        elif kind == "char":
            args.append(bytes(rng.randrange(32, 127) for _ in range(length or 1)))
        elif length:
            args.append([_value(kind, rng, target) for _ in range(length)])
        else:
            args.append(_value(kind, rng, target))
    return bytes(cls(*args).pack(codec, force_mavlink1=False))


def hostile_inputs(count: int, seed: int, target: int = 1) -> Iterator[tuple[str, bytes]]:
    """``count`` datagrams of hostile input, each with its kind (see the module's doc)."""
    rng = random.Random(seed)
    codec = new_codec(GCS_SYSTEM, GCS_COMPONENT)
    classes = [mavlink.mavlink_map[k] for k in sorted(mavlink.mavlink_map)]
    for k in range(count):
        kind = rng.random()
        if kind < 0.2:
            yield "random bytes", bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
            continue
        frame = _frame(codec, classes[k % len(classes)] if kind < 0.8 else rng.choice(classes), rng, target)
        if kind < 0.8:
            yield "valid frame", frame
        elif kind < 0.9:
            yield "cut frame", frame[:rng.randrange(1, len(frame))]
        else:
            yield "frames together", frame + _frame(codec, rng.choice(classes), rng, target)


def fuzz_bridge(scenario: Scenario, count: int, seed: int, out_dir: Path, base_port: int) -> dict:
    """``count`` hostile datagrams into vehicle 1 of a free-running bridge; crashes, stalls, limits, accounting."""
    world = build_world(scenario, SitlOptions(out_dir=out_dir, base_port=base_port, lockstep=False, speedup=1.0,
                                              start_when_guided=0))
    listeners = []
    for i in range(len(world.endpoints)):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", base_port + 10 * i))
        s.setblocking(False)
        listeners.append(s)
    stop, failures = threading.Event(), []

    def serve() -> None:
        try:
            world.run(stop.is_set)
        except BaseException as exc:  # a crash of the loop is what this measures
            failures.append(repr(exc))

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    last_heard = [time.monotonic()] * len(listeners)
    longest = [0.0] * len(listeners)
    out_of_limits = 0
    sent = 0
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    target = ("127.0.0.1", world.endpoints[0].local_port)
    kinds: dict[str, int] = {}
    try:
        for n, (kind, data) in enumerate(hostile_inputs(count, seed)):
            raw.sendto(data, target)
            sent += 1
            kinds[kind] = kinds.get(kind, 0) + 1
            if n % 200 == 0:
                out_of_limits += _check(world)
                _listen(listeners, last_heard, longest)
                time.sleep(0.002)  # a fast sender, not a flood (the flood has its own test)
        # What is still queued gets read. The kernel reports its drops with each datagram it queues
        # (SO_RXQ_OVFL): those after the last one queued (the burst ended on a full buffer, the world
        # busy) would go unreported. A heartbeat every 0.1 s meanwhile is queued once there is room,
        # and carries the final count.
        codec = new_codec(GCS_SYSTEM, GCS_COMPONENT)
        beat = codec.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(codec)
        hostile, end, next_beat = sent, time.monotonic() + 2.0, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= next_beat:
                raw.sendto(beat, target)
                sent += 1
                next_beat = time.monotonic() + 0.1
            _listen(listeners, last_heard, longest)
            time.sleep(0.01)
        time.sleep(0.2)  # the last heartbeat read
    finally:
        stop.set()
        thread.join(timeout=10)
        raw.close()
        for s in listeners:
            s.close()
        world.close()
    c = world.endpoints[0].counters
    return {"inputs": hostile, "by_kind": kinds, "crashes": len(failures) + (1 if thread.is_alive() else 0),
            "crash_reasons": failures, "stalls": sum(gap > STALL_S for gap in longest),
            "longest_silence_s": max(longest), "out_of_limits": out_of_limits,
            "unaccounted": sent - c.datagrams_in - c.datagrams_dropped, "datagrams_read": c.datagrams_in,
            "datagrams_dropped": c.datagrams_dropped, "frames_decoded": c.frames_in, "bad_data": c.bad_data,
            "unknown_messages": c.unknown_messages, "nacked_commands": world.endpoints[0].plane.counters.nacked_commands}


def _listen(listeners, last_heard, longest) -> None:
    """Drain every vehicle's telemetry; track each one's longest silence."""
    ready, _, _ = select.select(listeners, [], [], 0)
    now = time.monotonic()
    for i, s in enumerate(listeners):
        if s in ready:
            while True:
                try:
                    s.recv(65535)
                except BlockingIOError:
                    break
            last_heard[i] = now
        longest[i] = max(longest[i], now - last_heard[i])


def _check(world) -> int:
    """How many vehicles hold a target outside their limits now."""
    bad = 0
    for e in world.endpoints:
        p, lim = e.plane, e.plane.limits
        ok = (lim.airspeed_min_m_s <= p.target_airspeed_m_s <= lim.airspeed_max_m_s
              and abs(math.degrees(p.target_roll_rad)) <= lim.roll_max_deg + 1e-9
              and lim.altitude_min_m <= p.target_altitude_m <= lim.altitude_max_m)
        bad += not ok
    return bad


def fuzz_tlog_reader(count: int, seed: int) -> dict:
    """``count`` damaged copies of a tlog: each read or refused with TlogError; anything else is a crash."""
    rng = random.Random(seed)
    codec = new_codec(1, 1)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base.tlog"
        with TlogWriter(base) as tlog:
            for i in range(300):
                if i % 2:
                    msg = codec.attitude_encode(100 * i, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
                else:
                    msg = codec.heartbeat_encode(1, 3, 0, 0, 0)
                tlog.write(1_700_000_000_000_000 + 100_000 * i, msg.pack(codec))
        good = base.read_bytes()
        read = refused = 0
        crashes: list[str] = []
        path = Path(tmp) / "damaged.tlog"
        for _ in range(count):
            data = bytearray(good)
            for _ in range(rng.randrange(1, 20)):
                mutation = rng.random()
                if mutation < 0.6 and data:
                    i = rng.randrange(len(data))
                    data[i] ^= 1 << rng.randrange(8)
                elif mutation < 0.8 and data:
                    del data[rng.randrange(len(data)):]
                else:
                    i = rng.randrange(len(data) + 1)
                    data[i:i] = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
            path.write_bytes(bytes(data))
            try:
                read_tlog(path, keep_frames=True)
                read += 1
            except TlogError:
                refused += 1
            except Exception as exc:  # what this counts
                crashes.append(repr(exc))
    return {"inputs": count, "read": read, "refused": refused, "crashes": len(crashes), "crash_reasons": crashes[:5]}


def run_fuzz(scenario: Scenario, *, count: int, seed: int, base_port: int, stream: TextIO) -> dict:
    """Both fuzzers, printed to ``stream``; returns their figures."""
    print(f"fuzzing the bridge ({scenario.name}, {scenario.plant_spec}) with {count} inputs ...", file=stream, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        bridge = fuzz_bridge(scenario, count, seed, Path(tmp), base_port)
    print(f"  bridge: {bridge['inputs']} inputs ({bridge['by_kind']}); crashes {bridge['crashes']}, stalls "
          f"{bridge['stalls']} (longest silence {bridge['longest_silence_s']:.2f} s), out of limits "
          f"{bridge['out_of_limits']}, unaccounted {bridge['unaccounted']} (read {bridge['datagrams_read']}, "
          f"dropped by the kernel {bridge['datagrams_dropped']}; {bridge['frames_decoded']} frames decoded, "
          f"{bridge['bad_data']} bad data, {bridge['unknown_messages']} unknown, {bridge['nacked_commands']} NACKed)",
          file=stream, flush=True)
    reader = fuzz_tlog_reader(max(1, count // 20), seed)
    print(f"  tlog reader: {reader['inputs']} damaged logs; read {reader['read']}, refused {reader['refused']}, "
          f"crashes {reader['crashes']}", file=stream, flush=True)
    return {"bridge": bridge, "tlog_reader": reader}
