"""The ``formation`` command: each subcommand parses its arguments and calls a plain function."""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

from controller.settings import PENALTY_MODES
from controller.solvers import SOLVERS
from formation.bench.profiling import PROFILE_DIR_ENV, profiled
from formation.cli.logs import add_log_commands
from formation.cli.mavlink_commands import add_mavlink_commands
from formation.cli.output import parse_wind, print_error, require_positive, summary_table, write_fitted_time_constants
from formation.run.lifetime import Terminated, die_with_parent, terminate_on_sigterm
from formation.scenario import ScenarioError, load_scenario

__all__ = ["main", "build_parser", "run_command"]


def _progress_printer(stream):
    """A ``fly_inprocess`` progress callback printing a line to ``stream`` every 10 % of the run, and at its end."""
    state = {"last": -1}

    def report(done: int, total: int, info: dict) -> None:
        percent = int(100 * done / total)
        if percent // 10 != state["last"] // 10 or done == total:
            state["last"] = percent
            print(f"  t = {info['t_s']:6.1f} s  ({percent:3d}%)  largest distance error {info['max_error_m']:8.1f} m",
                  file=stream, flush=True)

    return report


def cmd_run(args) -> int:
    """``formation run``: fly a scenario in one process or over MAVLink, and write its run directory.

    Returns 1 if a MAVLink run failed (its processes' logs are kept), 0 otherwise.
    """
    from formation.results.plots import pyplot
    from formation.results.run_dir import write_run_dir

    scenario = load_scenario(args.scenario).with_overrides(seed=args.seed, penalty=args.penalty, solver=args.solver,
                                                           plant=args.plant, delay_max_steps=args.delay_max,
                                                           wind=parse_wind(args.wind))
    require_positive("--speedup", args.speedup)
    if args.speedup is not None and args.transport != "mavlink":
        raise ScenarioError("--speedup applies to --transport mavlink only")
    if args.link != "udp" and args.transport != "mavlink":
        raise ScenarioError("--link applies to --transport mavlink only")
    if args.tolerate_agent_loss and args.transport != "mavlink":
        raise ScenarioError("--tolerate-agent-loss applies to --transport mavlink only")
    faults = {name: getattr(args, name) for name in ("loss", "duplicate", "reorder")}
    for name, value in faults.items():
        if not 0.0 <= value <= 1.0:
            raise ScenarioError(f"--{name} = {value:g}: must be a probability within [0, 1]")
        if value and args.transport != "mavlink":
            raise ScenarioError(f"--{name} applies to --transport mavlink only (the agents' UDP exchange)")
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    print(f"flying {scenario.name}: {scenario.vehicles} UAVs, {scenario.duration_s:.0f} s, seed {scenario.seed}, "
          f"{scenario.nmpc.penalty} penalty, solver {scenario.nmpc.solver}, plant {scenario.plant_spec}, "
          f"transport {args.transport}", flush=True)
    tlogs = None
    if args.transport == "mavlink":
        from formation.run.over_mavlink import MavlinkRunOptions, RunFailure, fly_mavlink, new_work_dir

        work = new_work_dir(out.resolve().parent)
        # the plots' matplotlib imported meanwhile: this process only waits while the others fly (0.25 s saved)
        threading.Thread(target=pyplot, name="import-matplotlib", daemon=True).start()
        try:
            result = fly_mavlink(scenario, work, MavlinkRunOptions(speedup=args.speedup, link=args.link,
                                                                   tolerate_agent_loss=args.tolerate_agent_loss, **faults),
                                 stream=sys.stdout)
            tlogs = work / "tlogs"
            for step_log in sorted(work.glob("agent*.csv")):  # the agents' step logs go beside the tlogs (report)
                shutil.move(str(step_log), str(tlogs / step_log.name))
            write_run_dir(out, scenario, result.record, result.metrics, tlog_dir=tlogs, parallel_plots=True)
        except RunFailure as exc:
            print(f"formation: run failed: {exc}", file=sys.stderr)
            print(f"formation: the processes' logs are kept in {work}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: every process is stopped by now; say where their logs are
            print(f"formation: the processes' logs are kept in {work}", file=sys.stderr)
            raise
        shutil.rmtree(work, ignore_errors=True)
    else:
        from formation.run.inprocess import fly_inprocess
        from sim.plant_process import PlantProcess

        result = fly_inprocess(scenario, progress=_progress_printer(sys.stdout), plant_process=PlantProcess.worthwhile())
        write_run_dir(out, scenario, result.record, result.metrics, parallel_plots=True)
    print(summary_table(result.metrics))
    for lost in result.lost_agents:
        print(f"  lost during the run: {lost}")
    print(f"wrote {out}/ (metrics.json, trajectory.csv, trajectories.png, controls.png, distance_error.png, "
          f"separation.png{', tlogs/ with agent<i>.csv' if tlogs else ''})")
    return 0


def cmd_weather(args) -> int:
    """``formation weather``: fly a scenario over seeds in still air, wind, turbulence and with real GPS; the table."""
    from formation.run.weather import run_weather

    load_scenario(args.scenario).with_overrides(plant=args.plant)  # refuse before starting processes
    scenario = load_scenario(args.scenario)
    if args.seeds < 1:
        raise ScenarioError(f"--seeds must be >= 1, got {args.seeds}")
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}_weather"
    with _executor_refusals():
        run_weather(Path(args.scenario), seeds=list(range(args.first_seed, args.first_seed + args.seeds)),
                    plant=args.plant, out_dir=out, stream=sys.stdout, only=args.only, **_executor_options(args))
    return 0


def cmd_bench_scale(args) -> int:
    """``formation bench-scale``: wall time, cost per aircraft-step and memory against the number of aircraft."""
    from formation.bench.scale_bench import bench_scale
    from formation.scenario.loader import scenario_path

    if not args.counts or min(args.counts) < 1:
        raise ScenarioError("--counts must be one or more numbers of aircraft >= 1")
    require_positive("--duration", args.duration)
    source = scenario_path(args.scenario)
    try:
        bench_scale(source, args.counts, args.duration, Path(args.out), sys.stdout, mavlink=not args.no_mavlink)
    except ValueError as exc:  # no [formation] count in the file
        raise ScenarioError(str(exc)) from None
    return 0


def cmd_sweep(args) -> int:
    """``formation sweep``: fly many seeds (and penalty modes) in parallel and write their summary."""
    from formation.run.sweep import run_sweep

    wind = parse_wind(args.wind)
    load_scenario(args.scenario).with_overrides(plant=args.plant, solver=args.solver, wind=wind)  # refuse before starting
    scenario = load_scenario(args.scenario)
    penalties = args.penalty or [scenario.nmpc.penalty]
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}_sweep"
    with _executor_refusals():
        run_sweep(Path(args.scenario), seeds=range(args.first_seed, args.first_seed + args.seeds), penalties=penalties,
                  solver=args.solver, out_dir=out, stream=sys.stdout, plant=args.plant, wind=wind,
                  **_executor_options(args))
    return 0


def _executor_options(args) -> dict:
    """``jobs``, ``dask`` and ``scheduler`` of a sweep or weather command, checked against each other."""
    if args.jobs is not None and args.jobs < 1:
        raise ScenarioError(f"--jobs must be >= 1, got {args.jobs}")
    if args.scheduler is not None and args.jobs is not None:
        raise ScenarioError("--jobs sizes the local pool or the --dask cluster; with --scheduler the scheduler's "
                            "workers run the tasks")
    return {"jobs": args.jobs, "dask": args.dask, "scheduler": args.scheduler}


@contextmanager
def _executor_refusals():
    """An executor that cannot be had (Dask missing, scheduler unreachable) as a one-line refusal, exit 2."""
    from formation.run.executors import ExecutorUnavailable

    try:
        yield
    except ExecutorUnavailable as exc:
        raise ScenarioError(str(exc)) from None


def _add_executor_options(parser: argparse.ArgumentParser) -> None:
    """--jobs, --dask and --scheduler: where the runs go."""
    parser.add_argument("--jobs", type=int, default=None,
                        help="parallel processes, or workers of the --dask cluster (default: CPU count)")
    parser.add_argument("--dask", action="store_true",
                        help="run on a local Dask cluster of --jobs single-threaded worker processes "
                        "(needs dask[distributed])")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on the workers of this running Dask scheduler, e.g. tcp://HOST:8786 "
                        "(needs dask[distributed]; every worker must see the scenario file at the same path)")


def cmd_bench(args) -> int:
    """``formation bench``: the NMPC step, whole runs, the plants, the MAVLink command and its profile; the scale."""
    from formation.bench.suite import run_suite
    from formation.scenario.loader import scenario_path

    scenario = load_scenario(args.scenario)
    if args.repeats < 1:
        raise ScenarioError(f"--repeats must be >= 1, got {args.repeats}")
    if args.scale is not None and (not args.scale or min(args.scale) < 1):
        raise ScenarioError("--scale must be one or more numbers of aircraft >= 1")
    require_positive("--scale-duration", args.scale_duration)
    scale_source = scenario_path(args.scale_scenario) if args.scale else None
    try:
        run_suite(scenario, solvers=args.solver or list(SOLVERS), stream=sys.stdout,
                  out=Path(args.out) if args.out else None, repeats=args.repeats, mavlink=not args.no_mavlink,
                  scale_counts=args.scale, scale_source=scale_source, scale_duration_s=args.scale_duration)
    except ValueError as exc:  # the scale scenario has no [formation] count
        raise ScenarioError(str(exc)) from None
    return 0


def cmd_identify_airframe(args) -> int:
    """``formation identify-airframe``: fit the NMPC's time constants to a JSBSim aircraft's steps, and write them."""
    from formation.identify.airframe import identify_airframe
    from formation.identify.plot import write_identification_plot
    from formation.scenario import KINEMATIC, normalise_plant_spec, plant_airframe
    from sim.airframes import AirframeError

    spec = normalise_plant_spec(args.plant)
    if spec == KINEMATIC:
        raise ScenarioError("identify-airframe flies a JSBSim aircraft: give jsbsim or jsbsim:AIRCRAFT")
    airframe = plant_airframe(spec)
    scenario = load_scenario(args.write) if args.write else None  # checked before any flying
    airspeed = args.airspeed if args.airspeed is not None else (
        scenario.reference.speed_m_s if scenario else airframe.reference_airspeed_m_s)
    altitude = args.altitude if args.altitude is not None else (scenario.start.altitude_m if scenario else 3000.0)
    step = args.airspeed_step if args.airspeed_step is not None else min(10.0, 0.2 * airspeed)
    print(f"identifying {spec} at {airspeed:g} m/s, {altitude:g} m: roll steps of {args.roll_step:g} deg, "
          f"airspeed steps of {step:g} m/s", flush=True)
    try:
        ident = identify_airframe(airframe, airspeed_m_s=airspeed, altitude_m=altitude, roll_step_deg=args.roll_step,
                                  airspeed_step_m_s=step)
    except AirframeError as exc:
        raise ScenarioError(str(exc)) from None
    print(ident.table())
    print(f"  during the steps: altitude within {ident.max_altitude_error_m:.1f} m, "
          f"sideslip below {math.degrees(ident.max_sideslip_rad):.2f} deg")
    out = Path(args.out) if args.out else Path("runs") / f"identify_{airframe.model}"
    plot = write_identification_plot(out, ident)
    print(f"wrote {plot}")
    if args.write:
        write_fitted_time_constants(args.write, ident.roll_fit.tau_s, ident.airspeed_fit.tau_s)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``formation`` and all its subcommands; each sets ``func``, the function that runs it."""
    parser = argparse.ArgumentParser(prog="formation", description="SITL bench for distributed NMPC formation flight")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly a scenario and write its run directory")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--out", help="run directory (default runs/<scenario name>)")
    run.add_argument("--seed", type=int, help="seed of initial positions and delays (default: the scenario's)")
    run.add_argument("--penalty", choices=PENALTY_MODES, help="penalty mode (default: the scenario's)")
    run.add_argument("--solver", choices=SOLVERS, help="NLP solver (default: the scenario's)")
    run.add_argument("--plant", help="kinematic, jsbsim (the default jet) or jsbsim:AIRCRAFT (default: the scenario's)")
    run.add_argument("--transport", choices=("inprocess", "mavlink"), default="inprocess",
                     help="inprocess: one process; mavlink: the bridge and one agent process per vehicle")
    run.add_argument("--speedup", type=float, help="mavlink: free run at X times real time (default: lockstep)")
    run.add_argument("--delay-max", type=int, help="d_max, control steps (default: the scenario's)")
    run.add_argument("--wind", metavar="SPEED@FROM",
                     help="steady wind, m/s from degrees (e.g. 10@270); default: the scenario's [wind]")
    run.add_argument("--tolerate-agent-loss", action="store_true",
                     help="mavlink: an agent that dies is reported and the others fly on (default: the run fails)")
    run.add_argument("--link", choices=("udp", "tcp"), default="udp",
                     help="how the agents reach their vehicles (mavlink; tcp: the vehicles' 5760-style servers)")
    run.add_argument("--loss", type=float, default=0.0, help="probability a neighbour prediction is lost (mavlink)")
    run.add_argument("--duplicate", type=float, default=0.0, help="probability a prediction comes twice (mavlink)")
    run.add_argument("--reorder", type=float, default=0.0,
                     help="probability a prediction is held 1-2 steps longer, overtaken by later ones (mavlink)")
    run.set_defaults(func=cmd_run)

    sweep = sub.add_parser("sweep", help="fly many seeds in parallel (processes or Dask) and summarise")
    sweep.add_argument("scenario")
    sweep.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    sweep.add_argument("--first-seed", type=int, default=1)
    sweep.add_argument("--penalty", choices=PENALTY_MODES, action="append",
                       help="penalty mode; repeat to compare modes (default: the scenario's)")
    sweep.add_argument("--solver", choices=SOLVERS)
    sweep.add_argument("--plant", help="kinematic, jsbsim or jsbsim:<aircraft> (default: the scenario's)")
    sweep.add_argument("--wind", metavar="SPEED@FROM",
                       help="steady wind, m/s from degrees (e.g. 10@270); default: the scenario's [wind]")
    _add_executor_options(sweep)
    sweep.add_argument("--out", help="output directory (default runs/<scenario>_sweep)")
    sweep.set_defaults(func=cmd_sweep)

    weather = sub.add_parser("weather", help="fly a scenario over seeds against wind, turbulence and GPS; a table")
    weather.add_argument("scenario")
    weather.add_argument("--plant", help="kinematic, jsbsim or jsbsim:<aircraft> (default: the scenario's; "
                         "turbulence needs JSBSim)")
    weather.add_argument("--seeds", type=int, default=5, help="seeds per condition (default 5)")
    weather.add_argument("--first-seed", type=int, default=1)
    weather.add_argument("--only", action="append", help="only the conditions whose label contains this (repeatable)")
    _add_executor_options(weather)
    weather.add_argument("--out", help="output directory (default runs/<scenario>_weather)")
    weather.set_defaults(func=cmd_weather)

    scale = sub.add_parser("bench-scale", help="wall time and memory against the number of aircraft (in one "
                                               "process and over MAVLink)")
    scale.add_argument("scenario", help="a scenario with a generated formation ([formation] count), e.g. arrow20")
    scale.add_argument("--counts", type=int, nargs="+", default=[5, 10, 20, 50])
    scale.add_argument("--duration", type=float, default=60.0, help="simulated seconds per run (default 60)")
    scale.add_argument("--no-mavlink", action="store_true", help="in one process only")
    scale.add_argument("--out", default="runs/bench_scale", help="output directory (default runs/bench_scale)")
    scale.set_defaults(func=cmd_bench_scale)

    bench = sub.add_parser("bench", help="measure the NMPC step, whole runs, the plants, the MAVLink command and its "
                                          "profile (and with --scale the cost against N): JSON and Markdown")
    bench.add_argument("scenario")
    bench.add_argument("--solver", choices=SOLVERS, action="append", help="solver(s) to measure (default: all)")
    bench.add_argument("--repeats", type=int, default=3, help="repeats of each timed item; medians (default 3)")
    bench.add_argument("--no-mavlink", action="store_true", help="leave out the MAVLink command and its profile")
    bench.add_argument("--scale", type=int, nargs="+", metavar="N", help="also fly --scale-scenario grown to these "
                                                                       "numbers of aircraft (e.g. 5 10 20 50)")
    bench.add_argument("--scale-scenario", default="arrow20", help="a scenario with [formation] count (default arrow20)")
    bench.add_argument("--scale-duration", type=float, default=60.0, help="simulated seconds per scale run (default 60)")
    bench.add_argument("--out", help="write the figures as JSON here, and as Markdown beside it (.md)")
    bench.set_defaults(func=cmd_bench)

    ident = sub.add_parser("identify-airframe",
                           help="fly roll and airspeed steps on a JSBSim aircraft and fit the NMPC's time constants")
    ident.add_argument("plant", help="jsbsim (the default jet) or jsbsim:AIRCRAFT")
    ident.add_argument("--airspeed", type=float, help="trim airspeed, m/s (default: the scenario's reference speed, "
                                                     "else the aircraft's reference airspeed)")
    ident.add_argument("--altitude", type=float, help="altitude AMSL, m (default: the scenario's, else 3000)")
    ident.add_argument("--roll-step", type=float, default=20.0, help="roll step, deg (default 20)")
    ident.add_argument("--airspeed-step", type=float, help="airspeed step, m/s (default: 10, at most 20%% of the airspeed)")
    ident.add_argument("--write", metavar="SCENARIO", help="write the fitted alpha_roll_s and alpha_v_s into this scenario")
    ident.add_argument("--out", help="directory of the response plot (default runs/identify_<aircraft>)")
    ident.set_defaults(func=cmd_identify_airframe)
    add_mavlink_commands(sub)
    add_log_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``formation`` with ``argv`` (default: the command line); return its exit status.

    0 on success, EXIT_BAD_INPUT (2) for refused input (a message on stderr, no traceback), 130 on
    Ctrl-C, 143 on SIGTERM (both after the same clean-up), 1 for a MAVLink run that failed.
    """
    terminate_on_sigterm()
    die_with_parent()
    return run_command(build_parser().parse_args(argv))


def run_command(args) -> int:
    """Run the parsed command ``args`` (``build_parser().parse_args``); return its exit status, as ``main``."""
    if getattr(args, "seed", None) is not None and args.seed < 0:
        return print_error(f"--seed must be >= 0, got {args.seed}")
    try:
        profile_dir = os.environ.get(PROFILE_DIR_ENV)
        if profile_dir:  # a process of a profiled run (formation bench --profile): profile this command
            name = args.func.__name__.removeprefix("cmd_").replace("_", "-")
            return profiled(lambda: args.func(args), Path(profile_dir), name)
        return args.func(args)
    except ScenarioError as exc:
        return print_error(exc)
    except Terminated:
        print("formation: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("formation: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
