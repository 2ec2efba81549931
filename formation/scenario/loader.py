"""Scenario files (TOML): the one place where a file becomes the parameters of every part.

Every number of the paper's Section 4 is a key. Paper coordinates are km with
(x, y) = (east, north) (PAPER_NOTES); they are converted to NED metres here and nowhere
else. Any missing, unknown, mistyped or out-of-range key raises ``ScenarioError`` naming
the file, the key and the value.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from controller.nmpc import VehicleMission
from controller.settings import PENALTY_MODES, CommandLimits, CostWeights, NmpcSettings, SafetySettings
from controller.solvers import SOLVERS
from mavlink.signing import parse_signing_key
from mission.geodetic import GeodeticOrigin
from mission.geometry import SlotOffset
from mission.obstacles import Obstacle, clearances
from mission.reference import ReferenceTrajectory, TurnSegment

__all__ = ["ScenarioError", "StartBox", "Scenario", "load_scenario", "initial_states", "KINEMATIC", "check_plant"]

KINEMATIC = "kinematic"


class ScenarioError(ValueError):
    """A scenario file that cannot be flown; the message is one line for the user."""


_NUMBER = (int, float)


@dataclass(frozen=True)
class StartBox:
    """Where seeded random initial states are drawn (paper km, east/north)."""

    east_km: tuple[float, float]
    north_km: tuple[float, float]
    course_deg: tuple[float, float]
    speed_m_s: tuple[float, float]
    min_separation_m: float
    min_obstacle_clearance_m: float
    altitude_m: float
    """Flight altitude above mean sea level (every UAV, held by the inner loop)."""
    states: tuple[tuple[float, float, float, float], ...] = ()
    """Given initial states (north_m, east_m, course_rad, speed_m_s), one per UAV, instead of draws."""


@dataclass(frozen=True)
class Scenario:
    path: Path
    name: str
    description: str
    duration_s: float
    seed: int
    nmpc: NmpcSettings
    plant_step_s: float
    reference: ReferenceTrajectory
    slots: tuple[SlotOffset, ...]
    obstacles: tuple[Obstacle, ...]
    delay_max_steps: int
    start: StartBox
    origin: GeodeticOrigin
    plant_spec: str = KINEMATIC
    """``kinematic`` or ``jsbsim:<aircraft>`` (RESULTS.md's ``plant`` key)."""
    signing_key: bytes | None = None
    """MAVLink 2 signing key of the scenario's links (``[mavlink] signing_key``), if any."""

    @property
    def plant(self):
        """The kinematic plant's parameters (sim/ is imported only when a plant is wanted: agents never do)."""
        from sim.kinematic_plant import KinematicPlantParams

        return KinematicPlantParams(alpha_v_s=self.nmpc.alpha_v_s, alpha_roll_s=self.nmpc.alpha_roll_s,
                                    step_s=self.plant_step_s)

    @property
    def vehicles(self) -> int:
        return len(self.slots)

    @property
    def steps(self) -> int:
        return int(round(self.duration_s / self.nmpc.sample_time_s))

    def mission(self, vehicle_id: int) -> VehicleMission:
        return VehicleMission(vehicle_id, self.slots[vehicle_id], self.reference, self.obstacles)

    def with_overrides(self, *, seed: int | None = None, penalty: str | None = None, solver: str | None = None,
                       delay_max_steps: int | None = None, plant: str | None = None) -> "Scenario":
        if delay_max_steps is not None and delay_max_steps < 0:
            raise ScenarioError(f"d_max must be an integer >= 0, got {delay_max_steps}")
        if plant is not None:
            spec = normalise_plant_spec(plant)
            changed = replace(self, plant_spec=spec)
            check_plant(changed)
            return changed.with_overrides(seed=seed, penalty=penalty, solver=solver, delay_max_steps=delay_max_steps)
        nmpc = self.nmpc
        if penalty is not None:
            nmpc = replace(nmpc, penalty=penalty)
        if solver is not None:
            nmpc = replace(nmpc, solver=solver)
        return replace(
            self,
            seed=self.seed if seed is None else seed,
            nmpc=nmpc,
            delay_max_steps=self.delay_max_steps if delay_max_steps is None else delay_max_steps,
        )


def normalise_plant_spec(spec: str) -> str:
    """``kinematic``, ``jsbsim`` (the default jet) or ``jsbsim:<aircraft>`` -> the canonical spelling."""
    if spec == KINEMATIC:
        return spec
    from sim.airframes import AirframeError, get_airframe

    kind, _, model = spec.partition(":")
    if kind != "jsbsim":
        raise ScenarioError(f"unknown plant {spec!r}: expected 'kinematic', 'jsbsim' or 'jsbsim:<aircraft>'")
    try:
        return get_airframe(model or None).spec
    except AirframeError as exc:
        raise ScenarioError(str(exc)) from None


def check_plant(scenario: "Scenario") -> None:
    """Refuse, before any flying, a scenario its JSBSim aircraft cannot fly (names aircraft and limit)."""
    if scenario.plant_spec == KINEMATIC:
        return
    from sim.airframes import AirframeError, get_airframe

    airframe = get_airframe(scenario.plant_spec.partition(":")[2])
    limits = scenario.nmpc.limits
    try:
        airframe.check_flyable(
            airspeed_min_m_s=min(limits.speed_min_m_s, scenario.start.speed_m_s[0]),
            airspeed_max_m_s=max(limits.speed_max_m_s, scenario.start.speed_m_s[1]),
            roll_max_rad=limits.roll_max_rad,
            altitude_m=scenario.start.altitude_m,
            what=f"scenario {scenario.name} ({scenario.path})",
        )
    except AirframeError as exc:
        raise ScenarioError(str(exc)) from None


class _Table:
    """A TOML table read key by key, so that every error can name its key."""

    def __init__(self, file: Path, data: dict, prefix: str) -> None:
        self.file, self.data, self.prefix, self.used = file, data, prefix, set()

    def key(self, name: str) -> str:
        return f"{self.prefix}{name}"

    def fail(self, name: str, value: Any, why: str) -> ScenarioError:
        return ScenarioError(f"{self.file}: {self.key(name)} = {value!r}: {why}")

    def get(self, name: str, kinds, default: Any = ..., check=None, why: str = ""):
        if name not in self.data:
            if default is ...:
                return self._missing(name)
            return default
        self.used.add(name)
        value = self.data[name]
        if isinstance(value, bool) and bool not in (kinds if isinstance(kinds, tuple) else (kinds,)):
            raise self.fail(name, value, f"expected {_kind_name(kinds)}")
        if not isinstance(value, kinds):
            raise self.fail(name, value, f"expected {_kind_name(kinds)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(name, value, "must be finite")
        if check is not None and not check(value):
            raise self.fail(name, value, why)
        return value

    def number(self, name: str, default: Any = ..., check=None, why: str = "") -> float:
        return float(self.get(name, _NUMBER, default, check, why))

    def positive(self, name: str, default: Any = ...) -> float:
        return self.number(name, default, lambda v: v > 0, "must be > 0")

    def pair(self, name: str, ordered: bool = False) -> tuple[float, float]:
        value = self.get(name, list)
        if len(value) != 2 or not all(isinstance(x, _NUMBER) and not isinstance(x, bool) and math.isfinite(x) for x in value):
            raise self.fail(name, value, "expected a list of two finite numbers")
        if ordered and value[0] > value[1]:
            raise self.fail(name, value, "expected [low, high] with low <= high")
        return float(value[0]), float(value[1])

    def table(self, name: str, optional: bool = False) -> "_Table":
        if name not in self.data:
            if optional:
                return _Table(self.file, {}, f"{self.key(name)}.")
            self._missing(name)
        self.used.add(name)
        value = self.data[name]
        if not isinstance(value, dict):
            raise self.fail(name, value, "expected a table")
        return _Table(self.file, value, f"{self.key(name)}.")

    def tables(self, name: str) -> list["_Table"]:
        value = self.get(name, list, [])
        out = []
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise self.fail(f"{name}[{i}]", item, "expected a table")
            out.append(_Table(self.file, item, f"{self.key(name)}[{i}]."))
        return out

    def _missing(self, name: str):
        raise ScenarioError(f"{self.file}: {self.key(name)} is missing")

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(f"{self.file}: {self.key(unknown[0])} is not a known key")


def _kind_name(kinds) -> str:
    kinds = kinds if isinstance(kinds, tuple) else (kinds,)
    names = {int: "a number" if float in kinds else "an integer", float: "a number", str: "a string", list: "a list", dict: "a table", bool: "true or false"}
    return " or ".join(sorted({names.get(k, k.__name__) for k in kinds}))


def _paper_km_to_ne_m(pair: tuple[float, float]) -> tuple[float, float]:
    """Paper (x, y) km = (east, north) km -> (north_m, east_m)."""
    return pair[1] * 1000.0, pair[0] * 1000.0


def _given_states(st: "_Table", vehicles: int) -> list[tuple[float, float, float, float]]:
    """``[start] states = [{ north_m, east_m, course_deg, speed_m_s }, ...]``: one per UAV, or none."""
    tables = st.tables("states")
    if tables and len(tables) != vehicles:
        raise st.fail("states", f"{len(tables)} states", f"needs one per UAV ({vehicles})")
    states = []
    for t in tables:
        north, east = t.number("north_m"), t.number("east_m")
        course = math.radians(t.number("course_deg"))
        speed = t.positive("speed_m_s")
        t.finish()
        states.append((north, east, course, speed))
    return states


def _build(file: Path, data: dict, check_plant_spec: bool = True) -> Scenario:
    top = _Table(file, data, "")
    name = top.get("name", str)
    description = top.get("description", str, "")
    duration_s = top.positive("duration_s")
    seed = top.get("seed", int, check=lambda v: v >= 0, why="must be an integer >= 0")

    ac = top.table("aircraft")
    speed_min = ac.positive("speed_min_m_s")
    speed_max = ac.positive("speed_max_m_s")
    if speed_min >= speed_max:
        raise ac.fail("speed_min_m_s", speed_min, f"must be below aircraft.speed_max_m_s = {speed_max}")
    roll_max_deg = ac.number("roll_max_deg", check=lambda v: 0 < v < 90, why="must be in (0, 90)")
    limits = CommandLimits(
        speed_min_m_s=speed_min,
        speed_max_m_s=speed_max,
        roll_max_rad=math.radians(roll_max_deg),
        speed_rate_max_m_s2=ac.positive("speed_rate_max_m_s2"),
        roll_rate_max_rad_s=math.radians(ac.positive("roll_rate_max_deg_s")),
    )
    alpha_v = ac.positive("alpha_v_s")
    alpha_roll = ac.positive("alpha_roll_s")
    plant_step = ac.positive("plant_step_s", 0.01)
    plant_text = ac.get("plant", str, KINEMATIC)
    try:
        plant_spec = normalise_plant_spec(plant_text) if check_plant_spec else plant_text
    except ScenarioError as exc:
        raise ac.fail("plant", plant_text, str(exc)) from None
    ac.finish()

    ctl = top.table("controller")
    horizon = ctl.get("horizon_steps", int, check=lambda v: v >= 1, why="N must be an integer >= 1")
    ts = ctl.positive("sample_time_s")
    length_scale = ctl.positive("length_scale_m", 1000.0)
    speed_scale = ctl.positive("speed_scale_m_s", 100.0)
    penalty = ctl.get("penalty", str, "smooth", lambda v: v in PENALTY_MODES, f"must be one of {PENALTY_MODES}")
    solver = ctl.get("solver", str, "sqpmethod", lambda v: v in SOLVERS, f"must be one of {SOLVERS}")
    weights_table = ctl.table("weights", optional=True)
    defaults = CostWeights()
    weights = CostWeights(**{k: weights_table.number(k, getattr(defaults, k), lambda v: v >= 0, "must be >= 0")
                             for k in defaults.__dataclass_fields__})
    weights_table.finish()
    ctl.finish()
    if plant_step > ts:
        raise ac.fail("plant_step_s", plant_step, f"must not exceed controller.sample_time_s = {ts}")

    sf = top.table("safety")
    d_m = sf.positive("collision_radius_m")
    d_d = sf.positive("protected_radius_m")
    if d_d <= d_m:
        raise sf.fail("protected_radius_m", d_d, f"must exceed safety.collision_radius_m = {d_m}")
    l_d = sf.positive("obstacle_check_distance_m")
    l_m = sf.positive("obstacle_clearance_m")
    if l_d <= l_m:
        raise sf.fail("obstacle_check_distance_m", l_d, f"must exceed safety.obstacle_clearance_m = {l_m}")
    safety = SafetySettings(
        collision_radius_m=d_m,
        protected_radius_m=d_d,
        obstacle_check_distance_m=l_d,
        obstacle_clearance_m=l_m,
        obstacle_weight=sf.positive("obstacle_weight"),
        collision_weight=sf.positive("collision_weight"),
        obstacle_lookahead_margin_m=sf.number("obstacle_lookahead_margin_m", 250.0, lambda v: v >= 0, "must be >= 0"),
    )
    sf.finish()

    dl = top.table("delay")
    delay_max = dl.get("max_steps", int, check=lambda v: v >= 0, why="d_max must be an integer >= 0")
    timeout = dl.positive("timeout_s")
    dl.finish()

    ref = top.table("reference")
    ref_n, ref_e = _paper_km_to_ne_m(ref.pair("start_paper_km"))
    w_max = ref.positive("turn_rate_max_rad_s")
    turns = []
    for seg in ref.tables("turns"):
        start_s, end_s = seg.number("start_s"), seg.number("end_s")
        rate = seg.number("rate_rad_s")
        seg.finish()
        if end_s <= start_s:
            raise seg.fail("end_s", end_s, f"must be after start_s = {start_s}")
        if abs(rate) > w_max:
            raise seg.fail("rate_rad_s", rate, f"exceeds reference.turn_rate_max_rad_s = {w_max} (2.3)")
        turns.append(TurnSegment(start_s, end_s, rate))
    v_r = ref.positive("speed_m_s")
    if not speed_min <= v_r <= speed_max:
        raise ref.fail("speed_m_s", v_r, f"must lie within the aircraft's [{speed_min}, {speed_max}] m/s")
    try:
        reference = ReferenceTrajectory(ref_n, ref_e, math.radians(ref.number("course_deg")), v_r, tuple(turns), w_max)
    except ValueError as exc:
        raise ScenarioError(f"{file}: reference.turns: {exc}") from None
    ref.finish()

    fm = top.table("formation")
    raw_slots = fm.get("slots_paper_km", list, check=lambda v: len(v) >= 1, why="needs at least one slot")
    slots = []
    for i, item in enumerate(raw_slots):
        if not (isinstance(item, list) and len(item) == 2 and all(isinstance(x, _NUMBER) and not isinstance(x, bool) for x in item)):
            raise fm.fail(f"slots_paper_km[{i}]", item, "expected [lateral_right_km, forward_km]")
        slots.append(SlotOffset(item[0] * 1000.0, item[1] * 1000.0))
    fm.finish()
    nmpc_neighbours = len(slots) - 1  # every other UAV can be a neighbour to avoid

    obstacles = []
    for ob in top.tables("obstacles"):
        n_m, e_m = _paper_km_to_ne_m(ob.pair("centre_paper_km"))
        radius_km = ob.positive("radius_km")
        ob.finish()
        obstacles.append(Obstacle(n_m, e_m, radius_km * 1000.0))

    st = top.table("start")
    start = StartBox(
        east_km=st.pair("east_km", ordered=True),
        north_km=st.pair("north_km", ordered=True),
        course_deg=st.pair("course_deg", ordered=True),
        speed_m_s=st.pair("speed_m_s", ordered=True),
        min_separation_m=st.number("min_separation_m", check=lambda v: v >= 0, why="must be >= 0"),
        min_obstacle_clearance_m=st.number("min_obstacle_clearance_m", check=lambda v: v >= 0, why="must be >= 0"),
        altitude_m=st.number("altitude_m", check=lambda v: -500 <= v <= 30000, why="must be within [-500, 30000] m"),
        states=tuple(_given_states(st, len(slots))),
    )
    if start.speed_m_s[0] <= 0:
        raise st.fail("speed_m_s", list(start.speed_m_s), "speeds must be > 0")
    st.finish()

    og = top.table("origin")
    lat = og.number("latitude_deg", check=lambda v: -85 <= v <= 85, why="must be within [-85, 85]")
    lon = og.number("longitude_deg", check=lambda v: -180 <= v <= 180, why="must be within [-180, 180]")
    origin = GeodeticOrigin(lat, lon, og.number("altitude_m", start.altitude_m,
                                                check=lambda v: -500 <= v <= 30000, why="must be within [-500, 30000] m"))
    og.finish()

    ml = top.table("mavlink", optional=True)
    key_text = ml.get("signing_key", str, None)
    signing_key = None
    if key_text is not None:
        try:
            signing_key = parse_signing_key(key_text)
        except ValueError as exc:
            raise ml.fail("signing_key", key_text, str(exc)) from None
    ml.finish()
    top.finish()

    nmpc = NmpcSettings(
        horizon_steps=horizon,
        sample_time_s=ts,
        alpha_v_s=alpha_v,
        alpha_roll_s=alpha_roll,
        limits=limits,
        weights=weights,
        safety=safety,
        penalty=penalty,
        solver=solver,
        max_neighbours=nmpc_neighbours,
        neighbour_timeout_s=timeout,
        length_scale_m=length_scale,
        speed_scale_m_s=speed_scale,
    )
    scenario = Scenario(file, name, description, duration_s, seed, nmpc, plant_step, reference, tuple(slots),
                        tuple(obstacles), delay_max, start, origin, plant_spec, signing_key)
    if check_plant_spec:
        check_plant(scenario)
    return scenario


BUILTIN_SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
"""The scenarios shipped with the package (``formation/scenarios/*.toml``)."""


def builtin_scenarios() -> list[str]:
    """The names of the shipped scenarios, e.g. ``paper_arrow``."""
    return sorted(p.stem for p in BUILTIN_SCENARIOS.glob("*.toml"))


def scenario_path(path_or_name: str | Path) -> Path:
    """A scenario file: ``path_or_name`` itself if it is a file, else the shipped scenario of that name."""
    file = Path(path_or_name)
    if file.is_file() or file.suffix or len(file.parts) > 1:
        return file
    return BUILTIN_SCENARIOS / f"{file.name}.toml"


def load_scenario(path: str | Path, *, check_plant_spec: bool = True) -> Scenario:
    """Read and validate a scenario file; raises ``ScenarioError`` with one clear line.

    ``check_plant_spec=False`` leaves ``aircraft.plant`` unchecked: an NMPC agent flies whatever
    is at the other end of its MAVLink link and must not import sim/ to validate the plant.
    """
    file = scenario_path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        known = ", ".join(builtin_scenarios())
        raise ScenarioError(f"{file}: cannot read: {exc.strerror} (built-in scenarios by name: {known})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{file}: cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{file}: not valid TOML: {exc}") from None
    try:
        return _build(file, data, check_plant_spec)
    except ScenarioError:
        raise
    except ValueError as exc:  # a dataclass refused a combination the table checks let through
        raise ScenarioError(f"{file}: {exc}") from None


def initial_states(scenario: Scenario, seed: int, max_draws: int = 100_000) -> np.ndarray:
    """Seeded random initial states (vehicles, 5) from the scenario's start box (or its given ``states``).

    Each UAV is drawn uniformly in the box (position, course, speed), roll 0, and redrawn
    until it is at least ``min_separation_m`` from the UAVs already placed and at least
    ``min_obstacle_clearance_m`` from every obstacle's circle.
    """
    box = scenario.start
    if box.states:
        return np.array([[n, e, c, v, 0.0] for n, e, c, v in box.states])
    rng = np.random.default_rng([seed, 0])
    states = []
    draws = 0
    while len(states) < scenario.vehicles:
        draws += 1
        if draws > max_draws:
            raise ScenarioError(
                f"{scenario.path}: start box too small to place {scenario.vehicles} UAVs "
                f"{box.min_separation_m} m apart and {box.min_obstacle_clearance_m} m from obstacles"
            )
        east = rng.uniform(*box.east_km) * 1000.0
        north = rng.uniform(*box.north_km) * 1000.0
        course = math.radians(rng.uniform(*box.course_deg))
        speed = rng.uniform(*box.speed_m_s)
        pos = np.array([north, east])
        if any(np.hypot(*(pos - s[:2])) < box.min_separation_m for s in states):
            continue
        if scenario.obstacles and clearances(pos, scenario.obstacles).min() < box.min_obstacle_clearance_m:
            continue
        states.append(np.array([north, east, course, speed, 0.0]))
    return np.array(states)
