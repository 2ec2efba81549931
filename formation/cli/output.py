"""What the ``formation`` commands print, and how they exit on bad input."""

from __future__ import annotations

__all__ = ["EXIT_BAD_INPUT", "summary_table"]

EXIT_BAD_INPUT = 2


def _fmt(value, digits: int = 1) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def summary_table(metrics: dict) -> str:
    """A short human table of one run's metrics."""
    s = metrics["solver"]
    rows = [
        ("rendezvous time (s)", _fmt(metrics["rendezvous_time_s"])),
        ("formation error after it, rms / max (m)",
         f"{_fmt(metrics['formation_error_rms_m'])} / {_fmt(metrics['formation_error_max_m'])}"),
        ("min separation (m)", _fmt(metrics["min_separation_m"])),
        ("min obstacle clearance (m)", _fmt(metrics["min_obstacle_clearance_m"])),
        ("collisions / incursions", f"{metrics['collisions']} / {metrics['obstacle_incursions']}"),
        ("command violations", str(metrics["command_violations"])),
        ("obstacle / collision avoidance steps",
         f"{metrics['obstacle_avoidance_steps']} / {metrics['collision_avoidance_steps']}"),
        (f"solver {s['name']}: solves, failures", f"{s['solves']}, {s['failures']}"),
        ("solve time median / p99 / max (ms)", f"{_fmt(s['median_ms'], 2)} / {_fmt(s['p99_ms'], 2)} / {_fmt(s['max_ms'], 2)}"),
        ("wall time (s)", _fmt(metrics["wall_time_s"], 2)),
    ]
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)
