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
from mavlink.dialect import mavlink, message_name

__all__ = ["PREDICTION_NAME", "FORMAT_VERSION", "MAX_POINTS", "encode_prediction", "decode_prediction",
           "prediction_from_fields", "plain_prediction_fields"]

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
_FRAME_HEADER = struct.Struct("<BBBBBBBHB")  # STX, length, incompat and compat flags, seq, system, component, id
_CRC_EXTRA = bytes([_MSG.crc_extra])
_NAME_FIELD = PREDICTION_NAME.encode("ascii").ljust(10, b"\0")


def plain_prediction_fields(data: bytes) -> list[tuple] | None:
    """(system id, time_usec, array_id, name, data) of each frame of ``data``, when ``data`` is nothing but intact,
    unsigned MAVLink 2 DEBUG_FLOAT_ARRAY frames; None for anything else (to be parsed by pymavlink).

    The neighbour link's fast path, the same fields pymavlink decodes (its payload layout, its
    CRC, its zero-filled truncated tail) at a fifth of the cost: each agent reads every neighbour's
    prediction every step.
    """
    out, at = [], 0
    while at < len(data):
        if len(data) - at < _FRAME_HEADER.size + 2:
            return None
        stx, length, incompat, _, _, system, _, msg_low, msg_high = _FRAME_HEADER.unpack_from(data, at)
        end = at + _FRAME_HEADER.size + length + 2
        if stx != mavlink.PROTOCOL_MARKER_V2 or incompat or msg_low | (msg_high << 16) != _MSG.id or end > len(data) \
                or length > _PAYLOAD.size:
            return None
        crc = mavlink.x25crc(data[at + 1:end - 2] + _CRC_EXTRA)
        if crc.crc != int.from_bytes(data[end - 2:end], "little"):
            return None
        payload = data[at + _FRAME_HEADER.size:end - 2]
        time_usec, array_id, name, *floats = _PAYLOAD.unpack(payload + bytes(_PAYLOAD.size - length))
        if name != _NAME_FIELD:  # another array, or a name pymavlink might read otherwise: its parser decides
            return None
        out.append((system, time_usec, array_id, name, floats))
        at = end
    return out
