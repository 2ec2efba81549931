"""Which scenario key sets which dataclass field: the one table between a file and the parameters.

``SCENARIO`` maps every field of ``Scenario`` (and, nested, of ``NmpcSettings``,
``CommandLimits``, ``CostWeights``, ``SafetySettings``, ``ReferenceTrajectory``, ``StartBox``,
``GeodeticOrigin``, and of the items of ``[[obstacles]]``, ``reference.turns`` and
``start.states``) to the key that sets it: its dotted path in the file, the TOML type it must
hold, the conversion from the file's units (paper km, degrees) to the field's (metres,
radians), and whether it may be left out (the dataclass's default then applies). The values
themselves are checked by the dataclasses only; a ``SettingError`` raised for a field is
reported against the key this table gives for it (``key_path``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields, replace
from typing import Any, Callable, Mapping, Union

from controller.settings import CommandLimits, CostWeights, ModelErrorSettings, NmpcSettings, SafetySettings
from formation.scenario.model import GivenState, Scenario, StartBox, normalise_plant_spec
from mavlink.signing_key import parse_signing_key
from mission.formations import FormationShape
from mission.geodetic import GeodeticOrigin
from mission.geometry import SlotOffset
from mission.obstacles import Obstacle
from mission.reference import ReferenceTrajectory, TurnSegment
from mission.sensors import SensorParams
from mission.wind import Wind

__all__ = ["Kind", "Key", "Items", "Fields", "NUMBER", "INTEGER", "STRING", "BOOLEAN", "PAIR", "SLOTS", "SCENARIO", "SHAPE",
           "SCENARIO_UNCHECKED_PLANT", "SETTINGS", "key_path"]


# --------------------------------------------------------------------------- TOML types


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_pair(value: Any) -> bool:
    return isinstance(value, list) and len(value) == 2 and all(_is_number(x) and math.isfinite(x) for x in value)


def _check_number(value: Any):
    if not _is_number(value):
        return "", value, "expected a number"
    if not math.isfinite(value):
        return "", value, "must be finite"
    return None


def _check_integer(value: Any):
    return None if isinstance(value, int) and not isinstance(value, bool) else ("", value, "expected an integer")


def _check_boolean(value: Any):
    return None if isinstance(value, bool) else ("", value, "expected true or false")


def _check_string(value: Any):
    return None if isinstance(value, str) else ("", value, "expected a string")


def _check_pair(value: Any):
    return None if _is_pair(value) else ("", value, "expected a list of two finite numbers")


def _check_slots(value: Any):
    if not isinstance(value, list):
        return "", value, "expected a list"
    for i, item in enumerate(value):
        if not _is_pair(item):
            return f"[{i}]", item, "expected [lateral_right_km, forward_km]"
    return None


@dataclass(frozen=True)
class Kind:
    """A TOML type a key must hold: checked before any dataclass sees the value (only the reader can)."""

    name: str
    """What the type is called in documentation."""
    check: Callable[[Any], tuple[str, Any, str] | None]
    """``None`` if the value has the type, else (key suffix such as ``[2]``, offending value, reason)."""
    coerce: Callable[[Any], Any] = lambda value: value
    """The value as the field takes it (TOML integers become floats for a number)."""


NUMBER = Kind("number", _check_number, float)
INTEGER = Kind("integer", _check_integer)
STRING = Kind("string", _check_string)
BOOLEAN = Kind("boolean", _check_boolean)
PAIR = Kind("[a, b]", _check_pair, lambda v: (float(v[0]), float(v[1])))
SLOTS = Kind("[[right_km, forward_km], ...]", _check_slots, lambda v: [(float(a), float(b)) for a, b in v])


# --------------------------------------------------------------------------- the schema's parts


@dataclass(frozen=True)
class Key:
    """One scenario key and how its value becomes one dataclass field."""

    path: str
    """Dotted path from the file's top (from the item's table, for an item of an array of tables)."""
    kind: Kind = NUMBER
    """The TOML type it must hold."""
    convert: Callable[[Any], Any] | None = None
    """File units -> field units; a ``ValueError`` it raises is reported against the key."""
    required: bool = False
    """Whether the file must give it; else the dataclass's default (or the reader's) applies."""


@dataclass(frozen=True)
class Items:
    """An array of tables whose items become a tuple of dataclasses (``[[obstacles]]``)."""

    path: str
    """Dotted path of the array from the file's top."""
    fields: "Fields"
    """The keys of one item."""


@dataclass(frozen=True)
class Fields:
    """The keys that set one dataclass's fields: field name -> ``Key``, nested ``Fields`` or ``Items``."""

    cls: type
    """The dataclass."""
    keys: Mapping[str, Union[Key, "Fields", Items]]
    """Every field read from the file (fields absent here are given by the reader, such as ``Scenario.path``)."""

    def with_key(self, name: str, key: Key) -> "Fields":
        """The same fields with ``name`` set by ``key`` instead."""
        return replace(self, keys={**self.keys, name: key})


_INDEXED = re.compile(r"^(\w+)(?:\[(\d+)\])?$")


def key_path(spec: Fields, field_path: str, prefix: str = "") -> str | None:
    """The key that sets ``field_path`` of ``spec.cls`` (``reference.speed_m_s``, ``states[1].speed_m_s``), if any.

    ``prefix`` is the path of the item table ``spec`` is read from (``obstacles[0].``).
    """
    head, _, rest = field_path.partition(".")
    match = _INDEXED.match(head)
    entry = spec.keys.get(match.group(1)) if match else None
    if isinstance(entry, Key):
        return prefix + entry.path
    if isinstance(entry, Fields):
        return key_path(entry, rest, prefix) if rest else None
    if isinstance(entry, Items):
        if match.group(2) is None:
            return prefix + entry.path
        item = f"{prefix}{entry.path}[{match.group(2)}]"
        return key_path(entry.fields, rest, item + ".") if rest else item
    return None


# --------------------------------------------------------------------------- units of the file


def _paper_north_m(pair: tuple[float, float]) -> float:
    """Paper (x, y) km = (east, north) km (PAPER_NOTES) -> north metres."""
    return pair[1] * 1000.0


def _paper_east_m(pair: tuple[float, float]) -> float:
    """Paper (x, y) km -> east metres."""
    return pair[0] * 1000.0


def _km_to_m(value: float) -> float:
    return value * 1000.0


def _slots_from_paper_km(pairs: list[tuple[float, float]]) -> tuple[SlotOffset, ...]:
    """(lateral-right, forward) km pairs in the reference frame -> the slots, in metres."""
    return tuple(SlotOffset(right * 1000.0, forward * 1000.0) for right, forward in pairs)


# --------------------------------------------------------------------------- the keys


def _same_names(cls: type, table: str, required: bool = False) -> dict[str, Key]:
    """Every field of ``cls`` set by the key of the same name in ``table``."""
    return {f.name: Key(f"{table}.{f.name}", required=required) for f in fields(cls)}


LIMITS = Fields(CommandLimits, {
    "speed_min_m_s": Key("aircraft.speed_min_m_s", required=True),
    "speed_max_m_s": Key("aircraft.speed_max_m_s", required=True),
    "roll_max_rad": Key("aircraft.roll_max_deg", convert=math.radians, required=True),
    "speed_rate_max_m_s2": Key("aircraft.speed_rate_max_m_s2", required=True),
    "roll_rate_max_rad_s": Key("aircraft.roll_rate_max_deg_s", convert=math.radians, required=True),
})
WEIGHTS = Fields(CostWeights, _same_names(CostWeights, "controller.weights"))
SAFETY = Fields(SafetySettings, {
    **_same_names(SafetySettings, "safety", required=True),
    "obstacle_lookahead_margin_m": Key("safety.obstacle_lookahead_margin_m"),
    "obstacle_lookahead_s": Key("safety.obstacle_lookahead_s"),
    "collision_lookahead_s": Key("safety.collision_lookahead_s"),
    "emergency_lookahead_s": Key("safety.emergency_lookahead_s"),
    "encounter_radius_d_d": Key("safety.encounter_radius_d_d"),
})
MODEL_ERROR = Fields(ModelErrorSettings, {
    "enabled": Key("controller.model_error.enabled", BOOLEAN),
    "fit_speed": Key("controller.model_error.fit_speed", BOOLEAN),
    "memory_s": Key("controller.model_error.memory_s"),
    "prior_samples": Key("controller.model_error.prior_samples"),
})
"""``[controller.model_error]``: the in-flight fit of the model's errors (off unless ``enabled = true``)."""
NMPC = Fields(NmpcSettings, {
    "horizon_steps": Key("controller.horizon_steps", INTEGER, required=True),
    "sample_time_s": Key("controller.sample_time_s", required=True),
    "alpha_v_s": Key("aircraft.alpha_v_s", required=True),
    "alpha_roll_s": Key("aircraft.alpha_roll_s", required=True),
    "limits": LIMITS,
    "weights": WEIGHTS,
    "safety": SAFETY,
    "model_error": MODEL_ERROR,
    "penalty": Key("controller.penalty", STRING),
    "solver": Key("controller.solver", STRING),
    "max_neighbours": Key("controller.max_neighbours", INTEGER),  # the reader's default: every other UAV
    "neighbour_timeout_s": Key("delay.timeout_s", required=True),
    "length_scale_m": Key("controller.length_scale_m"),
    "speed_scale_m_s": Key("controller.speed_scale_m_s"),
    "model_substeps": Key("controller.model_substeps", INTEGER),
    "priority_lag_steps": Key("controller.priority_lag_steps", INTEGER),
    "reinit_after_failures": Key("controller.reinit_after_failures", INTEGER),
    "compiled": Key("controller.compiled", BOOLEAN),
    "solver_stats": Key("controller.solver_stats", BOOLEAN),
})
TURN = Fields(TurnSegment, {name: Key(name, required=True) for name in ("start_s", "end_s", "rate_rad_s")})
REFERENCE = Fields(ReferenceTrajectory, {
    "north0_m": Key("reference.start_paper_km", PAIR, _paper_north_m, required=True),
    "east0_m": Key("reference.start_paper_km", PAIR, _paper_east_m, required=True),
    "psi0_rad": Key("reference.course_deg", convert=math.radians, required=True),
    "speed_m_s": Key("reference.speed_m_s", required=True),
    "turns": Items("reference.turns", TURN),
    "max_turn_rate_rad_s": Key("reference.turn_rate_max_rad_s", required=True),
})
OBSTACLE = Fields(Obstacle, {
    "north_m": Key("centre_paper_km", PAIR, _paper_north_m, required=True),
    "east_m": Key("centre_paper_km", PAIR, _paper_east_m, required=True),
    "radius_m": Key("radius_km", convert=_km_to_m, required=True),
})
GIVEN_STATE = Fields(GivenState, {
    "north_m": Key("north_m", required=True),
    "east_m": Key("east_m", required=True),
    "course_rad": Key("course_deg", convert=math.radians, required=True),
    "speed_m_s": Key("speed_m_s", required=True),
})
START = Fields(StartBox, {
    **{name: Key(f"start.{name}", PAIR, required=True) for name in ("course_deg", "speed_m_s")},
    **{name: Key(f"start.{name}", required=True) for name in ("min_separation_m", "min_obstacle_clearance_m", "altitude_m")},
    **{name: Key(f"start.{name}", PAIR) for name in ("east_km", "north_km", "behind_slot_m")},
    "lateral_jitter_m": Key("start.lateral_jitter_m"),
    "states": Items("start.states", GIVEN_STATE),
})
SHAPE = Fields(FormationShape, {
    "shape": Key("formation.shape", STRING, required=True),
    "count": Key("formation.count", INTEGER, required=True),
    "spacing_m": Key("formation.spacing_m", required=True),
})
"""A generated formation (``[formation] shape, count, spacing_m``), in place of ``formation.slots_paper_km``."""
ORIGIN = Fields(GeodeticOrigin, {
    "latitude_deg": Key("origin.latitude_deg", required=True),
    "longitude_deg": Key("origin.longitude_deg", required=True),
    "altitude_m": Key("origin.altitude_m"),  # the reader's default: start.altitude_m
})
WIND = Fields(Wind, {
    **_same_names(Wind, "wind"),
    "turbulence": Key("wind.turbulence", STRING),
})
"""``[wind]``: steady speed and direction (from, degrees), vertical, gusts, turbulence severity."""
SENSORS = Fields(SensorParams, {
    "gps_rate_hz": Key("sensors.gps_rate_hz"),
    "gps_lag_s": Key("sensors.gps_lag_ms", convert=lambda ms: ms / 1000.0),
    "gps_noise_m": Key("sensors.gps_noise_m"),
    "gps_velocity_noise_m_s": Key("sensors.gps_velocity_noise_m_s"),
    "airspeed_noise_m_s": Key("sensors.airspeed_noise_m_s"),
    "attitude_noise_rad": Key("sensors.attitude_noise_deg", convert=math.radians),
})
"""``[sensors]``: GPS rate, lag (ms, as SIM_GPS_LAG_MS) and noise; airspeed and attitude noise."""
SCENARIO = Fields(Scenario, {
    "name": Key("name", STRING, required=True),
    "description": Key("description", STRING),
    "duration_s": Key("duration_s", required=True),
    "seed": Key("seed", INTEGER, required=True),
    "nmpc": NMPC,
    "reference": REFERENCE,
    "slots": Key("formation.slots_paper_km", SLOTS, _slots_from_paper_km),  # or SHAPE (the reader)
    "obstacles": Items("obstacles", OBSTACLE),
    "delay_max_steps": Key("delay.max_steps", INTEGER, required=True),
    "start": START,
    "origin": ORIGIN,
    "plant_step_s": Key("aircraft.plant_step_s"),
    "plant_spec": Key("aircraft.plant", STRING, normalise_plant_spec),
    "signing_key": Key("mavlink.signing_key", STRING, parse_signing_key),
    "wind": WIND,
    "sensors": SENSORS,
})
"""Every key of a scenario file (``Scenario.path`` is the file itself)."""

SCENARIO_UNCHECKED_PLANT = SCENARIO.with_key("plant_spec", Key("aircraft.plant", STRING))
"""The same, with ``aircraft.plant`` taken as written (an agent must not import sim/ to check it)."""

SETTINGS = {CommandLimits: LIMITS, CostWeights: WEIGHTS, SafetySettings: SAFETY, ModelErrorSettings: MODEL_ERROR,
            NmpcSettings: NMPC}
"""The keys of each settings dataclass."""
