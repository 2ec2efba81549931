"""What a scenario is, once read: ``Scenario``, its start box and its plant, each validated on construction.

The checks that involve more than one part (the reference speed within the aircraft's limits,
one given start state per UAV, the plant step within a sample) live in ``Scenario.__post_init__``;
the checks of one part live in that part's dataclass. The scenario file's reader only maps keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from controller import VehicleMission
from controller.settings import NmpcSettings
from mission.geodetic import ALTITUDE_RANGE_M, GeodeticOrigin
from mission.geometry import SlotOffset
from mission.obstacles import Obstacle
from mission.reference import ReferenceTrajectory
from mission.sensors import SensorParams
from mission.setting_error import SettingError, check_integer, check_non_negative, check_positive
from mission.wind import Wind

__all__ = ["ScenarioError", "GivenState", "StartBox", "Scenario", "KINEMATIC", "normalise_plant_spec", "plant_airframe",
           "check_plant", "jsbsim_plant_of"]

KINEMATIC = "kinematic"
MAX_DURATION_S = 86_400.0
"""A scenario lasts at most a day of simulated time (a record of 10^9 s once grew 330 MB/s)."""
MIN_PLANT_STEP_S = 1e-4
"""The kinematic plant steps at 10 kHz at most (1e-7 s printed nothing for 60 s)."""
"""The plant spec of the kinematic plant (``sim/kinematic_plant.py``)."""

class ScenarioError(ValueError):
    """A scenario file that cannot be flown; the message is one line for the user."""


@dataclass(frozen=True)
class GivenState:
    """One UAV's given initial state (``[start] states``), in place of a random draw."""

    north_m: float
    """North of the formation frame's origin."""
    east_m: float
    """East of the formation frame's origin."""
    course_rad: float
    """Course, clockwise from north."""
    speed_m_s: float
    """Airspeed (> 0)."""

    def __post_init__(self) -> None:
        check_positive(self, "speed_m_s")


@dataclass(frozen=True)
class StartBox:
    """Where seeded random initial states are drawn (paper km, east/north)."""

    course_deg: tuple[float, float]
    """[low, high] course, degrees clockwise from north."""
    speed_m_s: tuple[float, float]
    """[low, high] airspeed; low > 0."""
    min_separation_m: float
    """Each UAV is drawn at least this far from the ones already placed (>= 0)."""
    min_obstacle_clearance_m: float
    """Each UAV is drawn at least this far from every obstacle's circle (>= 0)."""
    altitude_m: float
    """Flight altitude above mean sea level (every UAV, held by the inner loop)."""
    east_km: tuple[float, float] = (0.0, 0.0)
    """[low, high] east of the origin, km (a box: when ``behind_slot_m`` is not given)."""
    north_km: tuple[float, float] = (0.0, 0.0)
    """[low, high] north of the origin, km (a box: when ``behind_slot_m`` is not given)."""
    behind_slot_m: tuple[float, float] | None = None
    """[low, high]: each UAV starts this far behind its own slot at t = 0, along the reference course."""
    lateral_jitter_m: float = 0.0
    """With ``behind_slot_m``: and up to this far to either side of it (>= 0)."""
    states: tuple[GivenState, ...] = ()
    """Given initial states, one per UAV, instead of draws."""

    def __post_init__(self) -> None:
        pairs = ("east_km", "north_km", "course_deg", "speed_m_s") + (("behind_slot_m",) if self.behind_slot_m else ())
        for name in pairs:
            low, high = getattr(self, name)
            if not low <= high:
                raise SettingError("StartBox", name, [low, high], "expected [low, high] with low <= high")
        check_non_negative(self, "lateral_jitter_m")
        if not self.speed_m_s[0] > 0:
            raise SettingError("StartBox", "speed_m_s", list(self.speed_m_s), "speeds must be > 0")
        check_non_negative(self, "min_separation_m", "min_obstacle_clearance_m")
        low, high = ALTITUDE_RANGE_M
        if not low <= self.altitude_m <= high:
            raise SettingError("StartBox", "altitude_m", self.altitude_m, f"must be within [{low:g}, {high:g}] m")


@dataclass(frozen=True)
class Scenario:
    """One scenario: the mission, every vehicle's NMPC settings, the start and the plant."""

    path: Path
    """The file it was read from."""
    name: str
    """Its name (the run directory's default name)."""
    duration_s: float
    """Simulated time flown (> 0)."""
    seed: int
    """Seed of the initial draws and of the network delays (an integer >= 0)."""
    nmpc: NmpcSettings
    """Every vehicle's NMPC settings."""
    reference: ReferenceTrajectory
    """The virtual reference point (2.2)."""
    slots: tuple[SlotOffset, ...]
    """One slot per UAV (at least one)."""
    obstacles: tuple[Obstacle, ...]
    """Static circular obstacles."""
    delay_max_steps: int
    """d_max: the largest artificial delay of a neighbour's prediction, in samples (>= 0)."""
    start: StartBox
    """Where the UAVs start."""
    origin: GeodeticOrigin
    """The formation frame's geodetic origin."""
    description: str = ""
    """One line for people."""
    plant_step_s: float = 0.01
    """Fixed RK4 step of the kinematic plant (> 0, at most one sample)."""
    plant_spec: str = KINEMATIC
    """``kinematic`` or ``jsbsim:<aircraft>`` (RESULTS.md's ``plant`` key)."""
    signing_key: bytes | None = None
    """MAVLink 2 signing key of the scenario's links (``[mavlink] signing_key``), if any."""
    wind: Wind = Wind()
    """The weather (``[wind]``); still air by default."""
    sensors: SensorParams = SensorParams()
    """The sensors behind every autopilot (``[sensors]``); ideal by default."""

    def __post_init__(self) -> None:
        check_positive(self, "duration_s", "plant_step_s")
        check_integer(self, "seed", 0)
        check_integer(self, "delay_max_steps", 0, symbol="d_max")
        self._check_sizes()
        if self.plant_step_s > self.nmpc.sample_time_s:
            raise SettingError("Scenario", "plant_step_s", self.plant_step_s,
                               f"must not exceed {{0}} = {self.nmpc.sample_time_s}", ("nmpc.sample_time_s",))
        if not self.slots:
            raise SettingError("Scenario", "slots", list(self.slots), "needs at least one slot")
        if not self.reference.max_turn_rate_rad_s > 0:
            raise SettingError("Scenario", "reference.max_turn_rate_rad_s", self.reference.max_turn_rate_rad_s, "must be > 0")
        low, high = self.nmpc.limits.speed_min_m_s, self.nmpc.limits.speed_max_m_s
        if not low <= self.reference.speed_m_s <= high:
            raise SettingError("Scenario", "reference.speed_m_s", self.reference.speed_m_s,
                               f"must lie within [{{0}}, {{1}}] = [{low}, {high}] m/s",
                               ("nmpc.limits.speed_min_m_s", "nmpc.limits.speed_max_m_s"))
        self._check_wind()
        if self.start.states and len(self.start.states) != len(self.slots):
            raise SettingError("Scenario", "start.states", f"{len(self.start.states)} states",
                               f"needs one per UAV ({len(self.slots)})")

    def _check_sizes(self) -> None:
        """Values that would hang a run or fly nonsense (issue 12): each refused with its reason."""
        ts = self.nmpc.sample_time_s
        if not 2 * ts <= self.duration_s <= MAX_DURATION_S:
            raise SettingError("Scenario", "duration_s", self.duration_s,
                               f"must lie within [2 {{0}}, {MAX_DURATION_S:g}] = [{2 * ts:g}, {MAX_DURATION_S:g}] s",
                               ("nmpc.sample_time_s",))
        if self.plant_step_s < MIN_PLANT_STEP_S:
            raise SettingError("Scenario", "plant_step_s", self.plant_step_s, f"must be at least {MIN_PLANT_STEP_S:g} s")
        if (1 + self.delay_max_steps) * ts > self.nmpc.neighbour_timeout_s:
            raise SettingError("Scenario", "delay_max_steps", self.delay_max_steps,
                               f"delays up to (1 + d_max) {{0}} = {(1 + self.delay_max_steps) * ts:g} s exceed "
                               f"{{1}} = {self.nmpc.neighbour_timeout_s:g} s: every prediction would be dropped "
                               "before it arrives", ("nmpc.sample_time_s", "nmpc.neighbour_timeout_s"))
        if self.nmpc.penalty == "safe" and self.nmpc.priority_lag_steps < 1 + self.delay_max_steps:
            raise SettingError("Scenario", "nmpc.priority_lag_steps", self.nmpc.priority_lag_steps,
                               f"must be at least 1 + {{0}} = {1 + self.delay_max_steps}: both UAVs of a pair must "
                               "hold each other's prediction of the common stamp", ("delay_max_steps",))
        collision_m = 2 * self.nmpc.safety.collision_radius_m
        for i, a in enumerate(self.slots):
            for j in range(i):
                b = self.slots[j]
                gap = math.hypot(a.right_m - b.right_m, a.forward_m - b.forward_m)
                if gap < collision_m:
                    raise SettingError("Scenario", "slots", list(self.slots),
                                       f"slots {j} and {i} are {gap:g} m apart, closer than the collision distance "
                                       f"2 {{0}} = {collision_m:g} m", ("nmpc.safety.collision_radius_m",))

    def _check_wind(self) -> None:
        """The wind must leave the slots flyable: the reference's ground speed within the airspeed bounds, into and
        with the wind; turbulence needs JSBSim."""
        w = self.wind.speed_m_s + self.wind.gust_m_s
        low, high = self.nmpc.limits.speed_min_m_s, self.nmpc.limits.speed_max_m_s
        v_r = self.reference.speed_m_s
        if v_r + w > high or v_r - w < low:
            raise SettingError("Scenario", "wind.speed_m_s", self.wind.speed_m_s,
                               f"with the gusts ({self.wind.gust_m_s:g} m/s) the slots need airspeeds "
                               f"{v_r - w:g}..{v_r + w:g} m/s, outside [{{0}}, {{1}}] = [{low:g}, {high:g}] m/s",
                               ("nmpc.limits.speed_min_m_s", "nmpc.limits.speed_max_m_s"))
        if self.wind.turbulence != "none" and self.plant_spec == KINEMATIC:
            raise SettingError("Scenario", "wind.turbulence", self.wind.turbulence,
                               "needs a JSBSim plant (aircraft.plant = \"jsbsim\"): the kinematic plant has no "
                               "turbulence model")

    @property
    def plant(self):
        """The kinematic plant's parameters (sim/ is imported only when a plant is wanted: agents never do)."""
        from sim.kinematic_plant import KinematicPlantParams

        return KinematicPlantParams(alpha_v_s=self.nmpc.alpha_v_s, alpha_roll_s=self.nmpc.alpha_roll_s,
                                    step_s=self.plant_step_s)

    @property
    def vehicles(self) -> int:
        """How many UAVs fly (one per slot)."""
        return len(self.slots)

    @property
    def steps(self) -> int:
        """How many control samples the scenario lasts."""
        return int(round(self.duration_s / self.nmpc.sample_time_s))

    def mission(self, vehicle_id: int) -> VehicleMission:
        """What vehicle ``vehicle_id`` flies: its slot, the reference and the obstacles."""
        return VehicleMission(vehicle_id, self.slots[vehicle_id], self.reference, self.obstacles)

    def with_overrides(self, *, seed: int | None = None, penalty: str | None = None, solver: str | None = None,
                       delay_max_steps: int | None = None, plant: str | None = None,
                       wind: tuple[float, float] | None = None) -> "Scenario":
        """The same scenario with the command line's choices; ``ScenarioError`` if one is refused.

        ``wind`` is (speed_m_s, from_deg) of the steady wind (``--wind SPEED@FROM``); gusts and turbulence stay.
        """
        if wind is not None:
            try:
                changed = replace(self, wind=replace(self.wind, speed_m_s=float(wind[0]), from_deg=float(wind[1])))
            except SettingError as exc:
                raise ScenarioError(f"--wind {wind[0]:g}@{wind[1]:g}: {exc.reason()}") from None
            return changed.with_overrides(seed=seed, penalty=penalty, solver=solver, delay_max_steps=delay_max_steps,
                                          plant=plant)
        if plant is not None:
            try:
                changed = replace(self, plant_spec=normalise_plant_spec(plant))
            except SettingError as exc:
                raise ScenarioError(f"--plant {plant}: {exc.reason()}") from None
            check_plant(changed)
            return changed.with_overrides(seed=seed, penalty=penalty, solver=solver, delay_max_steps=delay_max_steps)
        nmpc_changes = {k: v for k, v in (("penalty", penalty), ("solver", solver)) if v is not None}
        if delay_max_steps is not None and delay_max_steps + 1 > self.nmpc.priority_lag_steps:
            nmpc_changes["priority_lag_steps"] = delay_max_steps + 1  # --delay-max D: the common stamp D + 1 steps back
        changes = {k: v for k, v in (("seed", seed), ("delay_max_steps", delay_max_steps)) if v is not None}
        try:
            return replace(self, nmpc=replace(self.nmpc, **nmpc_changes), **changes)
        except SettingError as exc:
            option = _OVERRIDE_OPTIONS.get(exc.field, exc.field)
            raise ScenarioError(f"{option} = {exc.value!r}: {exc.reason()}") from None


_OVERRIDE_OPTIONS = {"seed": "--seed", "delay_max_steps": "--delay-max", "penalty": "--penalty", "solver": "--solver"}
"""The command-line option of each field ``Scenario.with_overrides`` sets, for its refusals."""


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


def jsbsim_plant_of(scenario: "Scenario") -> str:
    """The scenario's plant if it is a JSBSim one, else the default jet: what a JSBSim-only command flies."""
    return scenario.plant_spec if scenario.plant_spec != KINEMATIC else "jsbsim"


def plant_airframe(spec: str):
    """The JSBSim ``Airframe`` a plant spec names (``jsbsim:<model>``; the default jet for ``jsbsim``)."""
    from sim.airframes import get_airframe

    return get_airframe(normalise_plant_spec(spec).partition(":")[2])


def check_plant(scenario: Scenario) -> None:
    """Refuse, before any flying, a scenario its JSBSim aircraft cannot fly (names aircraft and limit)."""
    if scenario.plant_spec == KINEMATIC:
        return
    from sim.airframes import AirframeError

    airframe = plant_airframe(scenario.plant_spec)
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
