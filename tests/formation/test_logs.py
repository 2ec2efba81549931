"""Logs: report, identify, playback and resim, on the project's own tlogs and on a real ArduPlane log."""

import json
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from formation.cli.main import main
from formation.logs.report import report
from formation.results.run_dir import write_run_dir
from mavlink.dialect import new_codec
from mavlink.tlog import read_tlog
from tests.bridge.bridge_harness import free_base_port, mavutil
from tests.paths import SHARED_DATA

REAL = SHARED_DATA / "tlogs" / "arduplane_vtol_sitl.tlog"
needs_real_log = pytest.mark.skipif(not REAL.exists(), reason=f"the real ArduPlane log is not at {REAL} (../shared)")


@pytest.fixture(scope="module")
def own_run(paper_arrow_mavlink, tmp_path_factory):
    """A fresh MAVLink run of paper_arrow (kinematic, the full 200 s: it forms up), its run directory written.

    The run is the session's (tests/conftest.py, also checked by tests/agent/test_agents.py); its tlogs
    are copied, since write_run_dir moves them into the run directory.
    """
    scenario, work, result = paper_arrow_mavlink
    tmp = tmp_path_factory.mktemp("own")
    shutil.copytree(work / "tlogs", tmp / "tlogs")
    run_dir = tmp / "run"
    write_run_dir(run_dir, scenario, result.record, result.metrics, tlog_dir=tmp / "tlogs")
    return scenario, run_dir, result.metrics


@pytest.mark.slow
@pytest.mark.mavlink
def test_report_on_a_fresh_run_reproduces_its_metrics(own_run, tmp_path):
    scenario, run_dir, original = own_run
    assert json.loads((run_dir / "metrics.json").read_text()) == original
    rebuilt = report(sorted((run_dir / "tlogs").glob("*.tlog")), scenario, tmp_path / "report")
    for key in ("collisions", "obstacle_incursions", "command_violations", "vehicles", "sim_time_s"):
        assert rebuilt[key] == original[key], key
    # the formation metrics exist only once the formation has formed: the run must get that far, or this compares nothing
    ts = scenario.nmpc.sample_time_s
    assert original["rendezvous_time_s"] is not None and rebuilt["rendezvous_time_s"] is not None
    assert abs(rebuilt["rendezvous_time_s"] - original["rendezvous_time_s"]) <= ts
    for key in ("min_separation_m", "min_obstacle_clearance_m", "formation_error_rms_m", "formation_error_max_m",
                "formation_error_max_settled_m"):
        assert original[key] is not None and rebuilt[key] is not None, key
        assert rebuilt[key] == pytest.approx(original[key], abs=0.5), key
    assert len(rebuilt["per_vehicle"]) == len(original["per_vehicle"]) == scenario.vehicles
    for mine, theirs in zip(rebuilt["per_vehicle"], original["per_vehicle"]):
        assert mine["id"] == theirs["id"]
        for key in ("rendezvous_time_s", "error_max_m"):
            assert theirs[key] is not None and mine[key] is not None, (theirs["id"], key)
        assert abs(mine["rendezvous_time_s"] - theirs["rendezvous_time_s"]) <= ts, theirs["id"]
        assert mine["error_max_m"] == pytest.approx(theirs["error_max_m"], abs=0.5), theirs["id"]
    assert rebuilt["transport"] == "replay" and rebuilt["solver"]["solves"] is None
    for name in ("metrics.json", "trajectory.csv", "trajectories.png", "controls.png", "distance_error.png",
                 "separation.png"):
        assert (tmp_path / "report" / name).stat().st_size > 0


@needs_real_log
@pytest.mark.slow  # reads the whole 208 s log and draws its four figures
def test_report_on_the_real_arduplane_log_draws_path_and_commands(tmp_path, capsys):
    assert main(["report", str(REAL), "--out", str(tmp_path / "r")]) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["system_ids"] == [1] and metrics["scenario"] == "tlog"
    rows = (tmp_path / "r" / "trajectory.csv").read_text().splitlines()
    assert len(rows) > 300  # 208 s at 0.5 s
    roll_cmd = np.array([float(r.split(",")[8]) for r in rows[1:]])
    assert np.degrees(np.abs(roll_cmd)).max() > 30  # the CIRCLE and GUIDED legs' nav_roll
    assert "skipped: nothing" in capsys.readouterr().out


@needs_real_log
def test_identify_on_the_real_log_fits_roll_on_its_fixed_wing_segments(capsys):
    assert main(["identify", str(REAL)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.strip().startswith("roll"))
    tau = float(line.split("tau = ")[1].split(" s")[0])
    assert 0.05 < tau < 2.0
    assert "3 segment(s)" in line and "CIRCLE" in line and "GUIDED" in line


@needs_real_log
@pytest.mark.slow  # the log's 208 s played at 40x: 5 s of paced sending, which is what it checks
@pytest.mark.mavlink
def test_playback_serves_every_frame_with_the_timing_scaled(tmp_path):
    from formation.logs.playback import playback

    records, _ = read_tlog(REAL, keep_frames=True)
    duration = (records[-1].time_us - records[0].time_us) * 1e-6
    port = free_base_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 24)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.5)
    arrivals = []
    done = threading.Event()

    def receive():
        while True:
            try:
                data = sock.recv(65535)
            except socket.timeout:
                if done.is_set():
                    return
                continue
            arrivals.append((time.perf_counter(), data))

    thread = threading.Thread(target=receive, daemon=True)
    thread.start()
    speed = 40.0
    result = playback(REAL, f"udpout:127.0.0.1:{port}", speed=speed)
    done.set()
    thread.join(timeout=5)
    sock.close()
    codec = new_codec(255, 190)
    decoded = sum(len(codec.parse_buffer(d) or []) for _, d in arrivals)
    reference = mavutil.mavlink_connection(str(REAL))
    count = 0
    while reference.recv_match() is not None:
        count += 1
    assert result.frames == len(records) and decoded == count
    span = arrivals[-1][0] - arrivals[0][0]
    assert span == pytest.approx(duration / speed, rel=0.15)


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@needs_real_log
@pytest.mark.parametrize("damage", [pytest.param("cut", marks=pytest.mark.slow),  # reports and identifies most of the log
                                    pytest.param("spliced", marks=pytest.mark.slow), "empty"])
def test_damaged_logs_give_clear_messages_and_partial_results(tmp_path, capsys, damage):
    data = REAL.read_bytes()
    if damage == "cut":
        bad = _write(tmp_path / "cut.tlog", data[: len(data) // 2 + 7])
    elif damage == "spliced":
        rng = np.random.default_rng(5)
        pieces = [data[:200_000], rng.bytes(5000), data[200_000:500_000], rng.bytes(333), data[500_000:]]
        bad = _write(tmp_path / "spliced.tlog", b"".join(pieces))
    else:
        bad = _write(tmp_path / "empty.tlog", b"")
    code = main(["report", str(bad), "--out", str(tmp_path / "r")])
    out = capsys.readouterr()
    assert "Traceback" not in out.err + out.out
    if damage == "empty":
        assert code == 2 and "empty file" in out.err
        return
    assert code == 0
    if damage == "cut":
        assert "a last record cut short" in out.out
    else:
        assert "bytes that were no record" in out.out
    code = main(["identify", str(bad)])
    said = capsys.readouterr().out
    assert "tau =" in said
    assert code == 0 or (code == 1 and "refused: " in said)  # a poor fit of the shorter log is refused, with why




@needs_real_log
@pytest.mark.slow  # flies the whole log open loop and draws the comparison
def test_resim_replays_the_commands_open_loop_and_compares(tmp_path, capsys):
    assert main(["resim", str(REAL), "--alpha-roll", "0.25", "--alpha-v", "3.9", "--out", str(tmp_path / "rs")]) == 0
    errors = json.loads((tmp_path / "rs" / "resim.json").read_text())
    assert errors["roll_rms_deg"] < 5.0 and errors["duration_s"] > 60
    assert (tmp_path / "rs" / "resim.png").stat().st_size > 0
    # a JSBSim airframe that cannot fly the log's 20 m/s says so, naming the aircraft and the limit
    assert main(["resim", str(REAL), "--plant", "jsbsim", "--out", str(tmp_path / "rj")]) == 2
    assert "jsbsim:A4 cannot fly" in capsys.readouterr().err


def test_playback_cuts_long_gaps_and_counts_them():
    from types import SimpleNamespace

    from formation.logs.playback import MAX_GAP_S, _play_times

    records = [SimpleNamespace(time_us=t) for t in (0, 100_000, 3_600_000_000, 3_600_200_000, 3_600_100_000)]
    offsets, capped = _play_times(records)
    assert capped == 1
    assert offsets == pytest.approx([0.0, 0.1, 0.1 + MAX_GAP_S, 0.3 + MAX_GAP_S, 0.3 + MAX_GAP_S])  # backwards: at once
