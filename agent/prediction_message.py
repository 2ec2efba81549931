"""The neighbour prediction on the wire: one MAVLink 2 DEBUG_FLOAT_ARRAY (#350) per message.

Why this message: a prediction is N + 1 positions plus what the priority rule needs (the
tracking error and whether the UAV is avoiding an obstacle). TRAJECTORY_REPRESENTATION_WAYPOINTS
holds 5 points and has no field for the priority data; DEBUG_FLOAT_ARRAY is a common-dialect
message that pymavlink, mavlogdump.py and MAVExplorer decode as they are.

Layout (``name`` = "FMLPRED", ``array_id`` = format version 1):
    header: system id = the sending UAV's vehicle id + 1 (its MAVLink system id)
    time_usec = stamp of the prediction (the state's time), microseconds
    data[0] = Ts (s)            data[1] = N + 1 (points)
    data[2] = distance error in whole cm (the priority rule's resolution: exact in float32, so
              that every vehicle computes the sender's priority key exactly as the sender does)
    data[3] = 1 if avoiding an obstacle else 0
    data[4 + 2 n], data[5 + 2 n] = north, east (m, formation frame) of point n = 0..N
    the rest: NaN
Positions travel as float32: 0.5 mm resolution at 5 km from the origin.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from controller.neighbours import NeighbourPrediction
from controller.priority import ERROR_RESOLUTION_M
from mavlink.dialect import FRAME_HEADER, frame_crc, intact_frames, mavlink, message_name

__all__ = ["PREDICTION_NAME", "FORMAT_VERSION", "MAX_POINTS", "encode_prediction", "decode_prediction",
           "prediction_from_fields", "plain_prediction_fields",
           "plain_prediction_rows", "predictions_from_rows", "plain_predictions"]

PREDICTION_NAME = "FMLPRED"
FORMAT_VERSION = 1
_HEADER = 4
_SLOTS = 58
MAX_POINTS = (_SLOTS - _HEADER) // 2


def encode_prediction(codec: "mavlink.MAVLink", prediction: NeighbourPrediction):
    """The DEBUG_FLOAT_ARRAY message carrying ``prediction`` (pack it with ``codec``)."""
    points = np.asarray(prediction.positions_ne, dtype=float)
    if len(points) > MAX_POINTS:
        raise ValueError(f"a prediction of {len(points)} points does not fit ({MAX_POINTS} at most)")
    data = [math.nan] * _SLOTS
    data[0:4] = [prediction.sample_time_s, float(len(points)),
                 float(round(prediction.distance_error_m / ERROR_RESOLUTION_M)), 1.0 if prediction.avoiding_obstacle else 0.0]
    data[_HEADER:_HEADER + 2 * len(points)] = points.reshape(-1).tolist()
    return codec.debug_float_array_encode(int(round(prediction.stamp_s * 1e6)), PREDICTION_NAME.encode("ascii"),
                                          FORMAT_VERSION, data)


def decode_prediction(msg) -> NeighbourPrediction | None:
    """The prediction in a DEBUG_FLOAT_ARRAY, or None if the message is not one (or is malformed)."""
    if msg.get_type() != "DEBUG_FLOAT_ARRAY":
        return None
    return prediction_from_fields(msg.get_srcSystem(), msg.time_usec, msg.array_id, msg.name, msg.data)


def prediction_from_fields(system_id: int, time_usec: int, array_id: int, name, data) -> NeighbourPrediction | None:
    """The prediction a DEBUG_FLOAT_ARRAY's fields carry (its sender's system id first), or None if they are no
    prediction of this format (or a malformed one)."""
    if array_id != FORMAT_VERSION or message_name(name) != PREDICTION_NAME:
        return None
    n = data[1]
    if not (math.isfinite(n) and n == int(n) and 2 <= n <= MAX_POINTS):
        return None
    n = int(n)
    try:
        return NeighbourPrediction.from_flat(system_id - 1, time_usec * 1e-6, float(data[0]), data[_HEADER:_HEADER + 2 * n],
                                             float(data[2]) * ERROR_RESOLUTION_M, data[3] == 1.0)
    except ValueError:  # non-finite positions, negative error, bad sample time
        return None


_MSG = mavlink.MAVLink_debug_float_array_message
_PAYLOAD = struct.Struct(_MSG.unpacker.format)  # the wire order: time_usec, array_id, name, data
_CRC_EXTRA = bytes([_MSG.crc_extra])
_NAME_FIELD = PREDICTION_NAME.encode("ascii").ljust(10, b"\0")
_NAME_AT = 10  # after time_usec (8 bytes) and array_id (2)
_BATCH_FROM = 12  # rows; fewer are read one by one (``predictions_from_rows``)
_ROW = np.dtype([("time_usec", "<u8"), ("array_id", "<u2"), ("name", "S10"), ("data", "<f4", (_SLOTS,))])
"""A payload as numpy reads it: the wire's fields in the wire's order (``_PAYLOAD``; a test holds them equal)."""
_FRAME = np.dtype([("head", "V5"), ("system", "u1"), ("component", "u1"), ("msg_id", "V3"), ("payload", _ROW),
                   ("crc", "<u2")])
"""A whole unsigned MAVLink 2 frame of a full-length payload (``FRAME_HEADER``, the payload, the CRC)."""
_FULL_HEAD = np.array([mavlink.PROTOCOL_MARKER_V2, _PAYLOAD.size, 0], dtype=np.uint8)  # STX, length, no incompat flags
_MSG_ID_BYTES = np.frombuffer(_MSG.id.to_bytes(3, "little"), dtype=np.uint8)
_NAME_IN_FRAME = slice(FRAME_HEADER.size + _NAME_AT, FRAME_HEADER.size + _NAME_AT + len(_NAME_FIELD))
_NAME_BYTES = np.frombuffer(_NAME_FIELD, dtype=np.uint8)


def plain_prediction_rows(data: bytes) -> list[tuple[int, bytes]] | None:
    """(system id, payload zero-filled to its full 252 bytes) of each frame of ``data``, when ``data`` is nothing but
    intact, unsigned MAVLink 2 DEBUG_FLOAT_ARRAY frames named FMLPRED; None for anything else (to be parsed by
    pymavlink).

    The neighbour link's fast path, the same fields pymavlink decodes (its payload layout, its
    CRC, its zero-filled truncated tail) at a fifth of the cost: each agent reads every neighbour's
    prediction every step.
    """
    frames = intact_frames(memoryview(data))
    if frames is None:
        return None
    out = []
    for at, end, header in frames:
        length = header[1]
        if header[7] | header[8] << 16 != _MSG.id or length > _PAYLOAD.size:
            return None
        payload = data[at + FRAME_HEADER.size:end - 2]
        if length < _PAYLOAD.size:
            payload += bytes(_PAYLOAD.size - length)
        if not payload.startswith(_NAME_FIELD, _NAME_AT):  # another array, or a name pymavlink might read otherwise:
            return None                                      # its parser decides
        out.append((header[5], payload))
    return out


def plain_prediction_fields(data: bytes) -> list[tuple] | None:
    """(system id, time_usec, array_id, name, data) of each frame of ``data`` that ``plain_prediction_rows`` reads;
    None when it reads none."""
    rows = plain_prediction_rows(data)
    return None if rows is None else [(system, *_unpacked(payload)) for system, payload in rows]


def _unpacked(payload: bytes) -> tuple:
    """(time_usec, array_id, name, data) of a full-length payload."""
    time_usec, array_id, name, *floats = _PAYLOAD.unpack(payload)
    return time_usec, array_id, name, floats


def predictions_from_rows(rows: list[tuple[int, bytes]]) -> list[NeighbourPrediction | None]:
    """``prediction_from_fields`` of each of ``plain_prediction_rows``' rows, all at once: the same predictions, and
    None where it gives None.

    numpy's calls cost about 60 us whatever the rows, then 2 us a row, against 7.5 us a row one by one: fewer
    than ``_BATCH_FROM`` rows (a step of a small formation) are read one by one.
    """
    if len(rows) < _BATCH_FROM:
        return [prediction_from_fields(system, *_unpacked(payload)) for system, payload in rows]
    return _from_table([system for system, _ in rows], np.frombuffer(b"".join(payload for _, payload in rows),
                                                                     dtype=_ROW))


def plain_predictions(datagrams: list[bytes]) -> list[NeighbourPrediction | None] | None:
    """``predictions_from_rows`` of the rows of all ``datagrams``, read as one table, when each datagram is one
    intact, unsigned, full-length DEBUG_FLOAT_ARRAY frame named FMLPRED (what a neighbour sends) and there are
    ``_BATCH_FROM`` or more; None otherwise (then each is read by ``plain_prediction_rows``).

    A step of a 50-aircraft formation brings 46-49 such datagrams to each agent: their frames are checked
    together (the CRC frame by frame) instead of one by one.
    """
    if len(datagrams) < _BATCH_FROM or any(len(d) != _FRAME.itemsize for d in datagrams):
        return None
    joined = b"".join(datagrams)
    raw = np.frombuffer(joined, dtype=np.uint8).reshape(len(datagrams), _FRAME.itemsize)
    if not ((raw[:, :3] == _FULL_HEAD).all() and (raw[:, 7:10] == _MSG_ID_BYTES).all()
            and (raw[:, _NAME_IN_FRAME] == _NAME_BYTES).all()):
        return None
    view, size = memoryview(joined), _FRAME.itemsize
    crcs = [frame_crc(view[at + 1:at + size - 2], _CRC_EXTRA) for at in range(0, len(joined), size)]
    frames = np.frombuffer(joined, dtype=_FRAME)
    if crcs != frames["crc"].tolist():
        return None
    return _from_table(frames["system"].tolist(), frames["payload"])


def _from_table(systems: list[int], table: np.ndarray) -> list[NeighbourPrediction | None]:
    """``prediction_from_fields`` of each payload of ``table`` (``_ROW``s), its sender's system id in ``systems``."""
    data = table["data"].astype(float)  # float32 -> float64, exactly as struct unpacks them
    n = data[:, 1]  # (comparisons with NaN and inf warn of nothing)
    wellformed = (table["array_id"] == FORMAT_VERSION) & np.isfinite(n) & (n == np.trunc(n)) & (n >= 2) \
        & (n <= MAX_POINTS)
    out: list[NeighbourPrediction | None] = [None] * len(systems)
    counts = n[wellformed]
    groups = [] if not counts.size else [int(counts[0])] if (counts == counts[0]).all() \
        else np.unique(counts).astype(int).tolist()  # one point count in a scenario: one group
    for points in groups:
        at = np.flatnonzero(wellformed & (n == points))
        group = data[at]
        stamps = [t * 1e-6 for t in table["time_usec"][at].tolist()]
        made = NeighbourPrediction.many([systems[i] - 1 for i in at.tolist()], stamps, group[:, 0].tolist(),
                                        group[:, _HEADER:_HEADER + 2 * points].reshape(len(at), points, 2),
                                        [e * ERROR_RESOLUTION_M for e in group[:, 2].tolist()],
                                        (group[:, 3] == 1.0).tolist())
        for i, prediction in zip(at.tolist(), made):
            out[i] = prediction
    return out
