"""The run's console summary: what a person reads first after a run."""

import re

from formation.cli.output import summary_table


def _metrics(transport: str, missed: int) -> dict:
    return {"rendezvous_time_s": 112.5, "formation_error_rms_m": 4.0, "formation_error_max_m": 49.3,
            "min_separation_m": 124.6, "min_obstacle_clearance_m": 230.1, "collisions": 0, "obstacle_incursions": 0,
            "command_violations": 0, "obstacle_avoidance_steps": 122, "collision_avoidance_steps": 420,
            "solver": {"name": "sqpmethod", "solves": 2000, "failures": 0, "median_ms": 0.17, "p99_ms": 2.2,
                       "max_ms": 7.0},
            "wall_time_s": 2.9, "transport": transport, "missed_deadlines": missed}


def test_a_mavlink_run_says_how_many_deadlines_its_agents_missed():
    assert re.search(r"missed deadlines \(of agent-steps\) +0\n", summary_table(_metrics("mavlink", 0)))
    assert re.search(r"missed deadlines \(of agent-steps\) +50 of 2000 \(2\.5 %\)\n",
                     summary_table(_metrics("mavlink", 50)))
    assert "missed deadlines" not in summary_table(_metrics("inprocess", 0))  # one process has no deadlines
