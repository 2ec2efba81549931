"""The sweep's summary: per-mode figures, successes by the stated rule, scenarios without obstacles."""

from formation.run.sweep import SUCCESS_RENDEZVOUS_S, markdown_table, summarise


def metrics(seed, penalty="safe", collisions=0, rendezvous=70.0, separation=250.0, clearance=150.0, failures=0,
            in_row=0):
    return {"seed": seed, "penalty": penalty, "collisions": collisions, "obstacle_incursions": 0,
            "rendezvous_time_s": rendezvous, "formation_error_max_m": 40.0, "formation_error_rms_m": 5.0,
            "min_separation_m": separation, "min_obstacle_clearance_m": clearance,
            "solver": {"failures": failures, "solves": 2000, "max_failures_in_row": in_row}}


def test_overall_figures_per_mode():
    runs = [metrics(1), metrics(2, collisions=3, separation=20.0, failures=5, in_row=2),
            metrics(3, rendezvous=SUCCESS_RENDEZVOUS_S + 1), metrics(1, penalty="paper", rendezvous=None)]
    summary = summarise(runs)
    safe, paper = summary["overall"]["safe"], summary["overall"]["paper"]
    assert (safe["seeds"], safe["successes"], safe["runs_with_collision"]) == (3, 1, 1)
    assert safe["worst_min_separation_m"] == 20.0 and safe["solver_failures"] == 5 and safe["solves"] == 6000
    assert safe["max_failures_in_row"] == 2
    assert paper["runs_without_rendezvous"] == 1 and paper["median_rendezvous_time_s"] is None
    table = markdown_table(summary)
    assert "| safe | 3 | 1 | 1 | 0 | 0 |" in table and "5 of 6000" in table


def test_a_scenario_without_obstacles_has_no_clearance():
    summary = summarise([metrics(1, clearance=None), metrics(2, clearance=None)])
    assert summary["overall"]["safe"]["worst_min_obstacle_clearance_m"] is None
    assert "| - |" in markdown_table(summary)
