"""The package's public API: the README example runs and obeys the physics and Table 1; the API is explicit and light."""

import math
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import controller
from controller import FormationNmpc, NmpcSettings
from tests.paths import ROOT

EXAMPLE = Path(__file__).with_name("readme_example.py")
TOL = 1e-9


def test_the_readme_shows_this_example_as_it_is():
    """The README's ```python block under "The controller as a library" is this file, line for line."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## The controller as a library"):]
    block = section[section.index("```python\n") + len("```python\n"):section.index("\n```", section.index("```python"))]
    assert block.strip() == EXAMPLE.read_text(encoding="utf-8").strip()


@pytest.fixture(scope="module")
def example():
    return runpy.run_path(str(EXAMPLE), run_name="readme_example")


def test_readme_example_solves_and_reports(example, capsys):
    runpy.run_path(str(EXAMPLE), run_name="readme_example")
    assert capsys.readouterr().out == "Solve_Succeeded: airspeed 160.0 m/s, roll 0.0 deg\n"
    step = example["step"]
    assert step.ok and step.status == "Solve_Succeeded"
    assert not step.avoiding_obstacle and not step.avoiding_collision and step.yielding_to == ()


def test_readme_example_slot_geometry(example):
    step, state = example["step"], example["state"]
    # eastbound reference at the origin: the slot 250 m right (south) and 144 m ahead (east)
    np.testing.assert_allclose(step.desired_ne, [-250.0, 144.0], atol=1e-9)
    assert step.distance_error_m == pytest.approx(1000.0, abs=1e-9)  # 1 km straight behind it
    np.testing.assert_array_equal(step.predicted_states[0], state.as_array())


def test_readme_example_commands_respect_table_1(example):
    step, nmpc = example["step"], example["nmpc"]
    lim = nmpc.settings.limits
    plan = step.planned_commands
    assert plan.shape == (5, 2)
    assert np.all(plan[:, 0] >= lim.speed_min_m_s - TOL) and np.all(plan[:, 0] <= lim.speed_max_m_s + TOL)
    assert np.all(np.abs(plan[:, 1]) <= lim.roll_max_rad + TOL)
    held = np.array([150.0, 0.0])  # the state's speed and roll: the command in force before the first step
    steps = np.abs(np.diff(np.vstack([held, plan]), axis=0))
    assert np.all(steps[:, 0] <= 10.0 + TOL)  # 20 m/s^2 * 0.5 s
    assert np.all(steps[:, 1] <= math.radians(10.0) + TOL)  # 20 deg/s * 0.5 s
    assert (step.airspeed_cmd_m_s, step.roll_cmd_rad) == (float(step.command[0]), float(step.command[1]))


def test_readme_example_catches_up_straight(example):
    step = example["step"]
    # behind its slot on the slot's own track: speed up as fast as Table 1 allows, and do not turn
    assert step.airspeed_cmd_m_s == pytest.approx(160.0, abs=1e-6)
    np.testing.assert_allclose(step.planned_commands[:, 0], [160.0, 170.0, 180.0, 190.0, 200.0], atol=1e-6)
    np.testing.assert_allclose(step.planned_commands[:, 1], 0.0, atol=1e-9)
    predicted = step.predicted_states
    np.testing.assert_allclose(predicted[:, 0], -250.0, atol=1e-6)  # stays on the track line
    assert np.all(np.diff(predicted[:, 1]) > 0.5 * 150.0)  # eastward, faster than it started
    assert np.all(np.diff(predicted[:, 3]) > 0)  # airspeed follows the command up (first order, alpha_v)


def test_vehicle_state_and_vector_give_identical_steps(example):
    state = example["state"]
    by_name = FormationNmpc(NmpcSettings(), example["mission"])
    by_vector = FormationNmpc(NmpcSettings(), example["mission"])
    np.testing.assert_array_equal(by_name.initial_command(state), by_vector.initial_command(list(state.as_array())))
    for t in (0.0, 0.5):
        a = by_name.step(t, state)
        b = by_vector.step(t, list(state.as_array()))
        np.testing.assert_array_equal(a.command, b.command)
        np.testing.assert_array_equal(a.predicted_states, b.predicted_states)
        np.testing.assert_array_equal(a.planned_commands, b.planned_commands)


def test_public_names_are_explicit_and_re_exported():
    wanted = {"FormationNmpc", "NmpcSettings", "VehicleMission", "VehicleState", "NmpcStep", "NeighbourPrediction",
              "CommandLimits", "CostWeights", "SafetySettings"}
    assert wanted <= set(controller.__all__)
    assert len(controller.__all__) == len(set(controller.__all__))
    for name in controller.__all__:
        obj = getattr(controller, name)
        assert obj.__module__.startswith("controller."), name  # defined in a module, re-exported here
        assert obj.__doc__, name


def test_importing_controller_loads_only_stdlib_numpy_casadi_and_mission():
    code = (
        "import sys\n"
        "before = set(sys.modules)\n"
        "import controller\n"
        "new = {m.split('.')[0] for m in set(sys.modules) - before}\n"
        "print(sorted(new - set(sys.stdlib_module_names)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    loaded = set(eval(out))
    # swig_runtime_data<N> is the type table casadi's SWIG bindings register (part of casadi)
    loaded = {m for m in loaded if not m.startswith("swig_runtime_data")}
    assert loaded <= {"controller", "numpy", "casadi", "mission"}


def test_a_bad_state_vector_is_refused_before_solving(example):
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), example["mission"])
    with pytest.raises(ValueError, match="5 finite numbers"):
        nmpc.step(0.0, [0.0, 0.0, 0.0, float("nan"), 0.0])
    with pytest.raises(ValueError, match="5 finite numbers"):
        nmpc.step(0.0, [0.0, 0.0, 0.0, 150.0])
    assert nmpc.solves == 0 and nmpc.last_command is None
