"""The neighbour link's fast path reads exactly what pymavlink reads, and leaves everything else to pymavlink."""

import numpy as np

from agent.prediction_message import (
    _PAYLOAD,
    _ROW,
    decode_prediction,
    encode_prediction,
    plain_prediction_fields,
    plain_prediction_rows,
    plain_predictions,
    prediction_from_fields,
    predictions_from_rows,
)
from controller.neighbours import NeighbourPrediction
from mavlink.dialect import ONBOARD_COMPONENT, mavlink, new_codec, reset_parser


def _frame(system_id: int, points: int, rng) -> bytes:
    codec = new_codec(system_id, ONBOARD_COMPONENT)
    positions = rng.normal(size=(points, 2)) * 3000.0
    prediction = NeighbourPrediction(system_id - 1, float(rng.integers(0, 400)) * 0.5, 0.5, positions,
                                     float(rng.uniform(0, 500)), bool(rng.random() < 0.5))
    return encode_prediction(codec, prediction).pack(codec)


def _pymavlink(data: bytes) -> list:
    codec = new_codec(200, ONBOARD_COMPONENT)
    try:
        messages = codec.parse_buffer(data) or []
    except Exception:
        return ["error"]
    reset_parser(codec)
    return [m for m in messages if not isinstance(m, mavlink.MAVLink_bad_data)]


def _same(a: NeighbourPrediction | None, b: NeighbourPrediction | None) -> bool:
    if a is None or b is None:
        return a is b
    return (a.vehicle_id, a.stamp_s, a.sample_time_s, a.distance_error_m, a.avoiding_obstacle) == \
        (b.vehicle_id, b.stamp_s, b.sample_time_s, b.distance_error_m, b.avoiding_obstacle) \
        and np.array_equal(a.positions_ne, b.positions_ne)


def test_predictions_read_the_same_as_pymavlink_reads_them():
    rng = np.random.default_rng(11)
    for _ in range(200):
        data = _frame(int(rng.integers(1, 60)), int(rng.integers(2, 27)), rng)
        fields = plain_prediction_fields(data)
        (msg,) = _pymavlink(data)
        assert fields is not None and _same(prediction_from_fields(*fields[0]), decode_prediction(msg))


def test_a_truncated_payload_is_zero_filled_as_pymavlink_fills_it():
    codec = new_codec(4, ONBOARD_COMPONENT)
    data = codec.debug_float_array_encode(1_500_000, b"FMLPRED", 1, [0.5, 3.0, 120.0, 0.0, 10.0, 20.0]
                                          + [0.0] * 52).pack(codec)  # MAVLink 2 drops the trailing zeros
    assert len(data) < 12 + 252
    ((system, time_usec, array_id, name, floats),) = plain_prediction_fields(data)
    (msg,) = _pymavlink(data)
    assert (system, time_usec, array_id, floats) == (4, msg.time_usec, msg.array_id, list(msg.data))


def test_anything_but_intact_unsigned_predictions_is_left_to_pymavlink():
    rng = np.random.default_rng(12)
    codec = new_codec(7, ONBOARD_COMPONENT)
    heartbeat = codec.heartbeat_encode(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    other = codec.debug_float_array_encode(0, b"OTHER", 1, [1.0] * 58).pack(codec)
    assert plain_prediction_fields(heartbeat.pack(codec)) is None and plain_prediction_fields(other) is None
    assert plain_prediction_fields(_frame(3, 26, rng) + b"\x00") is None  # a tail that is no frame
    for _ in range(3000):  # damaged frames: refused, or (a byte of the data changed, CRC and all) read as pymavlink reads them
        data = bytearray(_frame(int(rng.integers(1, 60)), 26, rng))
        for _ in range(int(rng.integers(1, 3))):
            data[int(rng.integers(0, len(data)))] = int(rng.integers(0, 256))
        fields = plain_prediction_fields(bytes(data))
        if fields is not None:
            (msg,) = _pymavlink(bytes(data))
            assert _same(prediction_from_fields(*fields[0]), decode_prediction(msg))


def test_numpys_row_is_the_wire_payload():
    assert _ROW.itemsize == _PAYLOAD.size and _PAYLOAD.format == "<QH10s58f"
    assert list(_ROW.names) == ["time_usec", "array_id", "name", "data"]  # pymavlink's wire order


def _odd_frame(rng) -> bytes:
    """A prediction frame whose fields may be anything a sender could put there (CRC intact)."""
    system = int(rng.integers(1, 60))
    codec = new_codec(system, ONBOARD_COMPONENT)
    data = (rng.normal(size=58) * 3000.0).astype(np.float32).tolist()
    data[0] = float(rng.choice([0.5, 0.5, 0.5, 0.0, -0.5, np.nan]))
    data[1] = float(rng.choice([6.0, 6.0, 6.0, 2.0, 27.0, 1.0, 28.0, 5.5, np.nan, np.inf]))
    data[2] = float(rng.choice([120.0, 0.0, -3.0, np.nan]))
    data[3] = float(rng.choice([0.0, 1.0, 0.5]))
    if rng.random() < 0.2:
        data[int(rng.integers(4, 16))] = float(rng.choice([np.nan, np.inf, -np.inf]))
    array_id = int(rng.choice([1, 1, 1, 2]))
    return codec.debug_float_array_encode(int(rng.integers(0, 10**9)), b"FMLPRED", array_id, data).pack(codec)


def test_rows_read_at_once_are_the_fields_read_one_by_one():
    rng = np.random.default_rng(13)
    for _ in range(40):
        frames = [_odd_frame(rng) for _ in range(int(rng.integers(0, 30)))]
        rows = [row for f in frames for row in plain_prediction_rows(f)]
        at_once = predictions_from_rows(rows)
        one_by_one = [prediction_from_fields(*f) for frame in frames for f in plain_prediction_fields(frame)]
        assert len(at_once) == len(one_by_one)
        for a, b in zip(at_once, one_by_one):
            assert _same(a, b) and (a is None or (type(a.vehicle_id), type(a.stamp_s), type(a.avoiding_obstacle))
                                    == (int, float, bool))
    assert predictions_from_rows([]) == []


def test_a_steps_datagrams_read_as_one_table_are_the_rows_read_one_by_one():
    """``plain_predictions``: what the rows give, for a step's datagrams of one full frame each (a 50-aircraft
    step); None, and so the rows' way, when one of them is anything else: a truncated payload, a damaged byte, two
    frames, another message, too few datagrams."""
    rng = np.random.default_rng(17)
    heartbeat = new_codec(3, ONBOARD_COMPONENT).heartbeat_encode(0, 0, 0, 0, 0).pack(new_codec(3, ONBOARD_COMPONENT))
    read = 0
    for trial in range(60):
        datagrams = [_odd_frame(rng) if rng.random() < 0.3 else _frame(int(rng.integers(1, 60)), 6, rng)
                     for _ in range(int(rng.integers(12, 50)))]
        spoil = trial % 6
        at = int(rng.integers(len(datagrams)))
        if spoil == 1:  # a frame whose payload MAVLink 2 truncated (its last floats 0): valid, but not full length
            codec = new_codec(5, ONBOARD_COMPONENT)
            data = [0.5, 6.0, 120.0, 0.0] + rng.normal(size=12).tolist() + [0.0] * 42
            datagrams[at] = codec.debug_float_array_encode(1_000_000, b"FMLPRED", 1, data).pack(codec)
        elif spoil == 2:
            damaged = bytearray(datagrams[at])
            damaged[int(rng.integers(1, len(damaged)))] ^= 0x10
            datagrams[at] = bytes(damaged)
        elif spoil == 3:
            datagrams[at] = datagrams[at] + datagrams[(at + 1) % len(datagrams)]
        elif spoil == 4:
            datagrams[at] = heartbeat
        elif spoil == 5:
            datagrams = datagrams[:11]
        table = plain_predictions(datagrams)
        each = [plain_prediction_rows(d) for d in datagrams]
        if spoil:
            assert table is None, spoil
            assert spoil != 1 or all(rows is not None for rows in each)  # the rows read it
            continue
        by_rows = predictions_from_rows([row for rows in each for row in rows])
        assert table is not None and len(table) == len(by_rows) == len(datagrams)
        assert all(_same(a, b) for a, b in zip(table, by_rows))
        read += 1
    assert read >= 5
