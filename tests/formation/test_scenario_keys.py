"""Every setting has a scenario key: set in a file, it is read back into its field and changes nothing else.

Values are written in the key's unit, as its name says (``_deg`` and ``_deg_s`` keys hold degrees,
the fields radians); the expected field is computed here from that rule, not taken from the
schema. One check, one source: the dataclass's reason is the scenario file's reason.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import re

import pytest

from controller.settings import PENALTY_MODES, CommandLimits, CostWeights, ModelErrorSettings, NmpcSettings, SafetySettings
from controller.solvers import SOLVERS
from formation.scenario import ScenarioError, load_scenario
from formation.scenario.keys import SCENARIO, SETTINGS, Fields, Key, key_path
from mission.setting_error import SettingError
from sim.kinematic_plant import KinematicPlantParams
from tests.paths import SCENARIOS

ARROW = SCENARIOS / "paper_arrow.toml"
NESTED = {CommandLimits: "limits", CostWeights: "weights", SafetySettings: "safety", ModelErrorSettings: "model_error"}
"""Where each settings class sits in ``NmpcSettings``."""
CHOICES = {"penalty": PENALTY_MODES, "solver": SOLVERS}
PLANT_KEYS = {"alpha_v_s": "aircraft.alpha_v_s", "alpha_roll_s": "aircraft.alpha_roll_s", "step_s": "aircraft.plant_step_s"}
"""``Scenario.plant`` (KinematicPlantParams) takes its fields from these keys."""


def _settings_of(nmpc: NmpcSettings, cls: type):
    return nmpc if cls is NmpcSettings else getattr(nmpc, NESTED[cls])


def _with_field(nmpc: NmpcSettings, cls: type, name: str, value) -> NmpcSettings:
    """``nmpc`` with one field of one of its settings classes changed."""
    if cls is NmpcSettings:
        return dataclasses.replace(nmpc, **{name: value})
    inner = dataclasses.replace(getattr(nmpc, NESTED[cls]), **{name: value})
    return dataclasses.replace(nmpc, **{NESTED[cls]: inner})


def _set_key(text: str, key: str, value: str) -> str:
    """``text`` with ``key`` (dotted) set to the TOML ``value``: replaced, added to its table, or in a new table."""
    table, _, name = key.rpartition(".")
    header = re.search(rf"^\[{re.escape(table)}\][^\n]*\n", text, flags=re.M)
    if header is None:
        return text.rstrip("\n") + f"\n\n[{table}]\n{name} = {value}\n"
    start = header.end()
    following = re.search(r"^\[", text[start:], flags=re.M)
    end = start + following.start() if following else len(text)
    section, count = re.subn(rf"^{re.escape(name)}\s*=.*$", f"{name} = {value}", text[start:end], flags=re.M)
    if count == 0:
        section = f"{name} = {value}\n" + section
    return text[:start] + section + text[end:]


def _in_key_units(key: str, field_value):
    return math.degrees(field_value) if key.endswith(("_deg", "_deg_s")) else field_value


def _from_key_units(key: str, file_value):
    return math.radians(file_value) if key.endswith(("_deg", "_deg_s")) else file_value


def _other_value(name: str, file_value):
    """A valid value different from ``file_value``, as TOML text and as Python."""
    if isinstance(file_value, bool):
        return ("false" if file_value else "true"), not file_value
    if isinstance(file_value, str):
        choices = CHOICES[name]
        new = choices[(choices.index(file_value) + 1) % len(choices)]
        return f'"{new}"', new
    if isinstance(file_value, int):
        return str(file_value + 1), file_value + 1
    new = file_value * 1.1
    return repr(new), new


SETTINGS_FIELDS = [(cls, f.name) for cls in (CommandLimits, CostWeights, SafetySettings, ModelErrorSettings, NmpcSettings)
                   for f in dataclasses.fields(cls) if not (cls is NmpcSettings and f.name in NESTED.values())]
"""Every field of every settings class, but the four that hold the other classes."""


def test_every_field_of_every_settings_class_has_a_key() -> None:
    for cls, spec in SETTINGS.items():
        assert spec.cls is cls
        assert [f.name for f in dataclasses.fields(cls)] == list(spec.keys), cls.__name__
    for cls, name in NESTED.items():
        assert SETTINGS[NmpcSettings].keys[name] is SETTINGS[cls]
    assert {f.name for f in dataclasses.fields(KinematicPlantParams)} == set(PLANT_KEYS)


@pytest.mark.parametrize("cls, name", SETTINGS_FIELDS, ids=[f"{c.__name__}.{n}" for c, n in SETTINGS_FIELDS])
def test_a_setting_set_in_a_file_is_read_back(tmp_path: pathlib.Path, cls: type, name: str) -> None:
    key = SETTINGS[cls].keys[name]
    assert isinstance(key, Key)
    base = load_scenario(ARROW)
    text_value, file_value = _other_value(name, _in_key_units(key.path, getattr(_settings_of(base.nmpc, cls), name)))
    path = tmp_path / "set.toml"
    path.write_text(_set_key(ARROW.read_text(encoding="utf-8"), key.path, text_value), encoding="utf-8")

    loaded = load_scenario(path)
    expected = _from_key_units(key.path, file_value)
    assert getattr(_settings_of(loaded.nmpc, cls), name) == expected
    assert expected != getattr(_settings_of(base.nmpc, cls), name)
    assert loaded.nmpc == _with_field(base.nmpc, cls, name, expected)          # nothing else changed
    assert dataclasses.replace(loaded, path=base.path, nmpc=base.nmpc) == base


@pytest.mark.parametrize("name", sorted(PLANT_KEYS))
def test_the_kinematic_plant_is_set_from_the_file(tmp_path: pathlib.Path, name: str) -> None:
    base = load_scenario(ARROW).plant
    new = getattr(base, name) * 0.5
    path = tmp_path / "plant.toml"
    path.write_text(_set_key(ARROW.read_text(encoding="utf-8"), PLANT_KEYS[name], repr(new)), encoding="utf-8")
    assert load_scenario(path).plant == dataclasses.replace(base, **{name: new})


def test_the_paper_scenario_flies_the_default_settings() -> None:
    """paper_arrow writes the paper's numbers, which are the dataclasses' defaults; every key it omits keeps its default."""
    s = load_scenario(ARROW)
    assert s.nmpc == NmpcSettings()
    assert s.nmpc.max_neighbours == s.vehicles - 1
    assert s.plant == KinematicPlantParams()


def test_key_paths_follow_the_schema() -> None:
    assert key_path(SCENARIO, "nmpc.limits.roll_max_rad") == "aircraft.roll_max_deg"
    assert key_path(SCENARIO, "nmpc.neighbour_timeout_s") == "delay.timeout_s"
    assert key_path(SCENARIO, "nmpc.safety.obstacle_lookahead_s") == "safety.obstacle_lookahead_s"
    assert key_path(SCENARIO, "obstacles[2].radius_m") == "obstacles[2].radius_km"
    assert key_path(SCENARIO, "start.states[1].course_rad") == "start.states[1].course_deg"
    assert key_path(SCENARIO, "reference.turns[0]") == "reference.turns[0]"
    assert key_path(SCENARIO, "reference.north0_m") == "reference.start_paper_km"
    assert key_path(SCENARIO, "path") is None and key_path(SCENARIO, "nmpc") is None


def _keys(spec: Fields):
    for entry in spec.keys.values():
        if isinstance(entry, Key):
            yield entry.path
        elif isinstance(entry, Fields):
            yield from _keys(entry)


def test_no_two_fields_of_one_level_share_a_key_except_a_point() -> None:
    """Only a paper (x, y) point sets two fields (north and east) from one key."""
    paths = list(_keys(SCENARIO))
    shared = {p for p in paths if paths.count(p) > 1}
    assert shared == {"reference.start_paper_km"}


@pytest.mark.parametrize("edit, build, key", [
    ("speed_min_m_s = 250.0", lambda: CommandLimits(speed_min_m_s=250.0), "aircraft.speed_min_m_s"),
    ("protected_radius_m = 10.0", lambda: SafetySettings(protected_radius_m=10.0), "safety.protected_radius_m"),
    ("horizon_steps = 0", lambda: NmpcSettings(horizon_steps=0), "controller.horizon_steps"),
], ids=["limits", "safety", "nmpc"])
def test_the_file_and_the_dataclass_give_the_same_reason(tmp_path: pathlib.Path, edit: str, build, key: str) -> None:
    """One check, one source: the reason is the dataclass's, only the names of the fields become keys."""
    with pytest.raises(SettingError) as direct:
        build()
    name, _, value = edit.partition(" = ")
    path = tmp_path / "bad.toml"
    path.write_text(_set_key(ARROW.read_text(encoding="utf-8"), key, value), encoding="utf-8")
    with pytest.raises(ScenarioError) as from_file:
        load_scenario(path)
    exc = direct.value
    assert str(exc).startswith(f"{exc.owner}.{name} = {value}: ")
    table = key.rpartition(".")[0]
    assert str(from_file.value) == f"{path}: {key} = {value}: {exc.reason(lambda ref: f'{table}.{ref}')}"


def test_overrides_are_checked_by_the_same_dataclasses() -> None:
    s = load_scenario(ARROW)
    with pytest.raises(ScenarioError, match=r"--delay-max = -1: d_max must be an integer >= 0"):
        s.with_overrides(delay_max_steps=-1)
    with pytest.raises(ScenarioError, match=r"solver = 'cplex': must be one of"):
        s.with_overrides(solver="cplex")
    assert s.with_overrides(seed=7, penalty="paper").nmpc.penalty == "paper"
