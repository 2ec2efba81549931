"""``formation bench``: everything issue 14 measures, in one invocation, as JSON and a Markdown table.

1. the NMPC step (bench scene of ``nmpc_bench``) per solver;
2. whole runs in one process, kinematic and on the scenario's JSBSim aircraft;
3. the plants alone;
4. the whole ``formation run SCENARIO --plant <jsbsim> --transport mavlink`` command, start-up
   included, with the peak resident memory of all its processes and of the largest one;
   then one more such run profiled (``formation.bench.profiling``): where the bridge's and the
   agents' time goes;
5. optionally (``scale_counts``), wall time and memory against the number of aircraft
   (``scale_bench``), with its plot.

Items 1, 2 and 4 are repeated ``repeats`` times and reported as medians (with the spread);
the machine is shared and noisy, so these are figures, not pass/fail checks.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from formation.bench.nmpc_bench import bench_step
from formation.bench.plant_bench import bench_plant, print_plant_bench
from formation.bench.profiling import PROFILE_DIR_ENV, profile_table, summarise_profiles
from formation.bench.scale_bench import MemorySampler, bench_scale, scale_table
from formation.scenario import KINEMATIC, Scenario, jsbsim_plant_of

__all__ = ["run_suite", "suite_markdown"]


def _median_of(runs: list[dict], keys: tuple[str, ...]) -> dict:
    """The first run's identity, each of ``keys`` as the median over the runs, and their min and max."""
    out = {k: v for k, v in runs[0].items() if k not in keys}
    for k in keys:
        values = [r[k] for r in runs]
        out[k] = float(np.median(values))
        out[f"{k}_range"] = [float(min(values)), float(max(values))]
    out["repeats"] = len(runs)
    return out


def _steps(scenario: Scenario, solvers: list[str], repeats: int, stream: TextIO) -> list[dict]:
    print(f"NMPC step, {scenario.name}: obstacle ahead, 4 neighbours inside 2 d_D, N = {scenario.nmpc.horizon_steps}, "
          f"{repeats} x 600 steps per solver", file=stream, flush=True)
    keys = ("solve_median_ms", "solve_p99_ms", "solve_max_ms", "step_median_ms", "step_p99_ms")
    rows = []
    for solver in solvers:
        r = _median_of([bench_step(scenario, solver) for _ in range(repeats)], keys)
        rows.append(r)
        print(f"  {solver:10s} solve median {r['solve_median_ms']:.3f} ms, p99 {r['solve_p99_ms']:.3f} ms; "
              f"whole step median {r['step_median_ms']:.3f} ms, p99 {r['step_p99_ms']:.3f} ms", file=stream, flush=True)
    return rows


def _inprocess_runs(scenario: Scenario, solvers: list[str], repeats: int, stream: TextIO) -> list[dict]:
    """Whole runs in one process: kinematic with each solver (but uno: minutes a run), JSBSim with the scenario's, and
    JSBSim again with its aircraft in a child process (``fly_inprocess``'s ``plant_process``, as ``formation run``
    flies it on a machine of 2 cores or more)."""
    from formation.run.inprocess import fly_inprocess

    jsbsim = scenario.with_overrides(plant=jsbsim_plant_of(scenario))
    flights = [(scenario.with_overrides(plant=KINEMATIC, solver=s), False) for s in solvers if s != "uno"]
    flights += [(jsbsim, False), (jsbsim, True)]
    rows = []
    for flown, plant_process in flights:
        runs = []
        for _ in range(repeats):
            m = fly_inprocess(flown, plant_process=plant_process).metrics
            runs.append({"plant": flown.plant_spec, "solver": flown.nmpc.solver, "plant_process": plant_process,
                         "wall_s": m["wall_time_s"], "simulated_s": m["sim_time_s"], "failures": m["solver"]["failures"]})
        r = _median_of(runs, ("wall_s",))
        rows.append(r)
        print(f"  {scenario.name} {_inprocess_label(r)}: {r['wall_s']:.2f} s wall (median of "
              f"{repeats}; {r['wall_s_range'][0]:.2f}-{r['wall_s_range'][1]:.2f}) for {r['simulated_s']:.0f} s simulated",
              file=stream, flush=True)
    return rows


def _inprocess_label(row: dict) -> str:
    """How an in-process run of the bench was flown: its plant and solver, and where its plant flew."""
    if row.get("plant_process"):
        return f"in-process transport, {row['plant']}, {row['solver']}, its aircraft in a child process"
    return f"in one process, {row['plant']}, {row['solver']}"


def _mavlink_command(scenario: Scenario, plant: str, out_dir: Path, env: dict | None = None) -> dict:
    """Run the whole ``formation run ... --transport mavlink`` command; its wall time and peak memory."""
    argv = [str(Path(sys.executable).parent / "formation"), "run", str(scenario.path), "--plant", plant,
            "--transport", "mavlink", "--seed", str(scenario.seed), "--out", str(out_dir)]
    start = time.perf_counter()
    with MemorySampler() as memory:
        done = subprocess.run(argv, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv[1:])} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    metrics = json.loads((out_dir / "metrics.json").read_text(encoding="utf-8"))
    timeline = next((line.strip() for line in done.stdout.splitlines() if line.strip().startswith("wall time:")), "")
    return {"plant": plant, "wall_s": wall, "peak_rss_mb": memory.total_mb, "largest_process_mb": memory.child_mb,
            "missed_deadlines": metrics.get("missed_deadlines", 0), "simulated_s": metrics["sim_time_s"],
            "timeline": timeline}


def _mavlink(scenario: Scenario, repeats: int, work: Path, stream: TextIO) -> tuple[dict, dict]:
    plant = jsbsim_plant_of(scenario)
    runs = [_mavlink_command(scenario, plant, work / f"mavlink_{i}") for i in range(repeats)]
    r = _median_of(runs, ("wall_s", "peak_rss_mb", "largest_process_mb"))
    print(f"  formation run {scenario.name} --plant {plant} --transport mavlink: {r['wall_s']:.2f} s for the whole "
          f"command (median of {repeats}; {r['wall_s_range'][0]:.2f}-{r['wall_s_range'][1]:.2f}), peak memory "
          f"{r['peak_rss_mb']:.0f} MB in all, {r['largest_process_mb']:.0f} MB the largest process", file=stream, flush=True)
    print(f"  {runs[-1]['timeline']}", file=stream, flush=True)
    profile_dir = work / "profile"
    profiled = _mavlink_command(scenario, plant, work / "mavlink_profiled", {**os.environ, PROFILE_DIR_ENV: str(profile_dir)})
    roles = summarise_profiles(profile_dir)
    print(f"  one more run profiled (cProfile; {profiled['wall_s']:.2f} s with the profiler on):", file=stream)
    print(profile_table(roles), file=stream, flush=True)
    return r, {"wall_s": profiled["wall_s"], "roles": roles}


def run_suite(scenario: Scenario, solvers: list[str], stream: TextIO, out: Path | None = None, repeats: int = 3,
              mavlink: bool = True, scale_counts: list[int] | None = None, scale_source: Path | None = None,
              scale_duration_s: float = 60.0) -> dict:
    """Measure, print and return the figures (see the module's doc); JSON to ``out`` and Markdown beside it.

    The scale figures grow ``scale_source`` (a scenario with a generated formation) to each of ``scale_counts``.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    figures: dict = {"scenario": scenario.name, "repeats": repeats, "cpu_count": os.cpu_count()}
    figures["step"] = _steps(scenario, solvers, repeats, stream)
    figures["inprocess"] = _inprocess_runs(scenario, solvers, repeats, stream)
    print("Plants alone (no controller), 200 s of the scenario's start:", file=stream)
    figures["plant"] = []
    for plant in (KINEMATIC, jsbsim_plant_of(scenario)):
        figures["plant"].append(bench_plant(scenario.with_overrides(plant=plant)))
        print_plant_bench(figures["plant"][-1], stream)
    with tempfile.TemporaryDirectory(prefix="formation-bench-") as tmp:
        work = Path(tmp)
        if mavlink:
            figures["mavlink"], figures["profile"] = _mavlink(scenario, repeats, work, stream)
        if scale_counts:
            scale_dir = (out.parent / "bench_scale") if out is not None else work / "scale"
            if scale_source is None:
                raise ValueError("scale_counts need a scale_source (a scenario with [formation] count)")
            print(f"Scale: {scale_source.stem} grown to {', '.join(map(str, scale_counts))} aircraft, "
                  f"{scale_duration_s:g} s each:", file=stream, flush=True)
            figures["scale"] = bench_scale(scale_source, scale_counts, scale_duration_s, scale_dir, stream)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
        out.with_suffix(".md").write_text(suite_markdown(figures), encoding="utf-8")
        print(f"wrote {out} and {out.with_suffix('.md')}", file=stream)
    return figures


def suite_markdown(figures: dict) -> str:
    """The figures as the Markdown tables the README shows."""
    n = figures["repeats"]
    lines = [f"Medians of {n} repeats ({figures['cpu_count']} CPUs); in brackets the range.", "",
             "| NMPC step (bench scene) | solve median | solve p99 | whole step median | whole step p99 |",
             "| --- | --- | --- | --- | --- |"]
    for r in figures["step"]:
        lines.append(f"| {r['solver']} | {r['solve_median_ms']:.3f} ms | {r['solve_p99_ms']:.3f} ms | "
                     f"{r['step_median_ms']:.3f} ms ({r['step_median_ms_range'][0]:.3f}-{r['step_median_ms_range'][1]:.3f}) "
                     f"| {r['step_p99_ms']:.3f} ms |")
    lines += ["", "| whole run | wall | peak memory, all processes (PSS) | largest process (RSS) |", "| --- | --- | --- | --- |"]
    for r in figures["inprocess"]:
        lines.append(f"| {figures['scenario']} {_inprocess_label(r)} (the flight) | {r['wall_s']:.2f} s "
                     f"({r['wall_s_range'][0]:.2f}-{r['wall_s_range'][1]:.2f}) | - | - |")
    if "mavlink" in figures:
        r = figures["mavlink"]
        lines.append(f"| `formation run {figures['scenario']} --plant {r['plant']} --transport mavlink` | "
                     f"{r['wall_s']:.2f} s ({r['wall_s_range'][0]:.2f}-{r['wall_s_range'][1]:.2f}) | "
                     f"{r['peak_rss_mb']:.0f} MB | {r['largest_process_mb']:.0f} MB |")
    lines += ["", "| plant alone | aircraft | x real time | per aircraft-step |", "| --- | --- | --- | --- |"]
    for p in figures["plant"]:
        lines.append(f"| {p['plant']} | {p['aircraft']} | {p['real_time_factor']:.0f} | {p['us_per_aircraft_step']:.1f} us |")
    if "profile" in figures:
        lines += ["", f"Where a profiled MAVLink run's time goes ({figures['profile']['wall_s']:.1f} s with cProfile on):", "",
                  profile_table(figures["profile"]["roles"])]
    if "scale" in figures:
        lines += ["", scale_table(figures["scale"]).rstrip("\n")]
    return "\n".join(lines) + "\n"
