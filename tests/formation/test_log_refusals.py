"""Logs with no fixed-wing flight in them are refused for the right reason (issue 16, items 2 and 3)."""

import pytest

from formation.cli.main import main
from mavlink.dialect import mavlink, new_codec
from mavlink.modes import GUIDED
from mavlink.tlog import TlogWriter


def _log(path, vehicle_type, armed, airspeed_m_s, seconds=40.0):
    """A generated tlog of system 1 at 10 Hz: HEARTBEAT, ATTITUDE, VFR_HUD, GLOBAL_POSITION_INT, NAV_CONTROLLER_OUTPUT."""
    codec = new_codec(1, 1)
    base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    with TlogWriter(path) as tlog:
        for k in range(int(seconds * 10)):
            t_ms, stamp = 100 * k, 1_700_000_000_000_000 + 100_000 * k
            roll = 0.3 if (k // 50) % 2 else -0.3  # steps of the commanded roll every 5 s
            messages = [codec.attitude_encode(t_ms, 0.9 * roll, 0.0, 0.01 * k, 0.0, 0.0, 0.0),
                        codec.vfr_hud_encode(airspeed_m_s, airspeed_m_s, 90, 50, 100.0, 0.0),
                        codec.global_position_int_encode(t_ms, -353632610 + k, 1491652300, 684000, 100000,
                                                         int(airspeed_m_s * 100), 0, 0, 9000),
                        codec.nav_controller_output_encode(roll * 57.3, 0.0, 90, 90, 100, 0.0, 0.0, 0.0)]
            if k % 10 == 0:
                messages.insert(0, codec.heartbeat_encode(vehicle_type, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode,
                                                          GUIDED, mavlink.MAV_STATE_ACTIVE))
            for msg in messages:
                tlog.write(stamp, msg.pack(codec))
    return path


def test_a_parked_plane_is_not_fitted_and_nothing_is_written(tmp_path, capsys):
    log = _log(tmp_path / "parked.tlog", mavlink.MAV_TYPE_FIXED_WING, armed=False, airspeed_m_s=1.3)
    scenario = tmp_path / "s.toml"
    scenario.write_text(_scenario_text(), encoding="utf-8")
    before = scenario.read_text(encoding="utf-8")
    assert main(["identify", str(log), "--write", str(scenario)]) == 2
    out = capsys.readouterr()
    assert "no airborne stretch" in out.out and "cannot write" in out.err
    assert scenario.read_text(encoding="utf-8") == before


def test_an_airborne_plane_is_fitted(tmp_path, capsys):
    log = _log(tmp_path / "flying.tlog", mavlink.MAV_TYPE_FIXED_WING, armed=True, airspeed_m_s=22.0)
    main(["identify", str(log)])
    assert "roll    : tau =" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["identify", "resim"])
def test_a_copter_log_is_refused_and_says_so(tmp_path, capsys, command):
    log = _log(tmp_path / "copter.tlog", mavlink.MAV_TYPE_QUADROTOR, armed=True, airspeed_m_s=5.0)
    assert main([command, str(log), *(["--out", str(tmp_path / "r")] if command == "resim" else [])]) == 2
    err = capsys.readouterr().err
    assert str(log) in err and "rotorcraft (MAV_TYPE_QUADROTOR)" in err


def test_resim_of_a_parked_plane_says_it_never_flies(tmp_path, capsys):
    log = _log(tmp_path / "parked.tlog", mavlink.MAV_TYPE_FIXED_WING, armed=False, airspeed_m_s=0.5)
    assert main(["resim", str(log), "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert str(log) in err and "no airborne segment" in err


def _scenario_text():
    from tests.paths import SCENARIOS

    return (SCENARIOS / "paper_arrow.toml").read_text(encoding="utf-8")


def test_positions_before_a_gps_fix_are_left_out_and_no_slot_means_empty_columns(tmp_path, capsys):
    """Issue 16, items 1 and 4: lat = lon = 0 lay 3.9e6 m away; without a scenario x_des and the error were 0."""
    import csv

    codec = new_codec(1, 1)
    path = tmp_path / "nofix.tlog"
    with TlogWriter(path) as tlog:
        for k in range(200):
            t_ms, stamp = 100 * k, 1_700_000_000_000_000 + 100_000 * k
            fixed = k >= 70  # the first 7 s: no fix yet
            lat, lon = (-353632610 + 10 * k, 1491652300) if fixed else (0, 0)
            tlog.write(stamp, codec.global_position_int_encode(t_ms, lat, lon, 684000, 100000, 2200, 0, 0, 9000)
                       .pack(codec))
            tlog.write(stamp, codec.attitude_encode(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(codec))
    assert main(["report", str(path), "--out", str(tmp_path / "r")]) == 0
    assert "70 GLOBAL_POSITION_INT before a GPS fix" in capsys.readouterr().out
    with open(tmp_path / "r" / "trajectory.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    north = [float(r["x_m"]) for r in rows]
    assert max(abs(n) for n in north) < 1000.0  # nothing 3.9e6 m away
    assert all(r["x_des_m"] == "" and r["distance_error_m"] == "" for r in rows)
