"""Many seeded runs of one scenario in parallel (local processes or Dask, ``executors``), and their summary table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable, TextIO

from formation.results.metrics import format_metric
from formation.run.executors import ExecutorChoice, open_executor, results_as_completed

__all__ = ["SUCCESS_RENDEZVOUS_S", "fly_seed", "fly_seeds", "task_scenario_path", "run_sweep", "summarise",
           "markdown_table", "run_succeeded", "smallest", "upper_median"]

SUCCESS_RENDEZVOUS_S = 150.0
"""A run succeeds if it meets its formation within this many seconds, without collision or incursion."""


def fly_seed(scenario_path: str, seed: int, penalty: str, solver: str | None, plant: str | None = None,
             wind: tuple[float, float] | None = None) -> dict:
    """One run (in a worker process); returns its metrics.json dict."""
    from formation.run.inprocess import fly_inprocess
    from formation.scenario import load_scenario

    scenario = load_scenario(scenario_path).with_overrides(seed=seed, penalty=penalty, solver=solver, plant=plant,
                                                           wind=wind)
    metrics = fly_inprocess(scenario).metrics
    metrics["penalty"] = penalty
    return metrics


def run_succeeded(m: dict) -> bool:
    """Whether the run of metrics ``m`` is a success: no collision, no incursion, rendezvous in time."""
    r = m["rendezvous_time_s"]
    return m["collisions"] == 0 and m["obstacle_incursions"] == 0 and r is not None and r <= SUCCESS_RENDEZVOUS_S


def summarise(runs: list[dict]) -> dict:
    """Per seed rows and, per penalty mode, the overall figures (the summary.json of a sweep).

    Medians are upper medians of the runs that have the figure; ``worst_*`` are minima over the runs.
    """
    rows = []
    for m in sorted(runs, key=lambda m: (m["penalty"], m["seed"])):
        rows.append({
            "penalty": m["penalty"], "seed": m["seed"], "collisions": m["collisions"],
            "obstacle_incursions": m["obstacle_incursions"], "rendezvous_time_s": m["rendezvous_time_s"],
            "formation_error_max_m": m["formation_error_max_m"], "formation_error_rms_m": m["formation_error_rms_m"],
            "min_separation_m": m["min_separation_m"], "min_obstacle_clearance_m": m["min_obstacle_clearance_m"],
            "solver_failures": m["solver"]["failures"], "solves": m["solver"]["solves"],
            "max_failures_in_row": m["solver"].get("max_failures_in_row"), "success": run_succeeded(m),
        })
    overall = {}
    for penalty in sorted({r["penalty"] for r in rows}):
        mine = [r for r in rows if r["penalty"] == penalty]
        overall[penalty] = {
            "seeds": len(mine),
            "successes": sum(r["success"] for r in mine),
            "runs_with_collision": sum(r["collisions"] > 0 for r in mine),
            "runs_with_incursion": sum(r["obstacle_incursions"] > 0 for r in mine),
            "runs_without_rendezvous": sum(r["rendezvous_time_s"] is None for r in mine),
            "median_rendezvous_time_s": upper_median([r["rendezvous_time_s"] for r in mine]),
            "worst_min_separation_m": smallest([r["min_separation_m"] for r in mine]),
            "worst_min_obstacle_clearance_m": smallest([r["min_obstacle_clearance_m"] for r in mine]),
            "median_formation_error_max_m": upper_median([r["formation_error_max_m"] for r in mine]),
            "solves": sum(r["solves"] for r in mine),
            "solver_failures": sum(r["solver_failures"] for r in mine),
            "max_failures_in_row": max((r["max_failures_in_row"] or 0) for r in mine),
        }
    return {"success_rule": f"no collision, no incursion, rendezvous within {SUCCESS_RENDEZVOUS_S:.0f} s",
            "overall": overall, "runs": rows}


def smallest(values):
    """The smallest of the values that are not None (None if there are none: a scenario without obstacles)."""
    vals = [v for v in values if v is not None]
    return min(vals) if vals else None


def upper_median(values):
    """The upper median of the values that are not None (None if there are none)."""
    vals = sorted(v for v in values if v is not None)
    return vals[len(vals) // 2] if vals else None


def _row(cells: list) -> str:
    """One row of a Markdown table."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def markdown_table(summary: dict) -> str:
    """summary.md: a Markdown table of the overall figures per penalty mode, then one of every run."""
    lines = ["| penalty | seeds | successes | with collision | with incursion | no rendezvous | median rendezvous (s) "
             "| median error max (m) | worst min separation (m) | worst min clearance (m) | failed solves "
             "| most failed in a row |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for penalty, o in summary["overall"].items():
        lines.append(_row([penalty, o["seeds"], o["successes"], o["runs_with_collision"], o["runs_with_incursion"],
                           o["runs_without_rendezvous"], format_metric(o["median_rendezvous_time_s"]),
                           format_metric(o["median_formation_error_max_m"]), format_metric(o["worst_min_separation_m"]),
                           format_metric(o["worst_min_obstacle_clearance_m"]),
                           f"{o['solver_failures']} of {o['solves']}", o["max_failures_in_row"]]))
    lines += ["", "| penalty | seed | collisions | incursions | rendezvous (s) | error max (m) | min separation (m) "
              "| min clearance (m) | solver failures | success |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in summary["runs"]:
        lines.append(_row([r["penalty"], r["seed"], r["collisions"], r["obstacle_incursions"],
                           format_metric(r["rendezvous_time_s"]), format_metric(r["formation_error_max_m"]),
                           format_metric(r["min_separation_m"]), format_metric(r["min_obstacle_clearance_m"]),
                           r["solver_failures"], "yes" if r["success"] else "no"]))
    return "\n".join(lines) + "\n"


def fly_seeds(scenario_path: Path | str, *, seeds: Iterable[int], penalties: list[str], solver: str | None,
              executor: ExecutorChoice, stream: TextIO, plant: str | None = None,
              wind: tuple[float, float] | None = None) -> list[dict]:
    """Fly every seed with every penalty mode on ``executor``; return their metrics.json dicts as they finished.

    Prints where the runs go, then a line per run as it finishes, to ``stream``. A run that raises makes this raise.
    """
    seeds = list(seeds)
    tasks = [(task_scenario_path(scenario_path), s, p, solver, plant, wind) for p in penalties for s in seeds]
    runs = []
    with open_executor(executor) as pool:
        print(f"sweeping {len(tasks)} runs ({len(seeds)} seeds x {', '.join(penalties)}) {pool.description}",
              file=stream, flush=True)
        for done, ((_, seed, penalty, *_), m) in enumerate(results_as_completed(pool, fly_seed, tasks), start=1):
            runs.append(m)
            print(f"  [{done:3d}/{len(tasks)}] {penalty:6s} seed {seed:3d}: "
                  f"rendezvous {format_metric(m['rendezvous_time_s'])} s, "
                  f"collisions {m['collisions']}, incursions {m['obstacle_incursions']}, "
                  f"min separation {format_metric(m['min_separation_m'])} m", file=stream, flush=True)
    return runs


def task_scenario_path(scenario_path: Path | str) -> str:
    """The scenario as a worker is given it: a file as an absolute path (a worker may run in another directory,
    or on another host that has the file at the same path), a shipped scenario by its name."""
    file = Path(scenario_path)
    return str(file.resolve()) if file.is_file() else str(scenario_path)


def run_sweep(scenario_path: Path, *, seeds: Iterable[int], penalties: list[str], solver: str | None,
              out_dir: Path, jobs: int | None, stream: TextIO, plant: str | None = None,
              wind: tuple[float, float] | None = None, dask: bool = False, scheduler: str | None = None) -> dict:
    """Fly every seed with every penalty mode; return the summary.

    The runs go to ``jobs`` local processes (default: the CPU count), or with ``dask`` to a local Dask
    cluster of ``jobs`` workers, or to the Dask ``scheduler`` at that address (see ``executors``); the
    same seeds give the same summary on each. Prints a line per finished run and the table to
    ``stream``; writes summary.json and summary.md into ``out_dir``. A run that raises makes the sweep raise.
    """
    runs = fly_seeds(scenario_path, seeds=seeds, penalties=penalties, solver=solver, stream=stream, plant=plant,
                     wind=wind, executor=ExecutorChoice(jobs=jobs, dask=dask, scheduler=scheduler))
    summary = summarise(runs)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    table = markdown_table(summary)
    (out_dir / "summary.md").write_text(table, encoding="utf-8")
    print(table, file=stream)
    print(f"wrote {out_dir}/summary.json and summary.md", file=stream)
    return summary
