"""Scenario files (TOML): the one place where a file becomes the parameters of every part.

Every number of the paper's Section 4 is a key (``keys.py`` lists them). Paper coordinates are
km with (x, y) = (east, north) (PAPER_NOTES); they are converted to NED metres on reading and
nowhere else. Any missing, unknown, mistyped or out-of-range key raises ``ScenarioError``
naming the file, the key and the value.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from formation.scenario.initial_states import initial_states
from formation.scenario.model import KINEMATIC, Scenario, ScenarioError, StartBox, check_plant, normalise_plant_spec
from formation.scenario.reader import read_scenario

__all__ = ["ScenarioError", "StartBox", "Scenario", "load_scenario", "initial_states", "KINEMATIC", "check_plant",
           "normalise_plant_spec", "builtin_scenarios", "scenario_path", "BUILTIN_SCENARIOS"]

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
        if file.parent == BUILTIN_SCENARIOS and not Path(path).suffix:
            raise ScenarioError(f"{path}: no such file, and no shipped scenario of that name (shipped: {known})") from None
        raise ScenarioError(f"{file}: cannot read: {exc.strerror} (shipped scenarios, by name: {known})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{file}: cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
        scenario = read_scenario(file, data, check_plant_spec)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{file}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{file}: nested too deeply (arrays or tables inside each other hundreds of times)") from None
    if check_plant_spec:
        check_plant(scenario)
    return scenario
