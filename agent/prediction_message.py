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

import numpy as np

from controller.neighbours import NeighbourPrediction
from controller.priority import ERROR_RESOLUTION_M
from mavlink.dialect import mavlink, message_name

__all__ = ["PREDICTION_NAME", "FORMAT_VERSION", "MAX_POINTS", "encode_prediction", "decode_prediction"]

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
    if msg.get_type() != "DEBUG_FLOAT_ARRAY" or msg.array_id != FORMAT_VERSION:
        return None
    if message_name(msg.name) != PREDICTION_NAME:
        return None
    data = list(msg.data)
    n = data[1]
    if not (math.isfinite(n) and n == int(n) and 2 <= n <= MAX_POINTS):
        return None
    n = int(n)
    try:
        return NeighbourPrediction(
            vehicle_id=msg.get_srcSystem() - 1,
            stamp_s=msg.time_usec * 1e-6,
            sample_time_s=float(data[0]),
            positions_ne=np.array(data[_HEADER:_HEADER + 2 * n], dtype=float).reshape(n, 2),
            distance_error_m=float(data[2]) * ERROR_RESOLUTION_M,
            avoiding_obstacle=data[3] == 1.0,
        )
    except ValueError:  # non-finite positions, negative error, bad sample time
        return None
