"""The NLP compiled to C (native.c_compiler, controller.native): the same flight bit for bit, built once, never fatal."""

import subprocess
import sys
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
from tests.paths import ROOT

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


_BUILD = (
    "import sys\n"
    "from native.c_compiler import CachedCCompiler\n"
    "from controller import FormationNmpc, ProblemCache\n"
    "from tests.native.test_c_compiler import _mission\n"
    "from controller.settings import NmpcSettings\n"
    "nmpc = FormationNmpc(NmpcSettings(max_neighbours=int(sys.argv[2])), _mission(),\n"
    "                     ProblemCache(CachedCCompiler(folder=sys.argv[1])))\n"
    "print(nmpc.library)\n"
)


def _build_in_processes(folder, max_neighbours: int, count: int) -> list[tuple[str, str]]:
    """(library path, stderr) of ``count`` agents-like processes building one problem at once into ``folder``."""
    procs = [subprocess.Popen([sys.executable, "-c", _BUILD, str(folder), str(max_neighbours)], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(count)]
    out = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in out]
    return [(o.strip().splitlines()[-1], e) for o, e in out]


@needs_cc
@pytest.mark.slow
def test_a_library_is_built_once_and_found_again(tmp_path):
    """Two processes starting together (as agents do): one compiles, the other waits on the lock and loads it."""
    first = _build_in_processes(tmp_path, 1, 2)
    assert first[0][0] == first[1][0] and first[0][0].startswith(str(tmp_path))
    assert sum(e.count("compiling formation_nlp") for _, e in first) == 1
    again = _build_in_processes(tmp_path, 1, 1)
    assert again[0][0] == first[0][0] and "compiling" not in again[0][1]  # from the cache
    other = _build_in_processes(tmp_path, 2, 1)
    assert other[0][0] != first[0][0] and "compiling formation_nlp" in other[0][1]  # another problem, another one
    assert len(list(tmp_path.glob("*.so"))) == 2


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


def test_a_hint_recalls_only_a_key_it_was_paired_with_and_a_kept_library(tmp_path):
    compiler = CachedCCompiler(command=["cc"], folder=tmp_path, quiet=True)
    assert compiler.recall("lib", "h1") is None  # never paired
    compiler.note("lib", "h1", "key-1")
    assert compiler.recall("lib", "h1") is None  # paired, but no library of that key is kept
    library = compiler._library("lib", "key-1")
    library.write_bytes(b"")
    assert compiler.recall("lib", "h1") == str(library)
    assert compiler.recall("lib", "h2") is None
    assert CachedCCompiler(command=["clang"], folder=tmp_path).recall("lib", "h1") is None  # another compiler's
    assert CachedCCompiler(command=[], folder=tmp_path).recall("lib", "h1") is None


def test_the_hint_follows_every_input_of_the_build():
    from controller.native import problem_hint

    base = (NmpcSettings(max_neighbours=2), 2, np.array([150.0, 0.0]), np.array([50.0, 0.5]), np.array([10.0, 0.1]))
    hint = problem_hint(*base)
    assert problem_hint(*base) == hint
    assert problem_hint(NmpcSettings(max_neighbours=3), *base[1:]) != hint
    assert problem_hint(base[0], 1, *base[2:]) != hint
    assert problem_hint(*base[:2], np.array([150.0, 1e-12]), *base[3:]) != hint
    assert problem_hint(*base[:4], np.array([10.0, 0.1], dtype=np.float32)) != hint


@needs_cc
@pytest.mark.slow
def test_a_recalled_library_is_loaded_without_building_the_nlp(tmp_path, monkeypatch):
    """The second process of a machine (a new compiler object on the same cache) loads the library by the hint: no
    graph built, no key computed, and the same flight bit for bit."""
    import controller.problem as problem

    settings = NmpcSettings(max_neighbours=2)
    built, first = _flight(settings, ProblemCache(CachedCCompiler(folder=tmp_path, quiet=True)), steps=10)

    def refuse(*args, **kwargs):
        raise AssertionError("the NLP was built again")

    monkeypatch.setattr(problem, "fingerprint", refuse)
    monkeypatch.setattr(problem, "_rollout_states", refuse)
    recalled, second = _flight(settings, ProblemCache(CachedCCompiler(folder=tmp_path, quiet=True)), steps=10)
    assert second.library == first.library
    for a, b in zip(built, recalled):
        assert np.array_equal(a.command, b.command)
        assert np.array_equal(a.predicted_states, b.predicted_states)
