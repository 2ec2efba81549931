"""``formation run --transport mavlink``: the bridge and one agent process per vehicle, as one run.

The run starts ``formation sitl`` (lockstep, or ``--speedup X``) and ``formation agent`` for every
vehicle, each a process of its own talking MAVLink to its endpoint and UDP to its neighbours.
It waits for all of them, and stops every process it started on success, on failure and on
Ctrl-C. When any part dies, it exits non-zero naming which part and why.

The metrics come from what was flown: the record read back from the vehicles' tlogs and the
agents' step logs (``formation.run.flown_record``), the separations and incursions from the
bridge's truth monitor, at the plant's fine steps.
"""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from formation.results.metrics import compute_metrics, weather_of
from formation.results.truth import TruthSummary
from formation.run.agent_launcher import AgentLauncher, in_own_session
from formation.run.flown_record import records_from_tlogs
from formation.run.lifetime import PARENT_PID_ENV
from formation.run.result import RunFailure, RunResult
from formation.scenario import Scenario

__all__ = ["RunFailure", "MavlinkRunOptions", "fly_mavlink", "free_udp_base"]

_HEARTBEAT_AFTER_READY_S = 30.0
"""How long an agent waits for its vehicle's first heartbeat beyond the bridge's start-up budget (the agent's own
default wait, 30 s: the agents start with the bridge, and must not give up while it may still be starting)."""


@dataclass(frozen=True)
class MavlinkRunOptions:
    """How ``fly_mavlink`` runs the bridge and the agents."""

    speedup: float | None = None
    """Free run at this many times real time; None: lockstep."""
    deadline_s: float = 2.0
    """Lockstep: wall seconds the bridge waits for every vehicle to answer a step."""
    startup_timeout_s: float = 120.0
    """Wall seconds the bridge may take to say ``ready``; also a margin on the whole run's time limit."""
    loss: float = 0.0
    """Probability that a neighbour prediction is lost (every agent's exchange, seeded)."""
    duplicate: float = 0.0
    """Probability that a neighbour prediction comes twice."""
    reorder: float = 0.0
    """Probability that a neighbour prediction is held 1-2 steps longer."""
    link: str = "udp"
    """How the agents reach their vehicles: ``udp`` (udpin on 14550-style ports) or ``tcp`` (5760-style)."""
    station_tcp: bool = False
    """Serve the vehicles' TCP servers (5760-style) while the agents fly over UDP, for ground stations to attach;
    the ports are printed with the start-up line ("station tcp ports A..B")."""
    fork_agents: bool = True
    """Fork the agents from one process that imported and built the controller once (``formation agent-launcher``;
    where the platform forks), instead of starting each as a fresh ``formation agent`` interpreter."""
    tolerate_agent_loss: bool = False
    """An agent that dies does not end the run: it is reported (``RunResult.lost_agents``) and the others fly on;
    its vehicle loiters after GUID_TIMEOUT, as ArduPlane does, and the world stops waiting for it."""

    def __post_init__(self) -> None:
        if self.link not in ("udp", "tcp"):
            raise ValueError(f"link must be udp or tcp, got {self.link!r}")


def free_udp_base(count: int, spacing: int) -> int:
    """A base port such that base + spacing * i, i < count, are all free on loopback now.

    Drawn below Linux's ephemeral range (32768 and up), so that no socket bound to port 0
    (the bridge's own senders) can take one of them between this check and its use.
    """
    rng = random.Random()
    for _ in range(200):
        base = rng.randrange(20000, 32000 - spacing * count)
        held = []
        try:
            for i in range(count):
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                held.append(s)
                s.bind(("127.0.0.1", base + spacing * i))
            return base
        except OSError:
            continue
        finally:
            for s in held:
                s.close()
    raise RunFailure("no free UDP ports on 127.0.0.1")


class _Process:
    """A child process of the run, in a process group of its own; its output goes to ``log_path`` and is kept in
    ``lines``.

    The bridge gets a session of its own, and so do the agents in lockstep; in free run they do
    not (``in_own_session``, the launcher's rule too): Linux's ``sched_autogroup`` shares the CPU
    fairly between sessions, and there the world must keep the clock however many agents compete
    with it (``formation.cli.agent_launcher``'s doc has the numbers).

    ``ready`` is set when the process prints a line ``ready``. ``started_s``, ``ready_s`` and
    ``flying_s`` (an agent's "in GUIDED: flying") are monotonic times, for the start-up report.
    """

    def __init__(self, name: str, argv: list[str], log_path: Path, launcher: AgentLauncher | None = None) -> None:
        """``launcher``: fork the process from it (``formation agent-launcher``) rather than start it afresh. Either
        way ``in_own_session`` decides its session."""
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, "w", encoding="utf-8")
        own_session = in_own_session(argv)
        self.proc = launcher.launch(argv) if launcher is not None else subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1", PARENT_PID_ENV: str(os.getpid())},
            start_new_session=own_session, process_group=None if own_session else 0)
        self.started_s = time.monotonic()
        self.ready_s: float | None = None
        self.flying_s: float | None = None
        self.lines: list[str] = []
        self.ready = threading.Event()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        """Copy the output to the log line by line, until the process closes it."""
        for line in self.proc.stdout:
            self._log.write(line)
            self._log.flush()
            self.lines.append(line.rstrip("\n"))
            if line.strip() == "ready":
                self.ready_s = time.monotonic()
                self.ready.set()
            elif self.flying_s is None and "in GUIDED: flying" in line:
                self.flying_s = time.monotonic()

    def last_words(self) -> str:
        """The last non-empty line the process printed (solver banners aside), to say why it stopped."""
        useful = [line for line in self.lines if line.strip()]
        return useful[-1] if useful else "(no output)"

    def stop(self) -> None:
        """SIGTERM to the process group, SIGKILL after 5 s if it still runs; then close the log."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=5)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.proc.wait()
        self._reader.join(timeout=5)
        self._log.close()


def _formation() -> str:
    """The ``formation`` command of this interpreter's environment."""
    return str(Path(sys.executable).parent / "formation")


def fly_mavlink(scenario: Scenario, work_dir: Path, options: MavlinkRunOptions = MavlinkRunOptions(),
                stream: TextIO | None = None):
    """Fly ``scenario`` with the bridge and N agent processes; tlogs and logs go to ``work_dir``.

    Returns the RunResult (record, metrics, truth, ``work_dir``). Raises RunFailure when a
    process fails to start, exits non-zero or the run exceeds its time limit; every process
    started is stopped in all cases. Progress lines go to ``stream`` if given.
    """
    wall_start = time.perf_counter()
    _check_the_file_says_it(scenario)
    work_dir.mkdir(parents=True, exist_ok=True)
    n = scenario.vehicles
    base = free_udp_base(n, 10)
    exchange = free_udp_base(n, 1)
    while any(base <= exchange + i <= base + 10 * (n - 1) for i in range(n)):  # the two ranges apart
        exchange = free_udp_base(n, 1)
    tcp_base = None
    if options.link == "tcp" or options.station_tcp:
        tcp_base = free_udp_base(n, 10)
        while any(abs(tcp_base - p) < 10 * n for p in (base, exchange)):
            tcp_base = free_udp_base(n, 10)
    common = [str(scenario.path)]
    clock = ["--speedup", f"{options.speedup:g}"] if options.speedup else []
    sitl_argv = [_formation(), "sitl", *common, "--plant", scenario.plant_spec, "--seed", str(scenario.seed),
                 "--base-port", str(base), "--out", str(work_dir / "tlogs"), "--wait-guided", str(n),
                 "--duration", f"{scenario.duration_s:g}", "--deadline", f"{options.deadline_s:g}",
                 "--truth", str(work_dir / "truth.json"), *clock, "--tcp-base-port", str(tcp_base or 0),
                 "--wind", f"{scenario.wind.speed_m_s!r}@{scenario.wind.from_deg!r}"]
    agent_argvs = [[_formation(), "agent", *common, "--vehicle", str(v + 1),
                    "--mavlink", (f"tcp:127.0.0.1:{tcp_base + 10 * v}" if options.link == "tcp"
                                  else f"udpin:127.0.0.1:{base + 10 * v}"),
                    "--exchange-port", str(exchange),
                    "--seed", str(scenario.seed), "--penalty", scenario.nmpc.penalty, "--solver", scenario.nmpc.solver,
                    "--delay-max", str(scenario.delay_max_steps), "--log", str(work_dir / f"agent{v + 1}.csv"), *clock,
                    "--loss", f"{options.loss:g}", "--duplicate", f"{options.duplicate:g}", "--reorder", f"{options.reorder:g}",
                    # started with the bridge, an agent waits for its heartbeat as long as the run waits for the bridge
                    "--heartbeat-timeout", f"{options.startup_timeout_s + _HEARTBEAT_AFTER_READY_S:g}"]
                   for v in range(n)]
    processes: list[_Process] = []
    launcher = AgentLauncher(n, work_dir / "agent-launcher.log", warm=agent_argvs[0]) \
        if options.fork_agents and hasattr(os, "fork") else None  # builds the controller while the bridge starts
    try:
        sitl = _Process("sitl", sitl_argv, work_dir / "sitl.log")
        processes.append(sitl)
        ready_by = time.monotonic() + options.startup_timeout_s
        if options.link == "tcp":  # an agent connects to its vehicle's server: the bridge must be listening first
            _wait_ready(sitl, ready_by)
        # over UDP the agents start with the bridge: each listens on its port and finds its vehicle by its heartbeat
        for v, argv in enumerate(agent_argvs):
            processes.append(_Process(f"agent {v + 1}", argv, work_dir / f"agent{v + 1}.log", launcher=launcher))
        if launcher is not None:
            launcher.close_input()
        _wait_ready(sitl, ready_by)
        if stream is not None:
            stations = f", station tcp ports {tcp_base}..{tcp_base + 10 * (n - 1)}" if options.station_tcp else ""
            print(f"  bridge and {n} agents started (vehicle ports {base}..{base + 10 * (n - 1)}, "
                  f"neighbour ports {exchange}..{exchange + n - 1}{stations})", file=stream, flush=True)
        lost: list[_Process] = []
        _wait(processes, scenario, options, stream, lost)
        flown_s = time.monotonic()
    finally:
        for p in processes:
            p.stop()
        if launcher is not None:
            launcher.stop()
    truth = TruthSummary.from_json(json.loads((work_dir / "truth.json").read_text(encoding="utf-8")))
    reading_s = time.monotonic()
    record = records_from_tlogs(scenario, work_dir / "tlogs", work_dir)
    if stream is not None:
        print(_timeline(processes, flown_s, time.monotonic() - reading_s, launcher is not None), file=stream, flush=True)
        for line in processes[0].lines:  # the bridge's word on how it kept the clock
            if line.startswith(("free run:", "bridge time:")):
                print(f"  bridge, {line}", file=stream, flush=True)
    metrics = compute_metrics(
        record, truth, scenario=scenario.name, plant=scenario.plant_spec, transport="mavlink", seed=scenario.seed,
        limits=scenario.nmpc.limits, solver_name=scenario.nmpc.solver, wall_time_s=time.perf_counter() - wall_start)
    metrics["weather"] = weather_of(scenario.wind, scenario.sensors)
    return RunResult(record, metrics, truth, work_dir,
                     tuple(f"{p.name} (exit status {p.proc.returncode}: {p.last_words()})" for p in lost))


def _wait_ready(sitl: _Process, ready_by: float) -> None:
    """Until the bridge says ``ready``; RunFailure if it exits first or the monotonic time ``ready_by`` passes."""
    while not sitl.ready.wait(0.2):
        if sitl.proc.poll() is not None or time.monotonic() > ready_by:
            raise RunFailure(f"the bridge (formation sitl) did not start: {sitl.last_words()}")


def _check_the_file_says_it(scenario: Scenario) -> None:
    """ValueError unless the bridge, which reads ``scenario.path`` (with the seed, plant and steady wind passed on its
    command line), gets this scenario's gusts, turbulence and sensors: changes made in code would be lost silently."""
    from formation.scenario.loader import load_scenario

    w = scenario.wind
    on_file = load_scenario(scenario.path).with_overrides(plant=scenario.plant_spec, wind=(w.speed_m_s, w.from_deg))
    if on_file.wind != w or on_file.sensors != scenario.sensors:
        raise ValueError(f"{scenario.path}: over MAVLink the bridge reads the scenario file, and its [wind] / [sensors] "
                         "differ from this scenario's (gusts, turbulence or sensors changed in code are not passed on)")


def _timeline(processes: list[_Process], flown_s: float, reading_s: float, forked: bool) -> str:
    """Where the command's wall time went: bridge start-up, the agents' start-up (``forked``: from the launcher, which
    imported and built meanwhile), the flight, the tlogs' reading."""
    sitl, agents = processes[0], processes[1:]
    bridge = sitl.ready_s - sitl.started_s
    flying = [a.flying_s for a in agents if a.flying_s is not None]
    agents_up = (max(flying) - sitl.ready_s) if len(flying) == len(agents) else float("nan")
    flight = flown_s - (max(flying) if flying else sitl.ready_s)
    return (f"  wall time: bridge ready {bridge:.2f} s, then all {len(agents)} agents flying {agents_up:.2f} s later "
            f"({'forked from one launcher' if forked else 'started together'}), flight {flight:.2f} s, "
            f"reading the tlogs {reading_s:.2f} s")


def _wait(processes: list[_Process], scenario: Scenario, options: MavlinkRunOptions, stream,
          lost: list[_Process]) -> None:
    """Until the agents exit 0 and the bridge has exited; RunFailure on a non-zero exit or past the time limit.

    With ``tolerate_agent_loss`` an agent's non-zero exit is appended to ``lost`` instead.

    The limit is the start-up timeout plus 2 / speedup times the scenario's duration in a free
    run, 3 times it in lockstep.
    """
    speed = options.speedup or 1.0
    limit = time.monotonic() + options.startup_timeout_s + scenario.duration_s * (2.0 / speed if options.speedup else 3.0)
    agents = processes[1:]
    while True:
        for p in processes:
            code = p.proc.poll()
            if code in (None, 0) or p in lost:
                continue
            if p is processes[0] or not options.tolerate_agent_loss:
                raise RunFailure(f"{p.name} exited with status {code}: {p.last_words()} (log: {p.log_path})")
            lost.append(p)
            if stream is not None:
                print(f"  {p.name} lost (exit status {code}: {p.last_words()}); the others fly on", file=stream, flush=True)
        if all(a.proc.poll() is not None for a in agents) and processes[0].proc.poll() is not None:
            return
        if time.monotonic() > limit:
            hung = [p.name for p in processes if p.proc.poll() is None]
            raise RunFailure(f"the run did not finish in time; still running: {', '.join(hung)}")
        time.sleep(0.1)


def new_work_dir(parent: Path) -> Path:
    """A new hidden directory ``.mavlink-run.*`` in ``parent`` (created if need be) for one run's logs and tlogs."""
    parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=".mavlink-run.", dir=parent))
