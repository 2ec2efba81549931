"""DataFlash and ULog logs (issue 16, items 2-5): the real files, the format dispatch, damaged files, long logs,
the agents' step logs."""

import json
import sys

import numpy as np
import pytest

from formation.cli.main import main
from formation.logs.log_reader import log_format, read_log
from formation.logs.log_summary import LogError
from formation.logs.vehicle_series import FIXED_WING, VTOL
from tests.formation.log_writers import circling_flight, write_dataflash, write_long_dataflash, write_ulog
from tests.paths import SHARED_DATA

DATAFLASH = SHARED_DATA / "dataflash" / "arduplane_ground_center_0003.bin"
ULOG = SHARED_DATA / "ulog" / "px4_vtol_sample_log_small.ulg"
needs_dataflash = pytest.mark.skipif(not DATAFLASH.exists(), reason=f"the real DataFlash log is not at {DATAFLASH}")
needs_ulog = pytest.mark.skipif(not ULOG.exists(), reason=f"the real ULog is not at {ULOG}")


@needs_dataflash
def test_the_real_arduplane_dataflash_log_is_read_with_its_time_base_and_modes():
    log = read_log(DATAFLASH)
    assert log.summary.format == "DataFlash" and "ArduPlane V4.2.3" in log.summary.detail
    assert list(log.vehicles) == [1]  # PARM SYSID_THISMAV
    v = log.vehicles[1]
    assert v.kind == FIXED_WING
    first, last = v.time_span_s()  # TimeUS: 48.9 s of the autopilot's clock, from 3.8 s after boot
    assert last - first == pytest.approx(48.9, abs=0.1) and first == pytest.approx(3.8, abs=0.1)
    assert [name for name, _ in v.mode_durations()] == ["MANUAL"] and not any(auto for _, _, auto in v.modes)
    # on the ground: pushed about at walking pace, within 50 m; degrees and metres as logged (POS Lat/Lng in deg)
    p = np.array(v.position)
    assert p[0, 1] == pytest.approx(51.64, abs=0.01) and p[0, 2] == pytest.approx(-2.53, abs=0.01)
    assert np.ptp(p[:, 1]) * 111e3 < 50 and np.ptp(p[:, 2]) * 69e3 < 50
    roll_deg = np.degrees([a[1] for a in v.attitude])  # ATT.Roll in deg -> rad; parked, a few degrees
    assert np.abs(roll_deg).max() < 10 and v.roll_command_source == "ATT.DesRoll"
    assert v.airborne_time_s() == 0.0
    line = log.line()
    assert "48.9 s" in line and "MANUAL" in line and "airborne 0.0 s" in line and "17972 messages" in line


@needs_ulog
def test_the_real_px4_ulog_is_read_with_its_time_base_and_modes():
    log = read_log(ULOG)
    assert log.summary.format == "ULog"
    v = log.vehicles[1]
    assert v.kind == VTOL  # vehicle_status.is_vtol, hovering (vehicle_type rotary wing)
    first, last = v.time_span_s()  # timestamps in us since boot: the logged topics cover 20.3-26.8 s
    assert first == pytest.approx(20.3, abs=0.1) and last == pytest.approx(26.8, abs=0.1)
    assert [name for name, _ in v.mode_durations()] == ["MANUAL (hover)"]
    assert v.position and abs(v.position[0][1] - 63.417) < 0.01  # lat in degrees (the GPS receiver's degE7 scaled)
    q_roll = np.degrees([a[1] for a in v.attitude])  # from vehicle_attitude.q
    assert np.abs(q_roll).max() < 10
    assert {landed for _, landed in v.landed} == {True, False}  # vehicle_land_detected
    assert v.airborne_time_s() == 0.0
    assert "1 dropouts" in log.line()


@pytest.mark.slow  # report draws its four figures
@pytest.mark.parametrize("path", [pytest.param(DATAFLASH, marks=needs_dataflash), pytest.param(ULOG, marks=needs_ulog)],
                         ids=["dataflash", "ulog"])
def test_identify_refuses_a_log_on_the_ground_in_one_line_and_report_reads_it(path, tmp_path, capsys):
    assert main(["identify", str(path)]) == 1
    out = capsys.readouterr()
    refusals = [line for line in out.out.splitlines() if "refused" in line]
    assert len(refusals) == 1 and "no airborne segment" in refusals[0] and str(path) in refusals[0]
    assert "tau =" not in out.out and "Traceback" not in out.err
    assert main(["resim", str(path), "--out", str(tmp_path / "rs")]) == 2
    assert "no airborne segment" in capsys.readouterr().err
    assert main(["report", str(path), "--out", str(tmp_path / "r")]) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["system_ids"] == [1] and metrics["logs"][0]["format"] == log_format(path)
    assert metrics["solver"]["solves"] is None  # no agent step logs beside these


@needs_dataflash
def test_dataflash_columns_decoded_at_once_equal_dfreaders_messages():
    """A type's messages decoded with numpy from DFReader's index: the values of DFReader's own objects."""
    from formation.logs.dataflash_columns import columns as decode_columns
    from mavlink.dataflash import open_dataflash

    with open_dataflash(DATAFLASH) as log:
        for name in ("ATT", "POS", "GPS", "XKF1", "STAT"):
            columns = decode_columns(log, name)
            messages = list(log.messages([name]))
            assert len(messages) == len(columns["TimeUS"]) > 0, name
            for field in messages[0].get_fieldnames():
                ours, theirs = columns[field], [getattr(m, field) for m in messages]
                assert np.array_equal(ours, theirs, equal_nan=True), (name, field)


@pytest.mark.parametrize("name", ["copter.bin", "copter.ulg"])
def test_a_copter_in_either_format_is_refused_by_identify_and_resim(tmp_path, capsys, name):
    path = tmp_path / name
    if name.endswith(".bin"):
        write_dataflash(circling_flight(20.0), path, firmware=b"ArduCopter V4.3.0 (abcdef12)")
    else:
        write_ulog(circling_flight(20.0), path, vehicle_type=1)  # rotary wing, no VTOL
    for command in (["identify", str(path)], ["resim", str(path), "--out", str(tmp_path / "rs")]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert str(path) in err and "is a rotorcraft" in err


def test_a_file_of_no_known_format_is_refused_naming_it(tmp_path, capsys):
    bad = tmp_path / "notes.txt"
    bad.write_text("not a flight log\n" * 10)
    with pytest.raises(LogError, match="notes.txt: not a log of a known format"):
        read_log(bad)
    assert main(["report", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "not a log of a known format" in capsys.readouterr().err


def test_written_dataflash_and_ulog_hold_the_flight_in_si_units(tmp_path):
    """The writers' logs read back as the flight was made: degrees of bank in, radians out; both formats alike."""
    flight = circling_flight(30.0)
    write_dataflash(flight, tmp_path / "c.bin")
    write_ulog(flight, tmp_path / "c.ulg")
    logs = {p: read_log(tmp_path / p) for p in ("c.bin", "c.ulg")}
    for log in logs.values():
        v = log.vehicles[1]
        roll = np.array([a[1] for a in v.attitude])
        assert np.abs(roll).max() == pytest.approx(np.radians(20.0), abs=0.02)  # the 20 deg bank, in rad
        assert v.airborne_time_s() == pytest.approx(30.0, abs=0.2)
        commanded = {round(c, 4) for _, c in v.roll_command}
        assert commanded == {round(np.radians(20.0), 4), round(-np.radians(20.0), 4)}
        speed = np.hypot(*np.array(v.velocity)[:, 1:].T)
        assert speed == pytest.approx(22.0, abs=1e-4)
    a, b = (np.array(logs[p].vehicles[1].position) for p in ("c.bin", "c.ulg"))
    assert np.abs(a - b).max() < 1e-6  # degE7 in both, to float rounding


def test_reduced_logs_give_the_same_flight_from_their_fallback_messages(tmp_path):
    """DataFlash without POS and ATT (AHR2, CTUN.NavRoll); ULog without a global position (local x, y about its
    reference): the same positions, attitudes and commands as the full logs."""
    flight = circling_flight(30.0)
    write_dataflash(flight, tmp_path / "full.bin")
    write_dataflash(flight, tmp_path / "ahrs.bin", ahrs_only=True)
    write_ulog(flight, tmp_path / "full.ulg")
    write_ulog(flight, tmp_path / "local.ulg", local_only=True)
    for full, reduced, sources in (("full.bin", "ahrs.bin", ("AHR2", "CTUN.NavRoll")),
                                   ("full.ulg", "local.ulg", ("vehicle_local_position about its reference",
                                                              "vehicle_attitude_setpoint.roll_body"))):
        a, b = read_log(tmp_path / full).vehicles[1], read_log(tmp_path / reduced).vehicles[1]
        assert (b.position_source, b.roll_command_source) == sources
        pa, pb = np.array(a.position), np.array(b.position)
        assert len(pa) == len(pb) and np.abs(pa[:, 1:3] - pb[:, 1:3]).max() < 1e-7  # degrees: within 1 cm
        assert np.abs(pa[:, 3] - pb[:, 3]).max() < 0.01
        assert np.abs(np.array(a.attitude) - np.array(b.attitude)).max() < 1e-5
        ca, cb = np.array(a.roll_command), np.array(b.roll_command)
        held = ca[np.searchsorted(ca[:, 0], cb[:, 0], side="right") - 1, 1]  # ATT.DesRoll is sampled at the attitudes
        assert np.abs(held - cb[:, 1]).max() < 1e-6


def test_one_vehicle_logs_claiming_one_system_id_are_told_apart(tmp_path):
    from formation.logs.log_reader import read_logs

    for name in ("a.bin", "b.ulg"):
        (write_dataflash if name.endswith(".bin") else write_ulog)(circling_flight(10.0, system_id=3), tmp_path / name)
    vehicles, logs = read_logs([tmp_path / "a.bin", tmp_path / "b.ulg"])
    assert sorted(vehicles) == [3, 4]
    assert "given 4" in logs[1].line()


def test_report_uses_an_agent_step_log_beside_the_log_and_says_when_one_is_unusable(tmp_path, capsys):
    from formation.logs.report import report

    write_dataflash(circling_flight(20.0, system_id=1), tmp_path / "vehicle1.bin")
    write_dataflash(circling_flight(20.0, system_id=2), tmp_path / "vehicle2.bin")
    columns = "time_boot_ms,solve_time_ms,solver_ok,solver_status,avoiding_obstacle,avoiding_collision"
    rows = [f"{ms},{1.0 + ms / 20000:.3f},1,Solve_Succeeded,{int(ms < 5000)},0" for ms in range(0, 20000, 500)]
    (tmp_path / "agent1.csv").write_text("\n".join([columns, *rows]) + "\n")
    (tmp_path / "agent2.csv").write_text("not,a,step,log\n1,2,3,4\n")
    metrics = report([tmp_path / "vehicle1.bin", tmp_path / "vehicle2.bin"], None, tmp_path / "r", stream=sys.stdout)
    out = capsys.readouterr().out
    assert "not used: " in out and "agent2.csv: not an agent step log" in out
    assert metrics["agent_logs"] == [str(tmp_path / "agent1.csv")]
    # without a scenario the steps start when both are logged (t = 0): 40 steps of 0.5 s, vehicle 1 logged in each
    assert metrics["solver"]["solves"] == len(rows) == 40 and metrics["solver"]["failures"] == 0
    assert metrics["solver"]["median_ms"] == pytest.approx(1.0 + 9500 / 20000, abs=0.03)
    assert metrics["obstacle_avoidance_steps"] is None  # vehicle 2's steps were not logged: no count


def _damaged(data: bytes, rng: np.random.Generator, how: int) -> bytes:
    """One damaged copy of ``data``: cut, spliced with noise, bits flipped, a block zeroed, or a bad start."""
    n = len(data)
    cut = int(rng.integers(1, n))
    if how == 0:
        return data[:cut]
    if how == 1:
        return data[:cut] + rng.bytes(int(rng.integers(1, 3000))) + data[cut:]
    if how == 2:
        buf = bytearray(data)
        for i in rng.integers(0, n, size=int(rng.integers(1, 50))):
            buf[i] ^= 1 << int(rng.integers(0, 8))
        return bytes(buf)
    if how == 3:
        return data[:cut] + bytes(min(4096, n - cut)) + data[cut + 4096:]
    return rng.bytes(int(rng.integers(1, 64))) + data[cut:]


@pytest.mark.slow  # 120 damaged logs read
@pytest.mark.parametrize("suffix", [".bin", ".ulg"])
def test_damaged_dataflash_and_ulog_files_are_read_or_refused_never_a_crash(tmp_path, suffix, capsys):
    """60 damaged copies of a written log (and of the real one, if present): a FlightLog or a LogError naming the file."""
    source = tmp_path / f"good{suffix}"
    (write_dataflash if suffix == ".bin" else write_ulog)(circling_flight(20.0), source)
    sources = [source.read_bytes()]
    real = DATAFLASH if suffix == ".bin" else ULOG
    if real.exists():
        sources.append(real.read_bytes())
    rng = np.random.default_rng(16)
    outcomes = {"read": 0, "refused": 0}
    for i in range(60):
        path = tmp_path / f"damaged{i}{suffix}"
        path.write_bytes(_damaged(sources[i % len(sources)], rng, i % 5))
        try:
            read_log(path)
            outcomes["read"] += 1
        except LogError as exc:
            assert str(path) in str(exc) and "\n" not in str(exc)
            outcomes["refused"] += 1
    assert outcomes["read"] > 0  # a cut or a few flipped bits still leave a log to use
    path = tmp_path / f"damaged0{suffix}"
    assert main(["report", str(path), "--out", str(tmp_path / "r")]) in (0, 2)
    assert "Traceback" not in capsys.readouterr().err


def test_an_empty_or_truncated_header_is_refused(tmp_path):
    for name, data in (("empty.bin", b""), ("head.ulg", b"ULog\x01\x12\x35"), ("head.bin", b"\xa3\x95\x80\x80")):
        (tmp_path / name).write_bytes(data)
        with pytest.raises(LogError, match=name):
            read_log(tmp_path / name)


def test_a_long_dataflash_log_keeps_its_clock_running(tmp_path):
    """The benchmark's log: a flight written again and again with its time shifted, and IMU records between."""
    flight = circling_flight(60.0)
    repeats = write_long_dataflash(flight, tmp_path / "long.bin", 1.0)
    log = read_log(tmp_path / "long.bin")
    v = log.vehicles[1]
    t = np.array([p[0] for p in v.position])
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(repeats * 60.0, abs=0.2)
    assert log.summary.messages > 8 * len(v.attitude)  # the IMU records, counted, not read
    assert (tmp_path / "long.bin").stat().st_size >= 1e6
