"""A project run converted into a DataFlash log and a ULog gives the figures of its tlogs (issue 16, items 2-5).

The run is the session's MAVLink flight of paper_arrow (tests/conftest.py). Each vehicle's tlog
is written again as ``vehicle<i>.bin`` and ``vehicle<i>.ulg`` by the test writers
(tests/formation/log_writers.py), each beside a copy of the agents' step logs. Tolerances:
- report: integer counts equal; distances and errors within 0.01 m of the tlogs' report (the
  formats carry the same degE7 positions and float32 velocities), and within 0.5 m of the run's
  own metrics.json as the tlog report is (tests/formation/test_logs.py); the solver figures and
  avoidance counts from the agents' step logs equal the run's;
- identify: time constants within 1 % of the tlog's, and within 20 % of the plant's (0.6 s, 3.2 s): the
  states are logged at the control steps only (2 Hz), which blurs a 0.6 s response;
- resim: the open-loop errors within 0.01 deg, 0.01 m/s and 0.1 m of the tlog's.
"""

import json
import shutil

import pytest

from formation.cli.main import main
from formation.identify.log import identify_log
from formation.logs.report import report
from tests.formation.log_writers import flight_of_tlog, write_dataflash, write_ulog

pytestmark = [pytest.mark.slow, pytest.mark.mavlink]
FORMATS = ("tlog", "bin", "ulg")


@pytest.fixture(scope="module")
def converted(paper_arrow_mavlink, tmp_path_factory):
    """(scenario, run metrics, {format: [log paths]}): the run's tlogs and their DataFlash and ULog conversions,
    each set in a folder beside the agents' step logs."""
    scenario, work, result = paper_arrow_mavlink
    root = tmp_path_factory.mktemp("converted")
    logs = {"tlog": sorted((work / "tlogs").glob("vehicle*.tlog"))}  # beside work/agent<i>.csv, one folder up
    for fmt, write in (("bin", write_dataflash), ("ulg", write_ulog)):
        folder = root / fmt
        folder.mkdir()
        for agent_log in work.glob("agent*.csv"):
            shutil.copy(agent_log, folder / agent_log.name)
        for tlog in logs["tlog"]:
            write(flight_of_tlog(tlog), folder / f"{tlog.stem}.{fmt}")
        logs[fmt] = sorted(folder.glob(f"*.{fmt}"))
    assert all(len(paths) == scenario.vehicles for paths in logs.values())
    return scenario, result.metrics, logs


@pytest.fixture(scope="module")
def reports(converted, tmp_path_factory):
    """The report of each format against the scenario."""
    scenario, _, logs = converted
    out = tmp_path_factory.mktemp("reports")
    return {fmt: report(paths, scenario, out / fmt) for fmt, paths in logs.items()}


@pytest.mark.parametrize("fmt", ["bin", "ulg"])
def test_report_of_dataflash_and_ulog_equals_the_report_of_the_tlogs(converted, reports, fmt):
    scenario, original, _ = converted
    mine, tlog = reports[fmt], reports["tlog"]
    assert mine["logs"][0]["format"] == {"bin": "DataFlash", "ulg": "ULog"}[fmt]
    for key in ("collisions", "obstacle_incursions", "command_violations", "vehicles", "sim_time_s",
                "rendezvous_time_s", "obstacle_avoidance_steps", "collision_avoidance_steps"):
        assert mine[key] == tlog[key], key
    assert mine["rendezvous_time_s"] is not None  # the run formed up, so the errors below compare something
    for key in ("formation_error_rms_m", "formation_error_max_m", "formation_error_max_settled_m", "min_separation_m",
                "min_obstacle_clearance_m"):
        assert mine[key] == pytest.approx(tlog[key], abs=0.01), key
        assert mine[key] == pytest.approx(original[key], abs=0.5), key
    for theirs, ours in zip(tlog["per_vehicle"], mine["per_vehicle"]):
        assert ours["error_max_m"] == pytest.approx(theirs["error_max_m"], abs=0.01)


@pytest.mark.parametrize("fmt", FORMATS)
def test_report_takes_solves_and_avoidance_from_the_agents_step_logs(converted, reports, fmt):
    _, original, _ = converted
    mine = reports[fmt]
    assert len(mine["agent_logs"]) == 5
    for key in ("solves", "failures", "median_ms", "p99_ms", "max_ms", "status_counts"):
        assert mine["solver"][key] == original["solver"][key], key
    assert mine["obstacle_avoidance_steps"] == original["obstacle_avoidance_steps"] > 0
    assert mine["collision_avoidance_steps"] == original["collision_avoidance_steps"] > 0


def test_identify_gives_the_same_time_constants_from_every_format(converted):
    _, _, logs = converted
    fits = {fmt: identify_log(paths[0]) for fmt, paths in logs.items()}
    for fmt, ident in fits.items():
        assert ident.refused is None, fmt
        for fit, plant_tau in ((ident.roll, 0.6), (ident.airspeed, 3.2)):
            assert fit.tau_s is not None and fit.refused is None, fmt
            assert fit.tau_s == pytest.approx(plant_tau, rel=0.20), fmt
    for fmt in ("bin", "ulg"):
        assert fits[fmt].roll.tau_s == pytest.approx(fits["tlog"].roll.tau_s, rel=0.01)
        assert fits[fmt].airspeed.tau_s == pytest.approx(fits["tlog"].airspeed.tau_s, rel=0.01)
    assert fits["bin"].roll.command_source == "ATT.DesRoll"
    assert fits["ulg"].airspeed.command_source == "tecs_status.airspeed_sp"


def test_resim_gives_the_same_errors_from_every_format(converted, tmp_path):
    _, _, logs = converted
    errors = {}
    for fmt, paths in logs.items():
        assert main(["resim", str(paths[0]), "--out", str(tmp_path / fmt)]) == 0
        errors[fmt] = json.loads((tmp_path / fmt / "resim.json").read_text())
    assert errors["tlog"]["duration_s"] > 150
    for fmt in ("bin", "ulg"):
        assert errors[fmt]["duration_s"] == pytest.approx(errors["tlog"]["duration_s"], abs=0.11)
        assert errors[fmt]["roll_rms_deg"] == pytest.approx(errors["tlog"]["roll_rms_deg"], abs=0.01)
        assert errors[fmt]["airspeed_rms_m_s"] == pytest.approx(errors["tlog"]["airspeed_rms_m_s"], abs=0.01)
        assert errors[fmt]["position_final_m"] == pytest.approx(errors["tlog"]["position_final_m"], abs=0.1)
