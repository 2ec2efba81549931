"""The log commands of ``formation``: report, playback, identify, resim, bench-report."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from formation.cli.output import print_error, require_positive, summary_table, write_fitted_time_constants
from formation.scenario import ScenarioError, load_scenario

__all__ = ["add_log_commands"]


def cmd_report(args) -> int:
    """``formation report``: rebuild a run directory from logs of any format, against a scenario if one is known."""
    from formation.logs.log_summary import LogError
    from formation.logs.report import inputs_of, report, scenario_for

    try:
        inputs, metrics_path = inputs_of(args.inputs)
        scenario = load_scenario(args.scenario) if args.scenario else scenario_for(metrics_path)
        first = Path(args.inputs[0])
        out = Path(args.out) if args.out else (first / "report" if first.is_dir() else Path("runs") / f"report_{first.stem}")
        if any(out.resolve() == p.resolve() or out.resolve() in p.resolve().parents for p in inputs):
            what = "tlogs" if all(p.suffix == ".tlog" for p in inputs) else "logs"
            raise ScenarioError(f"--out {out} holds the {what} being read: the report would replace them")
        print(f"report of {len(inputs)} log(s){f' against {scenario.name}' if scenario else ' (no scenario)'}")
        metrics = report(inputs, scenario, out, stream=sys.stdout)
    except LogError as exc:
        return print_error(exc)
    print(summary_table(metrics))
    print(f"wrote {out}/ (metrics.json, trajectory.csv, trajectories.png, controls.png, distance_error.png, separation.png)")
    return 0


def cmd_playback(args) -> int:
    """``formation playback``: serve a tlog as a live MAVLink stream."""
    from formation.logs.playback import playback
    from mavlink.tlog import TlogError

    require_positive("--speed", args.speed)
    print(f"playing {args.tlog} to {args.out} at x{args.speed:g}{' in a loop' if args.loop else ''}", flush=True)
    try:
        result = playback(Path(args.tlog), args.out, speed=args.speed, loop=args.loop, stream=sys.stdout)
    except TlogError as exc:
        return print_error(exc)
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"--out {args.out}: {exc}") from None
    print(f"sent {result.frames} frames in {result.passes} pass(es), {result.wall_s:.1f} s")
    return 0


def cmd_identify(args) -> int:
    """``formation identify``: fit the NMPC's roll and airspeed time constants to a log, and write them if asked."""
    from formation.identify.airframe import PAPER_ALPHA_ROLL_S, PAPER_ALPHA_V_S
    from formation.identify.log import identify_log

    if args.write:
        load_scenario(args.write)  # a scenario that cannot be written is refused before the fit
    try:
        ident = identify_log(Path(args.log), args.system)
    except ValueError as exc:  # LogError among them
        return print_error(exc)
    print(f"  {ident.skipped}")
    if ident.refused is not None:
        print(f"identify: refused: {args.log}: {ident.refused}; no airborne stretch to fit, nothing identified")
        if args.write:
            raise ScenarioError(f"cannot write {args.write}: nothing was identified")
        return 1
    print(f"identified system {ident.system_id} of {args.log}:")
    for name, fit, paper, unit, scale in (("roll", ident.roll, PAPER_ALPHA_ROLL_S, "deg", math.degrees(1)),
                                          ("airspeed", ident.airspeed, PAPER_ALPHA_V_S, "m/s", 1.0)):
        if fit.tau_s is None:
            print(f"  {name:8s}: no usable segment: no airborne stretch of at least 5 s in an automatic mode "
                  f"(command from {fit.command_source})")
            continue
        modes = ", ".join(f"{s.mode} {s.end_s - s.start_s:.0f} s" for s in fit.segments)
        print(f"  {name:8s}: tau = {fit.tau_s:.2f} s (paper {paper:g} s), rmse {fit.rmse * scale:.2f} {unit}, "
              f"R^2 = {fit.r2:.3f}, from {len(fit.segments)} segment(s) [{modes}], {fit.samples} samples at 10 Hz; "
              f"command from {fit.command_source}")
        if fit.refused:
            print(f"  {name:8s}: refused: {fit.refused}")
    usable = all(f.tau_s is not None and not f.refused for f in (ident.roll, ident.airspeed))
    if args.write:
        if not usable:
            raise ScenarioError(f"cannot write {args.write}: a time constant could not be fitted or was refused")
        write_fitted_time_constants(args.write, ident.roll.tau_s, ident.airspeed.tau_s)
    return 0 if usable else 1


def cmd_resim(args) -> int:
    """``formation resim``: replay a log's commands open loop into a plant, and compare with the log."""
    from formation.logs.resim import resim, write_resim
    from formation.scenario import KINEMATIC, normalise_plant_spec

    spec = normalise_plant_spec(args.plant)

    def make(state, altitude_m):
        """The chosen plant, starting at ``state`` and ``altitude_m`` (m AMSL)."""
        if spec == KINEMATIC:
            from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

            return KinematicAircraft(state, KinematicPlantParams(alpha_v_s=args.alpha_v, alpha_roll_s=args.alpha_roll),
                                     altitude_m)
        from formation.scenario import plant_airframe
        from mission.geodetic import GeodeticOrigin
        from sim.airframes import AirframeError
        from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams

        airframe = plant_airframe(spec)
        try:
            airframe.check_flyable(airspeed_min_m_s=state[3], airspeed_max_m_s=state[3], roll_max_rad=0.0,
                                   altitude_m=altitude_m, what=f"the flight of {args.log}")
        except AirframeError as exc:
            raise ScenarioError(str(exc)) from None
        return JsbsimAircraft(state, JsbsimPlantParams(airframe, GeodeticOrigin(0.0, 0.0, 0.0), altitude_m))

    try:
        result = resim(Path(args.log), make, spec, args.system)
    except ValueError as exc:  # LogError among them
        if isinstance(exc, ScenarioError):
            raise
        return print_error(exc)
    out = Path(args.out) if args.out else Path("runs") / f"resim_{Path(args.log).stem}"
    plot = write_resim(out, result, f"{Path(args.log).name}: logged vs {spec}, open loop")
    e = result.errors()
    print(f"replayed {result.time_s[-1]:.1f} s of commands into {spec}: roll error rms {e['roll_rms_deg']:.2f} deg, "
          f"airspeed error rms {e['airspeed_rms_m_s']:.2f} m/s, position error {e['position_final_m']:.0f} m at the end")
    print(f"wrote {plot} and {out / 'resim.json'}")
    return 0


def cmd_bench_report(args) -> int:
    """``formation bench-report``: measure ``formation report`` on a large log (copies of a smaller one)."""
    from formation.bench.report_bench import bench_report
    from formation.logs.log_summary import LogError

    print("formation report on a large log:")
    try:
        bench_report(Path(args.log), args.megabytes, sys.stdout)
    except (OSError, LogError) as exc:
        raise ScenarioError(f"bench-report {args.log}: {exc}") from None
    return 0


def add_log_commands(sub) -> None:
    """Add report, playback, identify, resim and bench-report to the subcommands ``sub`` of ``formation``."""
    rep = sub.add_parser("report", help="rebuild a run directory (metrics, trajectory, plots) from flight logs alone")
    rep.add_argument("inputs", nargs="+", help="LOG... (.tlog, DataFlash .bin, ULog .ulg) or a RUN_DIR with tlogs/")
    rep.add_argument("--scenario", help="scenario to measure the formation against (default: the run's own)")
    rep.add_argument("--out", help="output directory (default RUN_DIR/report or runs/report_<log>)")
    rep.set_defaults(func=cmd_report)

    pb = sub.add_parser("playback", help="serve a tlog as a live MAVLink stream with its timing")
    pb.add_argument("tlog")
    pb.add_argument("--out", required=True, help="pymavlink output URL, e.g. udpout:127.0.0.1:14550")
    pb.add_argument("--speed", type=float, default=1.0, help="time scale (2 = twice as fast)")
    pb.add_argument("--loop", action="store_true", help="start again at the end, until stopped")
    pb.set_defaults(func=cmd_playback)

    idl = sub.add_parser("identify", help="fit the NMPC's first-order roll and airspeed loops to a flight log")
    idl.add_argument("log", help="a .tlog, DataFlash .bin or ULog .ulg")
    idl.add_argument("--system", type=int, help="system id of the vehicle (default: the first autopilot)")
    idl.add_argument("--write", metavar="SCENARIO", help="write the fitted time constants into this scenario")
    idl.set_defaults(func=cmd_identify)

    rs = sub.add_parser("resim", help="replay a flight log's commands open loop into a plant and compare")
    rs.add_argument("log", help="a .tlog, DataFlash .bin or ULog .ulg")
    rs.add_argument("--plant", default="kinematic", help="kinematic (default), jsbsim or jsbsim:AIRCRAFT")
    rs.add_argument("--alpha-v", type=float, default=3.2, help="kinematic: airspeed time constant (default 3.2)")
    rs.add_argument("--alpha-roll", type=float, default=0.6, help="kinematic: roll time constant (default 0.6)")
    rs.add_argument("--system", type=int)
    rs.add_argument("--out", help="output directory (default runs/resim_<log>)")
    rs.set_defaults(func=cmd_resim)

    br = sub.add_parser("bench-report", help="measure formation report in MB of log per minute")
    br.add_argument("log", help="a log (.tlog, .bin, .ulg); one smaller than --megabytes is copied into a large one")
    br.add_argument("--megabytes", type=float, default=100.0)
    br.set_defaults(func=cmd_bench_report)
