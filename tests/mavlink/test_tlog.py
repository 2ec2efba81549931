"""mavlink/tlog.py: what the writer writes the reader reads back; damaged and mixed logs are counted, not fatal."""

from pathlib import Path

import pytest

from mavlink.dialect import GCS_COMPONENT, GCS_SYSTEM, new_codec
from mavlink.dialect import mavlink as mavlink2
from mavlink.tlog import TlogError, TlogWriter, read_tlog


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def test_written_frames_read_back_with_their_stamps_and_fields(tmp_path):
    codec = new_codec(3, 1)
    sent = [codec.attitude_encode(1000 * i, 0.1 * i, -0.05, 1.5, 0.0, 0.0, 0.0) for i in range(50)]
    with TlogWriter(tmp_path / "sub" / "v.tlog") as tlog:
        for i, msg in enumerate(sent):
            tlog.write(1_767_225_600_000_000 + 250_000 * i, msg.pack(codec))
        assert tlog.records == 50
    records, stats = read_tlog(tmp_path / "sub" / "v.tlog", keep_frames=True)
    assert [r.time_us for r in records] == [1_767_225_600_000_000 + 250_000 * i for i in range(50)]
    assert [r.message.time_boot_ms for r in records] == [1000 * i for i in range(50)]
    assert [r.message.roll for r in records] == pytest.approx([0.1 * i for i in range(50)], abs=1e-6)  # float32
    assert stats.decoded == stats.records == stats.mavlink2 == 50 and stats.systems == {(3, 1): 50}
    assert records[7].frame == sent[7].get_msgbuf()
    wanted, stats = read_tlog(tmp_path / "sub" / "v.tlog", types={"HEARTBEAT"})
    assert wanted == [] and stats.not_wanted == 50
    with pytest.raises(ValueError, match="unknown MAVLink message names"):
        read_tlog(tmp_path / "sub" / "v.tlog", types={"NOT_A_MESSAGE"})


def test_a_cut_last_record_is_counted_and_the_rest_is_read(tmp_path):
    codec = new_codec(1, 1)
    frame = codec.heartbeat_encode(1, 3, 0, 0, 0).pack(codec)
    data = b"".join((1_700_000_000_000_000 + i).to_bytes(8, "big") + frame for i in range(10))
    records, stats = read_tlog(_write(tmp_path / "cut.tlog", data[:-5]))
    assert len(records) == 9 and stats.truncated_tail_bytes == 8 + len(frame) - 5

def test_reader_handles_mavlink_1_and_2_several_systems_and_unknown_ids(tmp_path):
    v2 = new_codec(7, 1)
    gcs = new_codec(GCS_SYSTEM, GCS_COMPONENT)
    frames = [v2.heartbeat_encode(1, 3, 0, 0, 0).pack(v2), gcs.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs)]
    v1 = mavlink2.MAVLink(None, srcSystem=9, srcComponent=1)
    frames.append(v1.heartbeat_encode(1, 3, 0, 0, 0).pack(v1, force_mavlink1=True))
    unknown = bytearray(frames[0])
    unknown[7], unknown[8], unknown[9] = 0x60, 0xEA, 0x00  # message id 60000: not in the dialect
    frames.append(bytes(unknown))
    stamp = 1_700_000_000_000_000
    data = b"".join((stamp + i).to_bytes(8, "big") + f for i, f in enumerate(frames))
    records, stats = read_tlog(_write(tmp_path / "mixed.tlog", data))
    assert stats.mavlink1 == 1 and stats.mavlink2 == 2 and stats.unknown_ids == 1
    assert set(stats.systems) == {(7, 1), (255, 190), (9, 1)}
    with pytest.raises(TlogError, match="empty"):
        read_tlog(_write(tmp_path / "e.tlog", b""))
    with pytest.raises(TlogError, match="no MAVLink message"):
        read_tlog(_write(tmp_path / "noise.tlog", bytes(range(256)) * 10))


def test_one_flipped_bit_in_a_time_stamp_is_counted_and_given_the_stamp_before(tmp_path):
    """Bit 34 of a stamp is +17,180 s: playback waited 4.8 hours on it while the summary said "skipped: nothing"."""
    codec = new_codec(1, 1)
    frame = codec.heartbeat_encode(1, 3, 0, 0, 0).pack(codec)
    stamps = [1_700_000_000_000_000 + 100_000 * i for i in range(20)]
    stamps[10] ^= 1 << 34
    data = b"".join(s.to_bytes(8, "big") + frame for s in stamps)
    records, stats = read_tlog(_write(tmp_path / "flipped.tlog", data))
    assert len(records) == 20 and stats.implausible_stamps == 1
    assert records[10].time_us == records[9].time_us
    assert "1 implausible time stamps" in stats.summary()
    # a real pause (every stamp after it is later too) is no outlier
    paused = [s + (3_600_000_000 if i >= 10 else 0) for i, s in enumerate(1_700_000_000_000_000 + 100_000 * k
                                                                       for k in range(20))]
    records, stats = read_tlog(_write(tmp_path / "paused.tlog", b"".join(s.to_bytes(8, "big") + frame for s in paused)))
    assert stats.implausible_stamps == 0 and records[10].time_us - records[9].time_us == 3_600_000_000 + 100_000
