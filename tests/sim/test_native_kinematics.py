"""The kinematic plant's RK4 in C (sim.native_kinematics): numpy's numbers bit for bit, or numpy itself."""

import numpy as np
import pytest

from mission.wind import Wind
from native.c_compiler import CachedCCompiler, find_c_compiler
from sim.fleet import advance_positions_together
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams, propagate, propagate_many
from sim.native_kinematics import NativeKinematics

needs_cc = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler here ($CC, cc or the ziglang package)")


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    loaded = NativeKinematics.load(CachedCCompiler(folder=tmp_path_factory.mktemp("cc"), quiet=True))
    assert loaded is not None
    return loaded


def _fleet(rng, n):
    states = np.column_stack([rng.uniform(-5e3, 5e3, (n, 2)), rng.uniform(-4, 4, n), rng.uniform(100, 200, n),
                              rng.uniform(-0.5, 0.5, n)])
    commands = np.column_stack([rng.uniform(100, 200, n), rng.uniform(-0.5, 0.5, n)])
    return states, commands


@needs_cc
@pytest.mark.parametrize("wind", [None, Wind(speed_m_s=12.0, from_deg=250.0)])
def test_the_compiled_fleet_gives_numpys_bits(native, wind):
    rng = np.random.default_rng(11)
    params = KinematicPlantParams()
    for n in (1, 3, 20):
        states, commands = _fleet(rng, n)
        for duration in (0.5, 0.05, 0.013):
            c_path = native.propagate_many(states, commands, duration, params, wind)
            assert np.array_equal(c_path, propagate_many(states, commands, duration, params, wind))
            one = propagate(states[0], commands[0], duration, params, wind)
            assert np.array_equal(c_path[:, 0], one)


@needs_cc
def test_gusts_are_left_to_numpy_and_the_fleet_flies_the_same(native):
    params = KinematicPlantParams()
    gusty = Wind(speed_m_s=5.0, from_deg=90.0, gust_m_s=3.0, gust_period_s=7.0)
    assert native.propagate_many(np.zeros((2, 5)) + [0, 0, 0, 150, 0], np.zeros((2, 2)) + 150, 0.5, params, gusty) is None
    rng = np.random.default_rng(2)
    states, commands = _fleet(rng, 4)
    plain = [KinematicAircraft(s, params) for s in states]
    fast = [KinematicAircraft(s, params) for s in states]
    for _ in range(5):
        a = advance_positions_together(plain, commands, 0.5)
        b = advance_positions_together(fast, commands, 0.5, native)
        assert np.array_equal(a, b)
    assert all(np.array_equal(p.state, f.state) and p.time_s == f.time_s for p, f in zip(plain, fast))
    with pytest.raises(ValueError, match="commands"):
        native.propagate_many(states, commands[:2], 0.5, params)


def test_without_a_compiler_there_is_no_native_integrator(tmp_path):
    assert NativeKinematics.load(CachedCCompiler(command=[], folder=tmp_path)) is None
