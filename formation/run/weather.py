"""Results against the weather: one scenario flown over seeds in still air, in wind, in turbulence, with real GPS.

``formation weather SCENARIO`` flies every condition of ``conditions(scenario)`` for each seed
(in parallel processes, in one process each) and writes ``weather.json``, ``weather.md`` (the
README's table) and ``weather.png``. Wind directions are taken relative to the reference's
initial course: *front* blows from ahead (a headwind), *side* from the left, *behind* from
behind (a tailwind).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import TextIO

from formation.results.metrics import format_metric
from formation.run.executors import ExecutorChoice, open_executor, results_as_completed
from formation.run.sweep import run_succeeded, smallest, task_scenario_path, upper_median
from formation.scenario import ScenarioError
from mission.sensors import SensorParams
from mission.setting_error import SettingError
from mission.wind import Wind

__all__ = ["Condition", "conditions", "fly_condition", "run_weather", "weather_table"]

WIND_SPEEDS_M_S = (5.0, 10.0, 15.0)
RELATIVE_FROM_DEG = MappingProxyType({"front": 0.0, "side": -90.0, "behind": 180.0})
_PHRASES = MappingProxyType({"front": "from ahead", "side": "from the left", "behind": "from behind"})
GPS_5HZ = SensorParams(gps_rate_hz=5.0, gps_lag_s=0.2, gps_noise_m=1.0, gps_velocity_noise_m_s=0.1,
                       airspeed_noise_m_s=0.5)
"""The issue's GPS case: 5 Hz, 200 ms late, 1 m of noise (with 0.1 m/s of velocity and 0.5 m/s of airspeed noise)."""


@dataclass(frozen=True)
class Condition:
    """One weather (and sensor) condition of the table."""

    label: str
    wind: Wind
    sensors: SensorParams = SensorParams()
    wind_speed_m_s: float = 0.0
    """For the plot: the steady wind's speed."""
    direction: str = ""
    """For the plot: front, side or behind ("" for the rows that are not a steady wind)."""


def conditions(reference_course_deg: float) -> list[Condition]:
    """Still air (the reference row), 5/10/15 m/s from the front, the side and behind, light and moderate turbulence,
    and still air with the GPS of ``GPS_5HZ``."""
    rows = [Condition("still air (reference)", Wind())]
    for direction, offset in RELATIVE_FROM_DEG.items():
        for speed in WIND_SPEEDS_M_S:
            from_deg = (reference_course_deg + offset) % 360.0
            rows.append(Condition(f"{speed:g} m/s {_PHRASES[direction]} ({from_deg:g} deg)", Wind(speed, from_deg),
                                  wind_speed_m_s=speed, direction=direction))
    rows.append(Condition("light turbulence", Wind(turbulence="light")))
    rows.append(Condition("moderate turbulence", Wind(turbulence="moderate")))
    rows.append(Condition("GPS 5 Hz, 200 ms late, 1 m noise", Wind(), GPS_5HZ))
    return rows


def fly_condition(scenario_path: str, seed: int, plant: str | None, condition: Condition) -> dict:
    """One run of ``condition`` (in a worker process); returns its metrics.json dict with the condition's label."""
    from formation.run.inprocess import fly_inprocess
    from formation.scenario import load_scenario

    scenario = load_scenario(scenario_path).with_overrides(seed=seed, plant=plant)
    scenario = replace(scenario, wind=condition.wind, sensors=condition.sensors)
    metrics = fly_inprocess(scenario).metrics
    metrics["condition"] = condition.label
    return metrics


def _summary_row(condition: Condition, runs: list[dict]) -> dict:
    settled = [m["formation_error_max_settled_m"] for m in runs]
    return {
        "condition": condition.label, "wind_speed_m_s": condition.wind_speed_m_s, "direction": condition.direction,
        "seeds": len(runs), "successes": sum(run_succeeded(m) for m in runs),
        "runs_with_collision": sum(m["collisions"] > 0 for m in runs),
        "runs_with_incursion": sum(m["obstacle_incursions"] > 0 for m in runs),
        "median_rendezvous_time_s": upper_median([m["rendezvous_time_s"] for m in runs]),
        "median_settled_error_m": upper_median(settled),
        "median_error_rms_m": upper_median([m["formation_error_rms_m"] for m in runs]),
        "worst_settled_error_m": max((s for s in settled if s is not None), default=None),
        "worst_min_separation_m": smallest([m["min_separation_m"] for m in runs]),
        "solver_failures": sum(m["solver"]["failures"] for m in runs),
        "solves": sum(m["solver"]["solves"] for m in runs),
    }


def weather_table(rows: list[dict]) -> str:
    """weather.md: one row per condition."""
    lines = ["| condition | seeds | successes | with collision | with incursion | median rendezvous (s) "
             "| settled error median / worst (m) | error rms, median (m) | worst min separation (m) | failed solves |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        lines.append("| " + " | ".join(str(c) for c in (
            r["condition"], r["seeds"], r["successes"], r["runs_with_collision"], r["runs_with_incursion"],
            format_metric(r["median_rendezvous_time_s"]),
            f"{format_metric(r['median_settled_error_m'])} / {format_metric(r['worst_settled_error_m'])}",
            format_metric(r["median_error_rms_m"]), format_metric(r["worst_min_separation_m"]),
            f"{r['solver_failures']} of {r['solves']}")) + " |")
    return "\n".join(lines) + "\n"


def _plot(rows: list[dict], path: Path, title: str) -> None:
    """Settled error and rendezvous time against the wind speed, one line per direction, still air at 0."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    still = rows[0]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for direction in RELATIVE_FROM_DEG:
        mine = [still] + [r for r in rows if r["direction"] == direction]
        speeds = [r["wind_speed_m_s"] for r in mine]
        axes[0].plot(speeds, [r["median_settled_error_m"] or math.nan for r in mine], "o-", label=_PHRASES[direction])
        axes[1].plot(speeds, [r["median_rendezvous_time_s"] or math.nan for r in mine], "o-", label=_PHRASES[direction])
    for r, marker in zip((r for r in rows if r["condition"].endswith("turbulence")), ("s", "D")):
        for ax, key in ((axes[0], "median_settled_error_m"), (axes[1], "median_rendezvous_time_s")):
            ax.plot([0.0], [r[key] or math.nan], marker, label=r["condition"])
    axes[0].set_ylabel("settled formation error, median over seeds (m)")
    axes[1].set_ylabel("rendezvous time, median over seeds (s)")
    for ax in axes:
        ax.set_xlabel("steady wind (m/s)")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _flyable(scenario, condition: Condition, stream: TextIO) -> bool:
    """Whether ``scenario`` can fly ``condition`` (turbulence needs JSBSim); says so when it cannot."""
    try:
        replace(scenario, wind=condition.wind, sensors=condition.sensors)
    except SettingError as exc:
        print(f"  left out: {condition.label} ({exc.reason()})", file=stream, flush=True)
        return False
    return True


def run_weather(scenario_path: Path, *, seeds: list[int], plant: str | None, out_dir: Path, jobs: int | None,
                stream: TextIO, only: list[str] | None = None, dask: bool = False,
                scheduler: str | None = None) -> list[dict]:
    """Fly every condition (those whose label contains one of ``only``, if given) for every seed; write the results.

    The runs go where ``run_sweep``'s do: ``jobs`` local processes, a local Dask cluster (``dask``) or a ``scheduler``.
    """
    from formation.scenario import load_scenario

    scenario = load_scenario(scenario_path).with_overrides(plant=plant)
    chosen = [c for c in conditions(math.degrees(scenario.reference.psi0_rad))
              if (not only or any(o in c.label for o in only)) and _flyable(scenario, c, stream)]
    if not chosen:
        raise ScenarioError(f"formation weather: no condition to fly on {scenario.plant_spec}"
                            f"{' among --only ' + ', '.join(only) if only else ''}")
    tasks = [(task_scenario_path(scenario_path), s, plant, c) for c in chosen for s in seeds]
    by_label: dict[str, list[dict]] = {c.label: [] for c in chosen}
    with open_executor(ExecutorChoice(jobs=jobs, dask=dask, scheduler=scheduler)) as pool:
        print(f"weather {scenario.name} on {scenario.plant_spec}: {len(chosen)} conditions x {len(seeds)} seeds = "
              f"{len(tasks)} runs {pool.description}", file=stream, flush=True)
        for done, ((_, seed, _, condition), m) in enumerate(results_as_completed(pool, fly_condition, tasks), start=1):
            by_label[condition.label].append(m)
            print(f"  [{done:3d}/{len(tasks)}] {condition.label}, seed {seed}: rendezvous "
                  f"{format_metric(m['rendezvous_time_s'])} s, settled error "
                  f"{format_metric(m['formation_error_max_settled_m'])} m, min separation "
                  f"{format_metric(m['min_separation_m'])} m, collisions {m['collisions']}", file=stream, flush=True)
    rows = [_summary_row(c, by_label[c.label]) for c in chosen]
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "weather.json").write_text(json.dumps({"scenario": scenario.name, "plant": scenario.plant_spec,
                                                      "seeds": seeds, "conditions": rows}, indent=2) + "\n",
                                          encoding="utf-8")
    table = weather_table(rows)
    (out_dir / "weather.md").write_text(table, encoding="utf-8")
    if rows and rows[0]["condition"].startswith("still air") and any(r["direction"] for r in rows):
        _plot(rows, out_dir / "weather.png", f"{scenario.name} on {scenario.plant_spec}, {len(seeds)} seeds")
    print(table, file=stream, flush=True)
    return rows
