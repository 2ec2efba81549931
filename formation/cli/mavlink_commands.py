"""The MAVLink commands of ``formation``: sitl, agent, bench-bridge, fuzz."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from controller.settings import PENALTY_MODES
from controller.solvers import SOLVERS
from formation.cli.output import parse_wind, require_positive
from formation.scenario import ScenarioError, jsbsim_plant_of, load_scenario

__all__ = ["add_mavlink_commands"]


def _peers(text: str) -> list[tuple[str, int]]:
    """The (host, port) of ``--neighbours HOST:PORT,...`` (host defaults to 127.0.0.1); ScenarioError if malformed."""
    peers = []
    for item in text.split(","):
        host, _, port = item.strip().rpartition(":")
        try:
            peers.append((host or "127.0.0.1", int(port)))
        except ValueError:
            raise ScenarioError(f"--neighbours: {item!r} is not HOST:PORT") from None
    return peers


def _signing_key(key_file: str | None, scenario) -> bytes | None:
    """The signing key of ``--signing-key FILE`` if given, else the scenario's (None: no signing)."""
    from mavlink.signing_key import parse_signing_key

    if not key_file:
        return scenario.signing_key
    try:
        key = parse_signing_key(Path(key_file).read_text(encoding="utf-8"))
        if Path(key_file).stat().st_mode & 0o044:
            print(f"formation: warning: --signing-key {key_file} is readable by other users (chmod 600 it)",
                  file=sys.stderr)
        return key
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError(f"--signing-key {key_file}: {exc}") from None


def _jsbsim_plant(plant: str | None, scenario) -> str:
    """``--plant`` if given, else the scenario's plant if it is a JSBSim one, else the default JSBSim jet."""
    return plant or jsbsim_plant_of(scenario)


def _agent_scenario(args):
    """The scenario ``formation agent`` flies: the file with the seed, penalty, solver and delay of its command line."""
    return load_scenario(args.scenario, check_plant_spec=False).with_overrides(
        seed=args.seed, penalty=args.penalty, solver=args.solver, delay_max_steps=args.delay_max)


def agent_problems(args):
    """A ``controller.ProblemCache`` holding the problem of the agent ``args`` (``formation agent``'s), built: what
    ``formation agent-launcher`` builds once and hands to every agent it forks (as ``args.problem_cache``)."""
    from controller import FormationNmpc, ProblemCache
    from native.c_compiler import CachedCCompiler

    scenario = _agent_scenario(args)
    problems = ProblemCache(CachedCCompiler())
    v = min(max(args.vehicle - 1, 0), scenario.vehicles - 1)
    FormationNmpc(scenario.nmpc, scenario.mission(v), problems, time.perf_counter)
    return problems


def cmd_agent(args) -> int:
    """``formation agent``: one NMPC client flying one vehicle over MAVLink; returns the agent's exit status.

    Imports controller/, agent/, mission/ and mavlink/ only: never sim/ or bridge/. An agent of a run (its parent
    named in ``PARENT_PID_ENV``) yields the CPU to the run's bridge (``formation.run.priority``).
    """
    import os

    from formation.run.lifetime import PARENT_PID_ENV
    from formation.run.priority import yield_cpu

    if os.environ.get(PARENT_PID_ENV):
        yield_cpu()
    from agent.client import AgentConfig, run_agent
    from agent.neighbour_link import LinkFaults, NeighbourLink
    from agent.reach import heartbeat_steps
    from controller import FormationNmpc, ProblemCache
    from native.c_compiler import CachedCCompiler

    scenario = _agent_scenario(args)
    require_positive("--speedup", args.speedup)
    v = args.vehicle - 1
    if not 0 <= v < scenario.vehicles:
        raise ScenarioError(f"--vehicle must be 1..{scenario.vehicles} for {scenario.name}, got {args.vehicle}")
    key = _signing_key(args.signing_key, scenario)
    others = [j for j in range(scenario.vehicles) if j != v]
    peers = _peers(args.neighbours) if args.neighbours else [("127.0.0.1", args.exchange_port + j) for j in others]
    peer_ids = None if args.neighbours else others  # given addresses: ids unknown, so every step to each
    try:
        faults = LinkFaults(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder)
        link = NeighbourLink(v, listen_port=args.exchange_port + v, peers=peers, seed=scenario.seed, host=args.exchange_host,
                             max_delay_steps=scenario.delay_max_steps, timeout_s=scenario.nmpc.neighbour_timeout_s,
                             lockstep=args.speedup is None, speedup=args.speedup or 1.0, faults=faults, signing_key=key,
                             points=scenario.nmpc.horizon_steps + 1, vehicles=scenario.vehicles, peer_ids=peer_ids,
                             heartbeat_steps=heartbeat_steps(scenario.nmpc.neighbour_timeout_s, scenario.delay_max_steps,
                                                             scenario.nmpc.sample_time_s))
        config = AgentConfig(vehicle_id=v, mavlink_url=args.mavlink, origin=scenario.origin,
                             duration_s=args.duration or scenario.duration_s, arm=args.arm,
                             telemetry_timeout_s=args.telemetry_timeout, heartbeat_timeout_s=args.heartbeat_timeout,
                             log_path=Path(args.log) if args.log else None,
                             signing_key=key)
    except (ValueError, OSError) as exc:
        raise ScenarioError(str(exc)) from None
    problems = getattr(args, "problem_cache", None)  # given by formation agent-launcher, built already
    if problems is None:
        problems = ProblemCache(CachedCCompiler())
    nmpc = FormationNmpc(scenario.nmpc, scenario.mission(v), problems, time.perf_counter)
    try:
        outcome = run_agent(config, nmpc, link)
    except OSError as exc:  # a MAVLink URL that cannot be opened (port in use, no such device)
        raise ScenarioError(f"--mavlink {args.mavlink}: {exc}") from None
    finally:
        link.close()
        st = link.stats
        print(f"UAV{v + 1}: neighbour link: sent {st.sent} (held back {st.held_back}: out of reach), received "
              f"{st.received}, released {st.released}; "
              f"lost {st.lost}, duplicated {st.duplicated}, reordered {st.reordered} (injected); refused "
              f"{st.refused} (signature), {st.implausible} (implausible), {st.bad} (bad data)", flush=True)
    return outcome.exit_code


def cmd_agent_launcher(args) -> int:
    """``formation agent-launcher`` (``formation.cli.agent_launcher``, imported when used)."""
    from formation.cli.agent_launcher import cmd_agent_launcher as launch

    return launch(args)


def cmd_fuzz(args) -> int:
    """``formation fuzz``: hostile input against a bridge and the tlog reader; exit 1 if anything broke."""
    from formation.bench.fuzz import run_fuzz
    from formation.run.over_mavlink import free_udp_base

    require_positive("--count", args.count)
    scenario = load_scenario(args.scenario).with_overrides(plant=args.plant)
    base = args.base_port or free_udp_base(scenario.vehicles, 10)
    figures = run_fuzz(scenario, count=args.count, seed=args.seed, base_port=base, stream=sys.stdout)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    b, r = figures["bridge"], figures["tlog_reader"]
    broken = b["crashes"] + b["stalls"] + b["out_of_limits"] + abs(b["unaccounted"]) + r["crashes"]
    return 1 if broken else 0


def cmd_sitl(args) -> int:
    """``formation sitl``: serve every aircraft of a scenario as a MAVLink vehicle, until stopped or ``--duration``."""
    from formation.run.sitl import SitlOptions, run_sitl

    scenario = load_scenario(args.scenario)
    scenario = scenario.with_overrides(plant=_jsbsim_plant(args.plant, scenario), seed=args.seed,
                                       wind=parse_wind(args.wind))
    key = _signing_key(args.signing_key, scenario)
    require_positive("--speedup", args.speedup)
    try:
        options = SitlOptions(
            out_dir=Path(args.out) if args.out else Path("runs") / f"sitl_{scenario.name}",
            base_port=args.base_port, lockstep=args.speedup is None, speedup=args.speedup or 1.0,
            deadline_s=args.deadline, guided_timeout_s=args.guided_timeout,
            start_when_guided=args.wait_guided if args.wait_guided is not None else (1 if args.speedup is None else 0),
            signing_key=key, truth_path=Path(args.truth) if args.truth else None,
            tcp_base_port=args.tcp_base_port or None, out_host=args.out_host, bind_host=args.bind_host,
        )
        run_sitl(scenario, options, sys.stdout, until_s=args.duration)
    except (ValueError, OSError) as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(f"sitl: {exc}") from None
    return 0


def cmd_bench_bridge(args) -> int:
    """``formation bench-bridge``: measure the MAVLink bridge's lockstep cost and incoming rate."""
    from formation.bench.bridge_bench import run_bridge_bench

    scenario = load_scenario(args.scenario)
    scenario = scenario.with_overrides(plant=_jsbsim_plant(args.plant, scenario))
    figures = run_bridge_bench(scenario, Path(args.out_dir), args.base_port, sys.stdout)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    return 0


def add_mavlink_commands(sub) -> None:
    """Add agent, agent-launcher, bench-bridge and sitl to the subcommands ``sub`` of ``formation``."""
    agent = sub.add_parser("agent", help="one NMPC client flying one vehicle over MAVLink")
    agent.add_argument("scenario")
    agent.add_argument("--vehicle", type=int, required=True, help="vehicle number, 1..N (its system id)")
    agent.add_argument("--mavlink", required=True, help="pymavlink URL of the vehicle, e.g. udpin:127.0.0.1:14550")
    agent.add_argument("--neighbours", help="HOST:PORT,... where the neighbours listen (default: 127.0.0.1, "
                                            "exchange port + vehicle index)")
    agent.add_argument("--exchange-port", type=int, default=14700,
                       help="vehicle i (0-based) listens for predictions on this + i (default 14700)")
    agent.add_argument("--exchange-host", default="127.0.0.1",
                       help="address the agent listens for predictions on (0.0.0.0: all; default 127.0.0.1)")
    agent.add_argument("--speedup", type=float, help="free run: delays in wall time scaled by X (default: lockstep, "
                                                     "delays in simulated steps)")
    agent.add_argument("--arm", action="store_true", help="arm the vehicle after switching to GUIDED")
    agent.add_argument("--seed", type=int)
    agent.add_argument("--penalty", choices=PENALTY_MODES)
    agent.add_argument("--solver", choices=SOLVERS)
    agent.add_argument("--delay-max", type=int, help="d_max, control steps (default: the scenario's)")
    agent.add_argument("--loss", type=float, default=0.0, help="test: probability a prediction is lost")
    agent.add_argument("--duplicate", type=float, default=0.0, help="test: probability a prediction comes twice")
    agent.add_argument("--reorder", type=float, default=0.0,
                       help="test: probability a prediction is held 1-2 steps longer (later ones overtake it)")
    agent.add_argument("--telemetry-timeout", type=float, default=3.0, help="stop commanding after this many "
                                                                            "seconds without telemetry (default 3)")
    agent.add_argument("--heartbeat-timeout", type=float, default=30.0, help="give up after this many seconds "
                                                                             "without the vehicle's first heartbeat "
                                                                             "(default 30)")
    agent.add_argument("--duration", type=float, help="mission time to fly, s (default: the scenario's)")
    agent.add_argument("--signing-key", help="file holding the MAVLink 2 signing key")
    agent.add_argument("--log", help="CSV of every step (state, command, desired slot, priority, solve)")
    agent.set_defaults(func=cmd_agent)

    launcher = sub.add_parser("agent-launcher", help="fork a run's agents from one process that imported and built "
                                                     "once (what formation run starts; the protocol is in "
                                                     "formation/cli/agent_launcher.py)")
    launcher.add_argument("--slots", default="", help="FD,FD,...: one inherited pipe per agent for its output")
    launcher.add_argument("--warm", default="", help="JSON list: an agent command line whose controller is built "
                                                     "at once, before any agent is asked for")
    launcher.set_defaults(func=cmd_agent_launcher)

    bb = sub.add_parser("bench-bridge", help="measure the MAVLink bridge: lockstep cost per vehicle, incoming rate")
    bb.add_argument("scenario")
    bb.add_argument("--plant", help="default: the scenario's JSBSim aircraft, else the default jet")
    bb.add_argument("--base-port", type=int, default=14650)
    bb.add_argument("--out-dir", default="runs/bench_bridge", help="where the benchmark's tlogs go")
    bb.add_argument("--out", help="write the figures as JSON here")
    bb.set_defaults(func=cmd_bench_bridge)

    fz = sub.add_parser("fuzz", help="hostile input against a running bridge and the tlog reader; counts what broke")
    fz.add_argument("scenario")
    fz.add_argument("--count", type=int, default=100_000, help="inputs to the bridge (default 100000; the reader "
                                                                "gets a twentieth as many damaged logs)")
    fz.add_argument("--seed", type=int, default=1)
    fz.add_argument("--plant", default="kinematic", help="the bridge's plant (default kinematic)")
    fz.add_argument("--base-port", type=int, default=None, help="vehicle ports (default: free ones)")
    fz.add_argument("--out", help="write the figures as JSON here")
    fz.set_defaults(func=cmd_fuzz)

    sitl = sub.add_parser("sitl", help="serve every aircraft of a scenario as an ArduPlane-like MAVLink vehicle")
    sitl.add_argument("scenario")
    sitl.add_argument("--plant", help="kinematic, jsbsim or jsbsim:AIRCRAFT (default: the scenario's JSBSim "
                                      "aircraft, else the default jet)")
    clock = sitl.add_mutually_exclusive_group()
    clock.add_argument("--lockstep", action="store_true", help="advance only when every GUIDED vehicle has "
                                                               "answered the current step (the default; "
                                                               "the flag only states it)")
    clock.add_argument("--speedup", type=float, help="free run at X times real time (1 = real time)")
    sitl.add_argument("--wind", metavar="SPEED@FROM",
                      help="steady wind, m/s from degrees (e.g. 10@270); default: the scenario's [wind]")
    sitl.add_argument("--out-host", default="127.0.0.1",
                      help="where the vehicles send their UDP output, the agents' host (default 127.0.0.1)")
    sitl.add_argument("--bind-host", default="127.0.0.1",
                      help="address the vehicles' UDP sockets and TCP servers bind to (0.0.0.0: all; default 127.0.0.1)")
    sitl.add_argument("--base-port", type=int, default=14550, help="vehicle i sends to OUT_HOST:BASE+10i (default 14550)")
    sitl.add_argument("--tcp-base-port", type=int, default=5760,
                      help="vehicle i also serves TCP on BIND_HOST:BASE+10i, as SITL's SERIAL0 (default 5760; 0: no TCP)")
    sitl.add_argument("--out", help="directory of the per-vehicle tlogs (default runs/sitl_<scenario>)")
    sitl.add_argument("--signing-key", help="file holding a MAVLink 2 signing key (64 hex digits or a passphrase)")
    sitl.add_argument("--guided-timeout", type=float, default=3.0, help="GUID_TIMEOUT, s (default 3)")
    sitl.add_argument("--deadline", type=float, default=2.0, help="lockstep: wall seconds to answer a step (default 2)")
    sitl.add_argument("--wait-guided", type=int, default=None,
                      help="hold t = 0 until this many vehicles are in GUIDED (default: 1 in lockstep, where the "
                           "clock waits for commands anyway; 0 in free run, which streams from the start)")
    sitl.add_argument("--seed", type=int, help="seed of the initial positions (default: the scenario's)")
    sitl.add_argument("--duration", type=float, help="stop at this simulated time, s (default: run until stopped)")
    sitl.add_argument("--truth", help="write what was flown (separations, incursions, deadlines) here as JSON at the end")
    sitl.set_defaults(func=cmd_sitl)
