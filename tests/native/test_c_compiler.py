"""The NLP compiled to C (native.c_compiler, controller.native): the same flight bit for bit, built once, never fatal."""

import threading
import warnings

import numpy as np
import pytest

from controller import FormationNmpc, ProblemCache
from controller.neighbours import NeighbourPrediction
from controller.settings import NmpcSettings
from controller.vehicle_mission import VehicleMission
from mission.geometry import SlotOffset
from mission.obstacles import Obstacle
from mission.reference import ReferenceTrajectory, TurnSegment
from native.c_compiler import CachedCCompiler, find_c_compiler
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

needs_cc = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler here ($CC, cc or the ziglang package)")


def _mission() -> VehicleMission:
    ref = ReferenceTrajectory(0.0, 0.0, 0.0, 150.0, (TurnSegment(10.0, 25.0, 0.035),), 0.035)
    return VehicleMission(0, SlotOffset(250.0, 144.0), ref, (Obstacle(2500.0, 300.0, 400.0), Obstacle(6000.0, 0.0, 300.0)))


def _neighbours(t, x):
    """Two neighbours alongside with smaller errors: the UAV yields to both, and the look-ahead is on."""
    out = []
    for vid, right in ((1, 260.0), (2, -260.0)):
        p0 = np.array([x[0] + 100.0, x[1] + right])
        positions = np.array([p0 + [75.0 * k, 0.0] for k in range(6)])
        out.append(NeighbourPrediction(vid, t, 0.5, positions, 1.0, False))
    return out


def _flight(settings: NmpcSettings, problems: ProblemCache | None, steps: int = 40) -> list:
    nmpc = FormationNmpc(settings, _mission(), problems)
    plane = KinematicAircraft(np.array([-1500.0, 400.0, 0.3, 150.0, 0.0]), KinematicPlantParams())
    out = []
    for k in range(steps):
        result = nmpc.step(0.5 * k, plane.state.copy(), _neighbours(0.5 * k, plane.state))
        out.append(result)
        plane.advance(result.command, 0.5)
    return out, nmpc


@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize("solver", ["sqpmethod", "ipopt"])
def test_the_compiled_nlp_flies_the_same_bits(tmp_path, solver):
    settings = NmpcSettings(solver=solver, max_neighbours=2)
    interpreted, plain = _flight(settings, None)
    compiled, fast = _flight(settings, ProblemCache(CachedCCompiler(folder=tmp_path, quiet=True)))
    assert plain.library is None and fast.library is not None and fast.library.startswith(str(tmp_path))
    assert any(r.yielding_to for r in interpreted) and any(r.avoiding_obstacle for r in interpreted)
    for a, b in zip(interpreted, compiled):
        assert np.array_equal(a.command, b.command)
        assert np.array_equal(a.predicted_states, b.predicted_states)
        assert (a.status, a.iterations, a.yielding_to) == (b.status, b.iterations, b.yielding_to)


@needs_cc
@pytest.mark.slow
def test_a_library_is_built_once_and_found_again(tmp_path):
    settings = NmpcSettings(max_neighbours=1)
    built = []
    compiler = CachedCCompiler(folder=tmp_path, quiet=True)

    def counting(name, key, sources):
        return compiler(name, key, lambda: built.append(key) or sources())

    threads = [threading.Thread(target=lambda: FormationNmpc(settings, _mission(), ProblemCache(counting)))
               for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    again = FormationNmpc(settings, _mission(), ProblemCache(counting))
    assert len(built) == 1  # two at once: one compiled, the other waited for it; then from the cache
    assert again.library is not None and len(list(tmp_path.glob("*.so"))) == 1
    other = FormationNmpc(NmpcSettings(max_neighbours=2), _mission(), ProblemCache(counting))
    assert len(built) == 2 and other.library != again.library  # another problem, another library


def test_a_compiler_that_fails_leaves_the_nlp_interpreted(tmp_path):
    failing = CachedCCompiler(command=["false"], folder=tmp_path, quiet=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        nmpc = FormationNmpc(NmpcSettings(max_neighbours=0), _mission(), ProblemCache(failing))
    assert nmpc.library is None
    assert any("is not compiled" in str(w.message) for w in caught)
    assert nmpc.step(0.0, np.array([-1500.0, 400.0, 0.3, 150.0, 0.0])).ok
    assert not list(tmp_path.glob("*.so"))


def test_no_compiler_and_compiled_false_stay_interpreted(tmp_path):
    asked = []
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0, compiled=False), _mission(),
                         ProblemCache(lambda *a: asked.append(a)))
    assert nmpc.library is None and not asked
    nmpc = FormationNmpc(NmpcSettings(max_neighbours=0, solver="uno"), _mission(), ProblemCache(lambda *a: asked.append(a)))
    assert nmpc.library is None and not asked  # uno cannot load a compiled NLP
    assert CachedCCompiler(command=[], folder=tmp_path)("x", "k", dict) is None
