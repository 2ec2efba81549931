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


@needs_cc
@pytest.mark.parametrize("duration", [0.05, 0.013])
def test_repeats_are_the_chained_calls_bit_for_bit(native, duration):
    """``repeats`` frames in one call: the path of as many calls, each from the last state of the one before."""
    rng = np.random.default_rng(5)
    params = KinematicPlantParams()
    states, commands = _fleet(rng, 4)
    chained, x = [states[None]], states
    for _ in range(7):
        piece = native.propagate_many(x, commands, duration, params)
        chained.append(piece[1:])
        x = piece[-1]
    assert np.array_equal(native.propagate_many(states, commands, duration, params, repeats=7), np.concatenate(chained))
    with pytest.raises(ValueError, match="repeats"):
        native.propagate_many(states, commands, duration, params, repeats=0)


@pytest.mark.parametrize("compiled", [pytest.param(True, marks=needs_cc), False])
@pytest.mark.parametrize("wind", [None, Wind(speed_m_s=12.0, from_deg=250.0, gust_m_s=4.0)])
def test_frames_ahead_flies_as_frame_by_frame(native, compiled, wind):
    """A lockstep period flown ahead (``FramesAhead``): the same positions, state, clock and bookkeeping altitude as
    frame after frame, also when the command changes within the period (integrated again from there) and in gusts
    (frame by frame after all)."""
    from sim.fleet import FramesAhead

    params = KinematicPlantParams()
    start = np.array([100.0, -50.0, 0.3, 150.0, 0.1])
    commands = [(160.0, 0.2)] * 4 + [(140.0, -0.3)] * 3 + [(140.0, -0.3)] * 3  # one change, at the fifth frame
    ahead = KinematicAircraft(start, params, altitude_m=1000.0, wind=wind or Wind())
    alone = KinematicAircraft(start, params, altitude_m=1000.0, wind=wind or Wind())
    flier = FramesAhead(ahead, 0.05, len(commands), native if compiled else None)
    for k, (v, roll) in enumerate(commands):
        for a in (ahead, alone):
            a.set_altitude(1000.0 + 50.0 * k)
        got = flier.advance(v, roll)
        want = alone.advance_positions(np.array([v, roll]), 0.05)
        assert np.array_equal(got, want)
        assert np.array_equal(ahead.state, alone.state)
        assert (ahead.time_s, ahead.altitude_m) == (alone.time_s, alone.altitude_m)
        assert ahead.snapshot() == alone.snapshot()
    with pytest.raises(ValueError, match="every frame"):
        flier.advance(140.0, -0.3)
