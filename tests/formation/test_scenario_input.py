"""Scenario files: the shipped ones load with the paper's numbers; bad ones fail with one clear line.

Every bad file is made by editing the text of ``scenarios/paper_arrow.toml``, so each case
differs from a valid scenario by exactly the one mistake it is about.
"""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest

from controller.settings import CommandLimits
from formation.cli.main import main
from formation.scenario import ScenarioError, initial_states, load_scenario
from mission.obstacles import Obstacle
from tests.paths import SCENARIOS, TEST_DATA

ARROW = SCENARIOS / "paper_arrow.toml"
SHARP = SCENARIOS / "paper_sharp_turn.toml"


# --------------------------------------------------------------------------- shipped scenarios


@pytest.mark.parametrize("path", [ARROW, SHARP], ids=["arrow", "sharp_turn"])
def test_shipped_scenario_loads_with_paper_values(path: pathlib.Path) -> None:
    s = load_scenario(path)
    assert s.path == path
    assert s.name == path.stem
    assert s.duration_s == 200.0
    assert s.seed == 1
    assert s.steps == 400

    # reference start: paper (x, y) = (3, 4) km = (east, north) -> north 4000 m, east 3000 m
    ref = s.reference
    assert ref.north0_m == pytest.approx(4000.0)
    assert ref.east0_m == pytest.approx(3000.0)
    assert ref.psi0_rad == pytest.approx(math.radians(90.0))
    assert ref.speed_m_s == 150.0
    assert ref.max_turn_rate_rad_s == 0.035
    assert len(ref.turns) == 1 and ref.turns[0].start_s == 100.0

    # obstacles: paper (5, 6) r 1 km, (3, 2) r 0.5 km, (6.5, 3) r 0.4 km
    assert len(s.obstacles) == 3
    expected = [(6000.0, 5000.0, 1000.0), (2000.0, 3000.0, 500.0), (3000.0, 6500.0, 400.0)]
    for ob, (n, e, r) in zip(s.obstacles, expected):
        assert isinstance(ob, Obstacle)
        assert (ob.north_m, ob.east_m, ob.radius_m) == pytest.approx((n, e, r))

    # five arrow slots, lead at 0.577 km forward; the wings mirror each other
    assert s.vehicles == 5
    assert (s.slots[0].right_m, s.slots[0].forward_m) == pytest.approx((0.0, 577.0))
    assert (s.slots[1].right_m, s.slots[1].forward_m) == pytest.approx((-250.0, 144.0))
    assert (s.slots[4].right_m, s.slots[4].forward_m) == pytest.approx((500.0, -288.0))

    n = s.nmpc
    assert n.horizon_steps == 5                 # N
    assert n.sample_time_s == 0.5               # Ts
    assert s.delay_max_steps == 2               # d_max
    assert n.max_neighbours == 4
    assert n.neighbour_timeout_s == 3.0
    assert n.safety.obstacle_weight == 1000.0   # a
    assert n.safety.collision_weight == 1000.0  # b
    assert n.safety.collision_radius_m == 20.0  # d_M
    assert n.safety.protected_radius_m == 200.0  # d_D
    assert n.safety.obstacle_check_distance_m == 2000.0  # l_D
    assert n.safety.obstacle_clearance_m == 100.0        # l_M
    assert n.alpha_v_s == 3.2 and n.alpha_roll_s == 0.6
    assert s.plant.step_s == 0.01
    # Table 1
    assert n.limits == CommandLimits()
    assert n.limits.roll_max_rad == pytest.approx(math.radians(30.0))
    assert n.limits.roll_rate_max_rad_s == pytest.approx(math.radians(20.0))


def test_shipped_scenarios_differ_in_their_turn() -> None:
    arrow, sharp = load_scenario(ARROW).reference.turns, load_scenario(SHARP).reference.turns
    assert [(t.start_s, t.end_s, t.rate_rad_s) for t in arrow] == [(100.0, 175.0, 0.02)]
    assert [(t.start_s, t.end_s, t.rate_rad_s) for t in sharp] == [(100.0, 150.0, -0.03)]


# --------------------------------------------------------------------------- bad input


def _sub(pattern: str, repl: str):
    """An edit replacing the one line matching ``pattern`` (a regex anchored on a line)."""

    def edit(text: str) -> str:
        new, count = re.subn(pattern, repl, text, count=0, flags=re.MULTILINE)
        assert count == 1, f"{pattern!r} matched {count} times in {ARROW.name}"
        return new

    return edit


def _after(line_pattern: str, added: str):
    """An edit inserting ``added`` as a new line after the one line matching ``line_pattern``."""
    return _sub(rf"^({line_pattern}.*)$", rf"\1\n{added}")


# (id, edit of the text, dotted key expected in the message, bad value as printed or None, reason). The message is
# "<file>: <key> = <value>: <reason>", or "<file>: <key> <reason>" for a key that is missing or unknown.
_STATES = ", ".join(f"{{ north_m = {n}.0, east_m = 0.0, course_deg = 90.0, speed_m_s = {v} }}"
                    for n, v in ((0, "150.0"), (500, "150.0"), (1000, "0.0"), (1500, "150.0"), (2000, "150.0")))
BAD_CASES = [
    ("missing_duration", _sub(r"^duration_s = .*\n", ""), "duration_s", None, "is missing"),
    ("unknown_top_level", _after(r"seed = ", "speling = 1"), "speling", None, "is not a known key"),
    ("unknown_in_safety", _after(r"\[safety\]", "speling = 1"), "safety.speling", None, "is not a known key"),
    ("duration_string", _sub(r"^duration_s = \S+", 'duration_s = "long"'), "duration_s", "'long'", "expected a number"),
    ("horizon_float", _sub(r"^horizon_steps = \S+", "horizon_steps = 2.5"), "controller.horizon_steps", "2.5",
     "expected an integer"),
    ("seed_bool", _sub(r"^seed = \S+", "seed = true"), "seed", "True", "expected an integer"),
    ("negative_radius", _sub(r"^radius_km = 1\.0", "radius_km = -1.0"), "obstacles[0].radius_km", "-1.0", "must be > 0"),
    ("speed_min_above_max", _sub(r"^speed_min_m_s = \S+", "speed_min_m_s = 250.0"),
     "aircraft.speed_min_m_s", "250.0", "must be below aircraft.speed_max_m_s = 200.0"),
    ("horizon_zero", _sub(r"^horizon_steps = \S+", "horizon_steps = 0"), "controller.horizon_steps", "0",
     "N must be an integer >= 1"),
    ("roll_max_95", _sub(r"^roll_max_deg = \S+", "roll_max_deg = 95"), "aircraft.roll_max_deg", "95",
     "must be below pi/2 (90 deg)"),
    ("negative_delay", _sub(r"^max_steps = \S+", "max_steps = -1"), "delay.max_steps", "-1", "d_max must be an integer >= 0"),
    ("turn_rate_above_max", _sub(r"rate_rad_s = 0\.02", "rate_rad_s = 0.05"),
     "reference.turns[0].rate_rad_s", "0.05", "must not exceed reference.turn_rate_max_rad_s = 0.035 rad/s (2.3)"),
    ("turn_ends_before_start", _sub(r"end_s = 175\.0", "end_s = 50.0"), "reference.turns[0].end_s", "50.0",
     "must be after reference.turns[0].start_s = 100.0"),
    ("reference_speed_outside", _sub(r"^speed_m_s = 150\.0", "speed_m_s = 250.0"), "reference.speed_m_s", "250.0",
     "must lie within [aircraft.speed_min_m_s, aircraft.speed_max_m_s] = [100.0, 200.0] m/s"),
    ("unknown_plant_kind", _sub(r'^plant = "kinematic"', 'plant = "warp"'), "aircraft.plant", "'warp'",
     "unknown plant 'warp': expected 'kinematic', 'jsbsim' or 'jsbsim:<aircraft>'"),
    ("unknown_aircraft", _sub(r'^plant = "kinematic"', 'plant = "jsbsim:B52"'), "aircraft.plant", "'jsbsim:B52'",
     "unknown aircraft 'B52'"),
    ("origin_latitude_95", _sub(r"^latitude_deg = \S+", "latitude_deg = 95.0"), "origin.latitude_deg", "95.0",
     "must be within [-85, 85]"),
    ("origin_missing", _sub(r"^\[origin\].*\n", "[origin_typo]\n"), "origin", None, "is missing"),
    ("altitude_string", _sub(r"^altitude_m = 3000\.0", 'altitude_m = "high"'), "start.altitude_m", "'high'",
     "expected a number"),
    # checks of the settings dataclasses, reported against the key that sets the field
    ("lookahead_negative", _after(r"obstacle_clearance_m = ", "obstacle_lookahead_s = -1.0"),
     "safety.obstacle_lookahead_s", "-1.0", "must be >= 0"),
    ("substeps_zero", _after(r"sample_time_s = ", "model_substeps = 0"), "controller.model_substeps", "0",
     "must be an integer >= 1"),
    ("neighbours_negative", _after(r"sample_time_s = ", "max_neighbours = -1"), "controller.max_neighbours", "-1",
     "must be an integer >= 0"),
    ("weight_negative", _after(r"solver = ", "[controller.weights]\nheading = -0.5"), "controller.weights.heading",
     "-0.5", "must be >= 0"),
    ("speed_rate_nan", _sub(r"^speed_rate_max_m_s2 = \S+", "speed_rate_max_m_s2 = nan"), "aircraft.speed_rate_max_m_s2",
     "nan", "must be finite"),
    ("protected_inside_collision", _sub(r"^protected_radius_m = \S+", "protected_radius_m = 10.0"),
     "safety.protected_radius_m", "10.0", "must exceed safety.collision_radius_m = 20.0"),
    ("unknown_solver", _sub(r'^solver = "sqpmethod"', 'solver = "cplex"'), "controller.solver", "'cplex'",
     "must be one of ('sqpmethod', 'sqp-rti', 'ipopt', 'uno')"),
    ("unknown_penalty", _sub(r'^penalty = "safe"', 'penalty = "soft"'), "controller.penalty", "'soft'",
     "must be one of ('safe', 'smooth', 'paper')"),
    ("plant_step_above_sample", _sub(r"^plant_step_s = \S+", "plant_step_s = 1.0"), "aircraft.plant_step_s", "1.0",
     "must not exceed controller.sample_time_s = 0.5"),
    # checks of the scenario's own parts
    ("start_box_reversed", _sub(r"^east_km = .*", "east_km = [2.0, 0.0]"), "start.east_km", "[2.0, 0.0]",
     "expected [low, high] with low <= high"),
    ("start_altitude_too_high", _sub(r"^altitude_m = 3000\.0", "altitude_m = 40000.0"), "start.altitude_m", "40000.0",
     "must be within [-500, 30000] m"),
    ("given_states_one_short", _after(r"altitude_m = 3000\.0", "states = [{ north_m = 0.0, east_m = 0.0, course_deg = 90.0,"
                                      " speed_m_s = 150.0 }]"), "start.states", "[1 table]", "needs one per UAV (5)"),
    ("given_state_speed_zero", _after(r"altitude_m = 3000\.0", f"states = [{_STATES}]"), "start.states[2].speed_m_s",
     "0.0", "must be > 0"),
    ("turns_overlap", _sub(r"^turns = .*", "turns = [{ start_s = 100.0, end_s = 175.0, rate_rad_s = 0.02 }, "
                                           "{ start_s = 150.0, end_s = 160.0, rate_rad_s = 0.01 }]"),
     "reference.turns[1].start_s", "150.0",
     "must not be before reference.turns[0].end_s = 175.0 (turns must not overlap)"),
    ("slot_not_a_pair", _sub(r"^slots_paper_km = .*", "slots_paper_km = [[0.0, 0.577], [1.0]]"),
     "formation.slots_paper_km[1]", "[1.0]", "expected [lateral_right_km, forward_km]"),
    ("slots_and_shape", _after(r"\[formation\].*", 'shape = "arrow"'), "formation.slots_paper_km", None,
     "and formation.shape exclude each other: give one"),
    ("neither_slots_nor_shape", _sub(r"^slots_paper_km = .*\n", ""), "formation.slots_paper_km", None,
     "(or formation.shape, count and spacing_m) is missing"),
    ("shape_unknown", _sub(r"^slots_paper_km = .*", 'shape = "circle"\ncount = 5\nspacing_m = 500.0'), "formation.shape",
     "'circle'", "must be one of ('arrow', 'line', 'grid')"),
    ("shape_count_missing", _sub(r"^slots_paper_km = .*", 'shape = "arrow"\nspacing_m = 500.0'), "formation.count", None,
     "is missing"),
    ("behind_slot_reversed", _after(r"^min_separation_m = .*", "behind_slot_m = [3000.0, 2000.0]"), "start.behind_slot_m",
     "[3000.0, 2000.0]", "expected [low, high] with low <= high"),
    # values that hung a run or flew nonsense (issue 12, item 6)
    ("duration_huge", _sub(r"^duration_s = \S+", "duration_s = 1e9"), "duration_s", "1000000000.0",
     "must lie within [2 controller.sample_time_s, 86400] = [1, 86400] s"),
    ("duration_below_two_samples", _sub(r"^duration_s = \S+", "duration_s = 0.1"), "duration_s", "0.1",
     "must lie within [2 controller.sample_time_s, 86400] = [1, 86400] s"),
    ("horizon_huge", _sub(r"^horizon_steps = \S+", "horizon_steps = 1000"), "controller.horizon_steps", "1000",
     "must be at most 25 (a prediction of N + 1 points must fit one DEBUG_FLOAT_ARRAY message)"),
    ("plant_step_tiny", _sub(r"^plant_step_s = \S+", "plant_step_s = 1e-7"), "aircraft.plant_step_s", "1e-07",
     "must be at least 0.0001 s"),
    ("roll_loop_faster_than_the_model_step", _sub(r"^alpha_roll_s = \S+", "alpha_roll_s = 1e-9"), "aircraft.alpha_roll_s",
     "1e-09", "must be at least controller.sample_time_s / controller.model_substeps / 2.5 = 0.1 s"),
    ("slots_at_one_point", _sub(r"^slots_paper_km = .*", "slots_paper_km = [[0.0, 0.0], [0.0, 0.01]]"),
     "formation.slots_paper_km", "[[0.0, 0.0], [0.0, 0.01]]",
     "slots 0 and 1 are 10 m apart, closer than the collision distance 2 safety.collision_radius_m = 40 m"),
    ("delays_beyond_the_timeout", _sub(r"^max_steps = \S+", "max_steps = 1000000"), "delay.max_steps", "1000000",
     "delays up to (1 + d_max) controller.sample_time_s = 500000 s exceed delay.timeout_s = 3 s"),
    ("priority_lag_below_the_delays", _sub(r"^max_steps = \S+", "max_steps = 4"), "controller.priority_lag_steps",
     "3 (the default)", "must be at least 1 + delay.max_steps = 5"),
    ("no_slots", _sub(r"^slots_paper_km = .*", "slots_paper_km = []"), "formation.slots_paper_km", "[]",
     "needs at least one slot"),
    ("empty_signing_key", _after(r"altitude_m = 584", '[mavlink]\nsigning_key = ""'), "mavlink.signing_key", "''",
     "empty signing key"),
    ("table_is_a_number", _after(r"solver = ", "weights = 2"), "controller.weights", "2", "expected a table"),
    ("wind_too_strong", _after(r"altitude_m = 584", "[wind]\nspeed_m_s = 60.0\nfrom_deg = 90.0"), "wind.speed_m_s",
     "60.0", "with the gusts (0 m/s) the slots need airspeeds 90..210 m/s"),
    ("unknown_turbulence", _after(r"altitude_m = 584", '[wind]\nturbulence = "stormy"'), "wind.turbulence",
     "'stormy'", "must be one of"),
    ("turbulence_on_the_kinematic_plant", _after(r"altitude_m = 584", '[wind]\nturbulence = "light"'),
     "wind.turbulence", "'light'", "needs a JSBSim plant"),
    ("negative_gps_noise", _after(r"altitude_m = 584", "[sensors]\ngps_noise_m = -1.0"), "sensors.gps_noise_m",
     "-1.0", "must be finite and >= 0"),
    ("gps_lag_too_long", _after(r"altitude_m = 584", "[sensors]\ngps_lag_ms = 5000"), "sensors.gps_lag_ms",
     "5000", "must not exceed 2 s"),
]


def _value_follows_key(message: str, key: str, value: str) -> bool:
    """``value`` occurs as a whole token somewhere after ``key`` in ``message``."""
    rest = message[message.index(key) + len(key):]
    return re.search(rf"(?<![\w.]){re.escape(value)}(?![\w.])", rest) is not None


def _check_cli(path: pathlib.Path, out: pathlib.Path, capsys) -> str:
    """``formation run`` refuses the file: exit 2, one stderr line, nothing written; returns the line."""
    capsys.readouterr()
    code = main(["run", str(path), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("formation: error: ")
    assert captured.err == lines[0] + "\n"
    assert "Traceback" not in captured.err and "Traceback" not in captured.out
    assert "flying" not in captured.out
    assert not out.exists()
    return lines[0]


@pytest.mark.parametrize("edit, key, value, reason", [c[1:] for c in BAD_CASES], ids=[c[0] for c in BAD_CASES])
def test_bad_scenario_is_refused(tmp_path: pathlib.Path, capsys, edit, key: str, value: str | None, reason: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(edit(ARROW.read_text(encoding="utf-8")), encoding="utf-8")

    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    rest = message[len(f"{path}: "):]           # the path itself must not satisfy the checks below
    assert re.search(rf"(?<![\w.\[]){re.escape(key)}(?![\w\[])", rest), (key, message)
    if value is not None:
        assert _value_follows_key(rest, key, value), (value, message)
    assert rest.startswith(f"{key} {reason}" if value is None else f"{key} = {value}: {reason}"), message

    line = _check_cli(path, tmp_path / "out", capsys)
    assert line == f"formation: error: {message}"


@pytest.mark.parametrize("case, edit", [
    ("horizon_float", _sub(r"^horizon_steps = \S+", "horizon_steps = 2.5")),
    ("seed_bool", _sub(r"^seed = \S+", "seed = true")),
])
def test_integer_keys_ask_for_an_integer(tmp_path: pathlib.Path, case: str, edit) -> None:
    """2.5 and true are refused because they are not integers, and the reason says so."""
    path = tmp_path / "bad.toml"
    path.write_text(edit(ARROW.read_text(encoding="utf-8")), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    rest = str(info.value)[len(f"{path}: "):]   # the test's own tmp_path may contain the word
    assert "integer" in rest, rest


def _refusal_reason(path: pathlib.Path) -> tuple[str, str]:
    """load_scenario's one-line message for ``path`` and its part after the path."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    return message, message[len(f"{path}: "):]


def test_invalid_toml_is_refused(tmp_path: pathlib.Path, capsys) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(_sub(r"^seed = \S+", "seed = = 1")(ARROW.read_text(encoding="utf-8")), encoding="utf-8")
    message, reason = _refusal_reason(path)
    assert "TOML" in reason
    assert "line 6" in reason                  # where the mistake is
    assert _check_cli(path, tmp_path / "out", capsys) == f"formation: error: {message}"


def test_file_that_is_not_utf8_is_refused(tmp_path: pathlib.Path, capsys) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(ARROW.read_bytes().replace(b'name = "paper_arrow"', b'name = "caf\xe9"'))
    message, reason = _refusal_reason(path)
    assert "UTF-8" in reason
    assert _check_cli(path, tmp_path / "out", capsys) == f"formation: error: {message}"


def test_missing_file_is_refused(tmp_path: pathlib.Path, capsys) -> None:
    path = tmp_path / "does_not_exist.toml"
    message, reason = _refusal_reason(path)
    assert "No such file" in reason
    assert _check_cli(path, tmp_path / "out", capsys) == f"formation: error: {message}"


def test_edited_copy_of_a_good_file_still_loads(tmp_path: pathlib.Path) -> None:
    """The edits above are the only mistakes: an untouched copy in tmp_path loads."""
    path = tmp_path / "copy.toml"
    path.write_text(ARROW.read_text(encoding="utf-8"), encoding="utf-8")
    assert load_scenario(path).vehicles == 5


def test_given_start_states_replace_the_random_draws():
    s = load_scenario(TEST_DATA / "head_on.toml")
    x0 = initial_states(s, seed=123)
    assert x0.shape == (2, 5)
    assert x0[1, :2].tolist() == [30.0, 7000.0] and x0[1, 2] == pytest.approx(-math.pi / 2) and x0[1, 3] == 150.0


@pytest.mark.parametrize("name, count, shape", [("arrow20", 20, "arrow"), ("grid50", 50, "grid")])
def test_generated_formations_start_behind_their_own_slots(name, count, shape):
    s = load_scenario(name)
    assert s.vehicles == count and s.nmpc.max_neighbours == 8
    x0 = initial_states(s, seed=3)
    ref = s.reference.at(0.0)
    forward = np.array([math.cos(ref.psi_rad), math.sin(ref.psi_rad)])
    right = np.array([-forward[1], forward[0]])
    for v in range(count):
        slot = s.mission(v).slot_track(np.array([0.0]))[0, :2]
        behind, side = (slot - x0[v, :2]) @ forward, (x0[v, :2] - slot) @ right
        assert 2000.0 <= behind <= 3000.0 and abs(side) <= 200.0
    gaps = np.linalg.norm(x0[:, None, :2] - x0[None, :, :2], axis=2) + np.eye(count) * 1e9
    assert gaps.min() >= s.start.min_separation_m


def test_a_file_nested_too_deeply_is_refused_in_one_line(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text(ARROW.read_text(encoding="utf-8") + "\nnested = " + "[" * 1000 + "]" * 1000 + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"nested too deeply"):
        load_scenario(path)


def test_delay_max_on_the_command_line_moves_the_common_stamp_back():
    s = load_scenario(ARROW).with_overrides(delay_max_steps=4)
    assert s.delay_max_steps == 4 and s.nmpc.priority_lag_steps == 5


def test_wind_and_sensors_tables_are_read_in_their_units(tmp_path):
    text = ARROW.read_text(encoding="utf-8").replace('plant = "kinematic"', 'plant = "jsbsim"')
    text += ('\n[wind]\nspeed_m_s = 10.0\nfrom_deg = 270.0\ngust_m_s = 3.0\nturbulence = "moderate"\n'
             "[sensors]\ngps_rate_hz = 5.0\ngps_lag_ms = 200\ngps_noise_m = 1.0\nattitude_noise_deg = 0.5\n")
    path = tmp_path / "windy.toml"
    path.write_text(text, encoding="utf-8")
    s = load_scenario(path)
    assert (s.wind.speed_m_s, s.wind.from_deg, s.wind.gust_m_s, s.wind.turbulence) == (10.0, 270.0, 3.0, "moderate")
    np.testing.assert_allclose(s.wind.steady_ne, [0.0, 10.0], atol=1e-12)  # from the west: blows east
    assert s.sensors.gps_lag_s == pytest.approx(0.2)
    assert s.sensors.attitude_noise_rad == pytest.approx(math.radians(0.5))
    assert load_scenario(ARROW).wind.still and load_scenario(ARROW).sensors.ideal


@pytest.mark.parametrize("text, ok", [("10@270", True), ("0@0", True), ("10", False), ("a@b", False),
                                      ("-3@90", False), ("nan@0", False)])
def test_wind_option_is_speed_at_from(text, ok):
    from formation.cli.output import parse_wind

    if ok:
        speed, from_deg = parse_wind(text)
        assert load_scenario(ARROW).with_overrides(wind=(speed, from_deg)).wind.speed_m_s == speed
    else:
        with pytest.raises(ScenarioError, match="SPEED@FROM"):
            parse_wind(text)
