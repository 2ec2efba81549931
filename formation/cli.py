"""The ``formation`` command: each subcommand parses its arguments and calls a plain function."""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from pathlib import Path

from controller.settings import PENALTY_MODES
from controller.solvers import SOLVERS
from formation.scenario import ScenarioError, load_scenario

__all__ = ["main", "summary_table"]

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


def _progress_printer(stream):
    state = {"last": -1}

    def report(done: int, total: int, info: dict) -> None:
        percent = int(100 * done / total)
        if percent // 10 != state["last"] // 10 or done == total:
            state["last"] = percent
            print(f"  t = {info['t_s']:6.1f} s  ({percent:3d}%)  largest distance error {info['max_error_m']:8.1f} m",
                  file=stream, flush=True)

    return report


def cmd_run(args) -> int:
    from formation.run_dir import write_run_dir

    scenario = load_scenario(args.scenario).with_overrides(seed=args.seed, penalty=args.penalty, solver=args.solver,
                                                           plant=args.plant, delay_max_steps=args.delay_max)
    if args.speedup is not None and not (math.isfinite(args.speedup) and args.speedup > 0):
        raise ScenarioError(f"--speedup must be > 0, got {args.speedup}")
    if args.speedup is not None and args.transport != "mavlink":
        raise ScenarioError("--speedup applies to --transport mavlink only")
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    print(f"flying {scenario.name}: {scenario.vehicles} UAVs, {scenario.duration_s:.0f} s, seed {scenario.seed}, "
          f"{scenario.nmpc.penalty} penalty, solver {scenario.nmpc.solver}, plant {scenario.plant_spec}, "
          f"transport {args.transport}", flush=True)
    tlogs = None
    if args.transport == "mavlink":
        from formation.mavlink_run import MavlinkRunOptions, RunFailure, fly_mavlink, new_work_dir

        work = new_work_dir(out.resolve().parent)
        try:
            result = fly_mavlink(scenario, work, MavlinkRunOptions(speedup=args.speedup), stream=sys.stdout)
            tlogs = work / "tlogs"
            write_run_dir(out, scenario, result.record, result.metrics, tlog_dir=tlogs)
        except RunFailure as exc:
            print(f"formation: run failed: {exc}", file=sys.stderr)
            print(f"formation: the processes' logs are kept in {work}", file=sys.stderr)
            return 1
        shutil.rmtree(work, ignore_errors=True)
    else:
        from formation.inprocess import fly_inprocess

        result = fly_inprocess(scenario, progress=_progress_printer(sys.stdout))
        write_run_dir(out, scenario, result.record, result.metrics)
    print(summary_table(result.metrics))
    print(f"wrote {out}/ (metrics.json, trajectory.csv, trajectories.png, controls.png, distance_error.png, "
          f"separation.png{', tlogs/' if tlogs else ''})")
    return 0


def cmd_sweep(args) -> int:
    from formation.sweep import run_sweep

    scenario = load_scenario(args.scenario)  # validate before starting any process
    penalties = args.penalty or [scenario.nmpc.penalty]
    out = Path(args.out) if args.out else Path("runs") / f"{scenario.name}_sweep"
    run_sweep(Path(args.scenario), seeds=range(args.first_seed, args.first_seed + args.seeds), penalties=penalties,
              solver=args.solver, out_dir=out, jobs=args.jobs, stream=sys.stdout)
    return 0


def cmd_bench_bridge(args) -> int:
    from formation.bridge_bench import run_bridge_bench

    scenario = load_scenario(args.scenario)
    scenario = scenario.with_overrides(plant=args.plant or (scenario.plant_spec if scenario.plant_spec != "kinematic"
                                                            else "jsbsim"))
    figures = run_bridge_bench(scenario, Path(args.out_dir), args.base_port, sys.stdout)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    return 0


def cmd_bench_report(args) -> int:
    from formation.report_bench import bench_report

    from formation.tlog_reader import TlogError

    print("formation report on a large tlog:")
    try:
        bench_report(Path(args.tlog), args.megabytes, sys.stdout)
    except (OSError, TlogError) as exc:
        raise ScenarioError(f"bench-report {args.tlog}: {exc}") from None
    return 0


def cmd_bench(args) -> int:
    from formation.bench import run_bench

    scenario = load_scenario(args.scenario)
    run_bench(scenario, solvers=args.solver or list(SOLVERS), stream=sys.stdout, out=Path(args.out) if args.out else None)
    return 0


def cmd_identify_airframe(args) -> int:
    from formation.identify_airframe import identify_airframe, write_time_constants
    from formation.identify_plot import write_identification_plot
    from formation.scenario import normalise_plant_spec
    from sim.airframes import AirframeError, get_airframe

    spec = normalise_plant_spec(args.plant)
    if spec == "kinematic":
        raise ScenarioError("identify-airframe flies a JSBSim aircraft: give jsbsim or jsbsim:AIRCRAFT")
    airframe = get_airframe(spec.partition(":")[2])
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
        try:
            write_time_constants(Path(args.write), ident.roll_fit.tau_s, ident.airspeed_fit.tau_s)
        except (OSError, ValueError) as exc:
            raise ScenarioError(str(exc)) from None
        load_scenario(args.write)  # the file must still load
        print(f"wrote alpha_roll_s = {ident.roll_fit.tau_s:.2f} and alpha_v_s = {ident.airspeed_fit.tau_s:.2f} "
              f"into {args.write}")
    return 0


def _peers(text: str) -> list[tuple[str, int]]:
    peers = []
    for item in text.split(","):
        host, _, port = item.strip().rpartition(":")
        try:
            peers.append((host or "127.0.0.1", int(port)))
        except ValueError:
            raise ScenarioError(f"--neighbours: {item!r} is not HOST:PORT") from None
    return peers


def cmd_agent(args) -> int:
    """One NMPC client (imports controller/ and mission/ only: never sim/ or bridge/)."""
    from controller.agent import AgentConfig, run_agent
    from controller.neighbour_link import LinkFaults, NeighbourLink
    from controller.nmpc import FormationNmpc
    from mission.signing_key import parse_signing_key

    scenario = load_scenario(args.scenario, check_plant_spec=False).with_overrides(
        seed=args.seed, penalty=args.penalty, solver=args.solver, delay_max_steps=args.delay_max)
    if args.speedup is not None and not (math.isfinite(args.speedup) and args.speedup > 0):
        raise ScenarioError(f"--speedup must be > 0, got {args.speedup}")
    v = args.vehicle - 1
    if not 0 <= v < scenario.vehicles:
        raise ScenarioError(f"--vehicle must be 1..{scenario.vehicles} for {scenario.name}, got {args.vehicle}")
    key = scenario.signing_key
    if args.signing_key:
        try:
            key = parse_signing_key(Path(args.signing_key).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ScenarioError(f"--signing-key {args.signing_key}: {exc}") from None
    peers = _peers(args.neighbours) if args.neighbours else [
        ("127.0.0.1", args.exchange_port + j) for j in range(scenario.vehicles) if j != v]
    try:
        faults = LinkFaults(loss=args.loss, duplicate=args.duplicate)
        link = NeighbourLink(v, listen_port=args.exchange_port + v, peers=peers, seed=scenario.seed,
                             max_delay_steps=scenario.delay_max_steps, timeout_s=scenario.nmpc.neighbour_timeout_s,
                             lockstep=args.speedup is None, speedup=args.speedup or 1.0, faults=faults, signing_key=key)
        config = AgentConfig(vehicle_id=v, mavlink_url=args.mavlink, origin=scenario.origin,
                             duration_s=args.duration or scenario.duration_s, arm=args.arm,
                             telemetry_timeout_s=args.telemetry_timeout, log_path=Path(args.log) if args.log else None,
                             signing_key=key)
    except (ValueError, OSError) as exc:
        raise ScenarioError(str(exc)) from None
    nmpc = FormationNmpc(scenario.nmpc, scenario.mission(v))
    try:
        outcome = run_agent(config, nmpc, link)
    except OSError as exc:  # a MAVLink URL that cannot be opened (port in use, no such device)
        raise ScenarioError(f"--mavlink {args.mavlink}: {exc}") from None
    finally:
        link.close()
    return outcome.exit_code


def cmd_report(args) -> int:
    from formation.report import inputs_of, report, scenario_for
    from formation.tlog_reader import TlogError

    try:
        inputs, metrics_path = inputs_of(args.inputs)
        scenario = load_scenario(args.scenario) if args.scenario else scenario_for(metrics_path)
        first = Path(args.inputs[0])
        out = Path(args.out) if args.out else (first / "report" if first.is_dir() else Path("runs") / f"report_{first.stem}")
        if any(out.resolve() == p.resolve() or out.resolve() in p.resolve().parents for p in inputs):
            raise ScenarioError(f"--out {out} holds the tlogs being read: the report would replace them")
        print(f"report of {len(inputs)} tlog(s){f' against {scenario.name}' if scenario else ' (no scenario)'}")
        metrics = report(inputs, scenario, out, stream=sys.stdout)
    except TlogError as exc:
        print(f"formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(summary_table(metrics))
    print(f"wrote {out}/ (metrics.json, trajectory.csv, trajectories.png, controls.png, distance_error.png, separation.png)")
    return 0


def cmd_playback(args) -> int:
    from formation.playback import playback
    from formation.tlog_reader import TlogError

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise ScenarioError(f"--speed must be > 0, got {args.speed}")
    print(f"playing {args.tlog} to {args.out} at x{args.speed:g}{' in a loop' if args.loop else ''}", flush=True)
    try:
        result = playback(Path(args.tlog), args.out, speed=args.speed, loop=args.loop, stream=sys.stdout)
    except TlogError as exc:
        print(f"formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"--out {args.out}: {exc}") from None
    print(f"sent {result.frames} frames in {result.passes} pass(es), {result.wall_s:.1f} s")
    return 0


def cmd_identify(args) -> int:
    from formation.identify_airframe import PAPER_ALPHA_ROLL_S, PAPER_ALPHA_V_S, write_time_constants
    from formation.identify_log import identify_log
    from formation.tlog_reader import TlogError

    if args.write:
        load_scenario(args.write)  # a scenario that cannot be written is refused before the fit
    try:
        ident = identify_log(Path(args.tlog), args.system)
    except (TlogError, ValueError) as exc:
        print(f"formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"  {ident.skipped}")
    print(f"identified system {ident.system_id} of {args.tlog}:")
    for name, fit, paper, unit, scale in (("roll", ident.roll, PAPER_ALPHA_ROLL_S, "deg", math.degrees(1)),
                                          ("airspeed", ident.airspeed, PAPER_ALPHA_V_S, "m/s", 1.0)):
        if fit.tau_s is None:
            print(f"  {name:8s}: no usable segment (command from {fit.command_source})")
            continue
        modes = ", ".join(f"{s.mode} {s.end_s - s.start_s:.0f} s" for s in fit.segments)
        print(f"  {name:8s}: tau = {fit.tau_s:.2f} s (paper {paper:g} s), rmse {fit.rmse * scale:.2f} {unit}, "
              f"R^2 = {fit.r2:.3f}, from {len(fit.segments)} segment(s) [{modes}], {fit.samples} samples at 10 Hz; "
              f"command from {fit.command_source}")
    if args.write:
        if ident.roll.tau_s is None or ident.airspeed.tau_s is None:
            raise ScenarioError("cannot write the scenario: a time constant could not be fitted")
        try:
            write_time_constants(Path(args.write), ident.roll.tau_s, ident.airspeed.tau_s)
        except (OSError, ValueError) as exc:
            raise ScenarioError(str(exc)) from None
        load_scenario(args.write)
        print(f"wrote alpha_roll_s = {ident.roll.tau_s:.2f} and alpha_v_s = {ident.airspeed.tau_s:.2f} into {args.write}")
    return 0


def cmd_resim(args) -> int:
    from formation.resim import resim, write_resim
    from formation.scenario import normalise_plant_spec
    from formation.tlog_reader import TlogError

    spec = normalise_plant_spec(args.plant)

    def make(state, altitude_m):
        if spec == "kinematic":
            from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

            return KinematicAircraft(state, KinematicPlantParams(alpha_v_s=args.alpha_v, alpha_roll_s=args.alpha_roll),
                                     altitude_m)
        from mission.geodetic import GeodeticOrigin
        from sim.airframes import AirframeError, get_airframe
        from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams

        airframe = get_airframe(spec.partition(":")[2])
        try:
            airframe.check_flyable(airspeed_min_m_s=state[3], airspeed_max_m_s=state[3], roll_max_rad=0.0,
                                   altitude_m=altitude_m, what=f"the flight of {args.tlog}")
        except AirframeError as exc:
            raise ScenarioError(str(exc)) from None
        return JsbsimAircraft(state, JsbsimPlantParams(airframe, GeodeticOrigin(0.0, 0.0, 0.0), altitude_m))

    try:
        result = resim(Path(args.tlog), make, spec, args.system)
    except (TlogError, ValueError) as exc:
        if isinstance(exc, ScenarioError):
            raise
        print(f"formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(args.out) if args.out else Path("runs") / f"resim_{Path(args.tlog).stem}"
    plot = write_resim(out, result, f"{Path(args.tlog).name}: logged vs {spec}, open loop")
    e = result.errors()
    print(f"replayed {result.time_s[-1]:.1f} s of commands into {spec}: roll error rms {e['roll_rms_deg']:.2f} deg, "
          f"airspeed error rms {e['airspeed_rms_m_s']:.2f} m/s, position error {e['position_final_m']:.0f} m at the end")
    print(f"wrote {plot} and {out / 'resim.json'}")
    return 0


def cmd_sitl(args) -> int:
    from formation.sitl import SitlOptions, run_sitl
    from mission.signing_key import parse_signing_key

    scenario = load_scenario(args.scenario)
    plant = args.plant or (scenario.plant_spec if scenario.plant_spec != "kinematic" else "jsbsim")
    scenario = scenario.with_overrides(plant=plant, seed=args.seed)
    key = None
    if args.signing_key:
        try:
            key = parse_signing_key(Path(args.signing_key).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise ScenarioError(f"--signing-key {args.signing_key}: {exc}") from None
    elif scenario.signing_key is not None:
        key = scenario.signing_key
    if args.speedup is not None and not (math.isfinite(args.speedup) and args.speedup > 0):
        raise ScenarioError(f"--speedup must be > 0, got {args.speedup}")
    try:
        options = SitlOptions(
            out_dir=Path(args.out) if args.out else Path("runs") / f"sitl_{scenario.name}",
            base_port=args.base_port, lockstep=args.speedup is None, speedup=args.speedup or 1.0,
            deadline_s=args.deadline, start_when_guided=args.wait_guided, guided_timeout_s=args.guided_timeout,
            signing_key=key, truth_path=Path(args.truth) if args.truth else None,
        )
        run_sitl(scenario, options, sys.stdout, until_s=args.duration)
    except (ValueError, OSError) as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(f"sitl: {exc}") from None
    return 0


def build_parser() -> argparse.ArgumentParser:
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
    run.set_defaults(func=cmd_run)

    sweep = sub.add_parser("sweep", help="fly many seeds in parallel processes and summarise")
    sweep.add_argument("scenario")
    sweep.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    sweep.add_argument("--first-seed", type=int, default=1)
    sweep.add_argument("--penalty", choices=PENALTY_MODES, action="append",
                       help="penalty mode; repeat to compare modes (default: the scenario's)")
    sweep.add_argument("--solver", choices=SOLVERS)
    sweep.add_argument("--jobs", type=int, default=None, help="parallel processes (default: CPU count)")
    sweep.add_argument("--out", help="output directory (default runs/<scenario>_sweep)")
    sweep.set_defaults(func=cmd_sweep)

    bench = sub.add_parser("bench", help="measure NMPC step times with obstacles and four neighbours active")
    bench.add_argument("scenario")
    bench.add_argument("--solver", choices=SOLVERS, action="append", help="solver(s) to measure (default: all)")
    bench.add_argument("--out", help="write the figures as JSON here")
    bench.set_defaults(func=cmd_bench)

    rep = sub.add_parser("report", help="rebuild a run directory (metrics, trajectory, plots) from tlogs alone")
    rep.add_argument("inputs", nargs="+", help="TLOG... or a RUN_DIR with tlogs/")
    rep.add_argument("--scenario", help="scenario to measure the formation against (default: the run's own)")
    rep.add_argument("--out", help="output directory (default RUN_DIR/report or runs/report_<tlog>)")
    rep.set_defaults(func=cmd_report)

    pb = sub.add_parser("playback", help="serve a tlog as a live MAVLink stream with its timing")
    pb.add_argument("tlog")
    pb.add_argument("--out", required=True, help="pymavlink output URL, e.g. udpout:127.0.0.1:14550")
    pb.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast)")
    pb.add_argument("--loop", action="store_true", help="start again at the end, until stopped")
    pb.set_defaults(func=cmd_playback)

    idl = sub.add_parser("identify", help="fit the NMPC's first-order roll and airspeed loops to a tlog")
    idl.add_argument("tlog")
    idl.add_argument("--system", type=int, help="system id of the vehicle (default: the first autopilot)")
    idl.add_argument("--write", metavar="SCENARIO", help="write the fitted time constants into this scenario")
    idl.set_defaults(func=cmd_identify)

    rs = sub.add_parser("resim", help="replay a tlog's commands open loop into a plant and compare")
    rs.add_argument("tlog")
    rs.add_argument("--plant", default="kinematic", help="kinematic (default), jsbsim or jsbsim:AIRCRAFT")
    rs.add_argument("--alpha-v", type=float, default=3.2, help="kinematic: airspeed time constant (default 3.2)")
    rs.add_argument("--alpha-roll", type=float, default=0.6, help="kinematic: roll time constant (default 0.6)")
    rs.add_argument("--system", type=int)
    rs.add_argument("--out", help="output directory (default runs/resim_<tlog>)")
    rs.set_defaults(func=cmd_resim)

    agent = sub.add_parser("agent", help="one NMPC client flying one vehicle over MAVLink")
    agent.add_argument("scenario")
    agent.add_argument("--vehicle", type=int, required=True, help="vehicle number, 1..N (its system id)")
    agent.add_argument("--mavlink", required=True, help="pymavlink URL of the vehicle, e.g. udpin:127.0.0.1:14550")
    agent.add_argument("--neighbours", help="HOST:PORT,... where the neighbours listen (default: 127.0.0.1, "
                                            "exchange port + vehicle index)")
    agent.add_argument("--exchange-port", type=int, default=14700,
                       help="vehicle i (0-based) listens for predictions on this + i (default 14700)")
    agent.add_argument("--speedup", type=float, help="free run: delays in wall time scaled by X (default: lockstep, "
                                                     "delays in simulated steps)")
    agent.add_argument("--arm", action="store_true", help="arm the vehicle after switching to GUIDED")
    agent.add_argument("--seed", type=int)
    agent.add_argument("--penalty", choices=PENALTY_MODES)
    agent.add_argument("--solver", choices=SOLVERS)
    agent.add_argument("--delay-max", type=int, help="d_max, control steps (default: the scenario's)")
    agent.add_argument("--loss", type=float, default=0.0, help="test: probability a prediction is lost")
    agent.add_argument("--duplicate", type=float, default=0.0, help="test: probability a prediction comes twice")
    agent.add_argument("--telemetry-timeout", type=float, default=3.0, help="stop commanding after this many "
                                                                            "seconds without telemetry (default 3)")
    agent.add_argument("--duration", type=float, help="mission time to fly, s (default: the scenario's)")
    agent.add_argument("--signing-key", help="file holding the MAVLink 2 signing key")
    agent.add_argument("--log", help="CSV of every step (state, command, desired slot, priority, solve)")
    agent.set_defaults(func=cmd_agent)

    bb = sub.add_parser("bench-bridge", help="measure the MAVLink bridge: lockstep cost per vehicle, incoming rate")
    bb.add_argument("scenario")
    bb.add_argument("--plant", help="default: the scenario's JSBSim aircraft, else the default jet")
    bb.add_argument("--base-port", type=int, default=14650)
    bb.add_argument("--out-dir", default="runs/bench_bridge", help="where the benchmark's tlogs go")
    bb.add_argument("--out", help="write the figures as JSON here")
    bb.set_defaults(func=cmd_bench_bridge)

    br = sub.add_parser("bench-report", help="measure formation report in MB of tlog per minute")
    br.add_argument("tlog", help="a tlog to copy into a large one")
    br.add_argument("--megabytes", type=float, default=100.0)
    br.set_defaults(func=cmd_bench_report)

    sitl = sub.add_parser("sitl", help="serve every aircraft of a scenario as an ArduPlane-like MAVLink vehicle")
    sitl.add_argument("scenario")
    sitl.add_argument("--plant", help="kinematic, jsbsim or jsbsim:AIRCRAFT (default: the scenario's JSBSim "
                                      "aircraft, else the default jet)")
    clock = sitl.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true", help="advance only when every GUIDED vehicle has "
                                                               "answered the current step (the default; "
                                                               "the flag only states it)")
    clock.add_argument("--speedup", type=float, help="free run at X times real time (1 = real time)")
    sitl.add_argument("--base-port", type=int, default=14550, help="vehicle i sends to 127.0.0.1:BASE+10i (default 14550)")
    sitl.add_argument("--out", help="directory of the per-vehicle tlogs (default runs/sitl_<scenario>)")
    sitl.add_argument("--signing-key", help="file holding a MAVLink 2 signing key (64 hex digits or a passphrase)")
    sitl.add_argument("--guided-timeout", type=float, default=3.0, help="GUID_TIMEOUT, s (default 3)")
    sitl.add_argument("--deadline", type=float, default=2.0, help="lockstep: wall seconds to answer a step (default 2)")
    sitl.add_argument("--wait-guided", type=int, default=1, help="hold t = 0 until this many vehicles are in GUIDED")
    sitl.add_argument("--seed", type=int, help="seed of the initial positions (default: the scenario's)")
    sitl.add_argument("--duration", type=float, help="stop at this simulated time, s (default: run until stopped)")
    sitl.add_argument("--truth", help="write what was flown (separations, incursions, deadlines) here as JSON at the end")
    sitl.set_defaults(func=cmd_sitl)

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
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "seed", None) is not None and args.seed < 0:
        print(f"formation: error: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"formation: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("formation: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
