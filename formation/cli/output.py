"""What the ``formation`` commands print, how they exit on bad input, and the checks and steps several share."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from formation.results.metrics import format_metric
from formation.scenario import ScenarioError, load_scenario

__all__ = ["EXIT_BAD_INPUT", "summary_table", "print_error", "require_positive", "write_fitted_time_constants"]

EXIT_BAD_INPUT = 2
"""Exit status of a command refused for its input (as argparse exits on bad arguments)."""


def print_error(message) -> int:
    """Print ``formation: error: <message>`` to stderr; return EXIT_BAD_INPUT, for the command to exit with."""
    print(f"formation: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def parse_wind(text: str | None) -> tuple[float, float] | None:
    """``--wind SPEED@FROM`` (m/s, degrees the wind blows from, as ArduPilot's SIM_WIND_SPD / SIM_WIND_DIR) -> the pair."""
    if text is None:
        return None
    speed, sep, from_deg = text.partition("@")
    try:
        pair = (float(speed), float(from_deg)) if sep else None
    except ValueError:
        pair = None
    if pair is None or not all(math.isfinite(x) for x in pair) or pair[0] < 0:
        raise ScenarioError(f"--wind {text!r}: expected SPEED@FROM, a speed >= 0 in m/s and the direction it blows "
                            "from in degrees (e.g. 10@270: 10 m/s from the west)")
    return pair


def require_positive(option: str, value: float | None) -> None:
    """ScenarioError unless ``value`` (of the command-line ``option``) is None or a finite number > 0."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ScenarioError(f"{option} must be > 0, got {value}")


def write_fitted_time_constants(scenario_file: str, alpha_roll_s: float, alpha_v_s: float) -> None:
    """Write fitted time constants (s) into a scenario file, check it still loads, and say so.

    Raises ScenarioError if the file cannot be written or no longer loads.
    """
    from formation.identify.airframe import write_time_constants

    try:
        write_time_constants(Path(scenario_file), alpha_roll_s, alpha_v_s)
    except (OSError, ValueError) as exc:
        raise ScenarioError(str(exc)) from None
    load_scenario(scenario_file)  # the file must still load
    print(f"wrote alpha_roll_s = {alpha_roll_s:.2f} and alpha_v_s = {alpha_v_s:.2f} into {scenario_file}")


def summary_table(metrics: dict) -> str:
    """A short human table of one run's metrics."""
    s = metrics["solver"]
    rows = [
        ("rendezvous time (s)", format_metric(metrics["rendezvous_time_s"])),
        ("formation error after it, rms / max (m)",
         f"{format_metric(metrics['formation_error_rms_m'])} / {format_metric(metrics['formation_error_max_m'])}"),
        ("min separation (m)", format_metric(metrics["min_separation_m"])),
        ("min obstacle clearance (m)", format_metric(metrics["min_obstacle_clearance_m"])),
        ("collisions / incursions", f"{metrics['collisions']} / {metrics['obstacle_incursions']}"),
        ("command violations", str(metrics["command_violations"])),
        *([("missed deadlines (of agent-steps)", _missed(metrics["missed_deadlines"], s["solves"]))]
          if metrics.get("transport") == "mavlink" else []),
        ("obstacle / collision avoidance steps",
         f"{metrics['obstacle_avoidance_steps']} / {metrics['collision_avoidance_steps']}"),
        (f"solver {s['name']}: solves, failures", f"{s['solves']}, {s['failures']}"),
        ("solve time median / p99 / max (ms)",
         f"{format_metric(s['median_ms'], 2)} / {format_metric(s['p99_ms'], 2)} / {format_metric(s['max_ms'], 2)}"),
        ("wall time (s)", format_metric(metrics["wall_time_s"], 2)),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _missed(missed: int, steps: int) -> str:
    """The deadlines missed over MAVLink, with their share of the agent-steps when there are any."""
    return f"{missed} of {steps} ({100.0 * missed / steps:.1f} %)" if missed and steps else str(missed)
