"""The sensors behind an autopilot: GPS rate, lag and noise statistics; seeded; the wind estimate."""

import math
from dataclasses import replace

import numpy as np
import pytest

from mission.sensors import SensorParams
from mission.wind import Wind, WindEstimator
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams
from sim.sensors import SensorModel, fix_of
from sim.snapshot import AircraftSnapshot


def _truth(t: float, v_east: float = 150.0) -> AircraftSnapshot:
    """An aircraft flying east at ``v_east`` from the origin at t = 0."""
    return AircraftSnapshot(north_m=0.0, east_m=v_east * t, altitude_m=100.0, roll_rad=0.0, pitch_rad=0.0,
                            yaw_rad=math.pi / 2, roll_rate_rad_s=0.0, pitch_rate_rad_s=0.0, yaw_rate_rad_s=0.0,
                            airspeed_m_s=v_east, velocity_north_m_s=0.0, velocity_east_m_s=v_east,
                            velocity_down_m_s=0.0, throttle=0.5)


def test_ideal_sensors_pass_the_truth_through():
    model = SensorModel(SensorParams(), seed=1)
    truth = _truth(3.0)
    sensed = model.observe(3.0, truth)
    assert sensed.snapshot is truth and sensed.fix.time_s == 3.0


def test_gps_fix_arrives_lag_late_at_its_rate_and_is_dead_reckoned():
    """5 Hz, 200 ms: at t the newest fix was taken at the last 0.2 s mark no later than t - 0.2."""
    model = SensorModel(SensorParams(gps_rate_hz=5.0, gps_lag_s=0.2), seed=1)
    for k in range(0, 200):
        t = 0.05 * k
        sensed = model.observe(t, _truth(t))
        if t < 0.2 - 1e-9:
            assert sensed.fix is None
            continue
        expected_fix_time = math.floor((t - 0.2) / 0.2 + 1e-9) * 0.2
        assert sensed.fix.time_s == pytest.approx(expected_fix_time)
        assert sensed.fix.east_m == pytest.approx(150.0 * expected_fix_time)  # the position of its own instant
        assert sensed.snapshot.east_m == pytest.approx(150.0 * t)  # dead-reckoned to now: exact in straight flight


def test_gps_noise_statistics_and_seed():
    params = SensorParams(gps_rate_hz=10.0, gps_noise_m=1.0, gps_velocity_noise_m_s=0.2, airspeed_noise_m_s=0.5,
                          attitude_noise_rad=math.radians(0.5))
    model = SensorModel(params, seed=7)
    fixes, airspeeds, rolls = {}, [], []
    for k in range(20000):
        t = 0.1 * k
        sensed = model.observe(t, _truth(t))
        fixes[round(sensed.fix.time_s, 3)] = sensed.fix
        airspeeds.append(sensed.snapshot.airspeed_m_s)
        rolls.append(sensed.snapshot.roll_rad)
    errors = np.array([[f.north_m, f.east_m - 150.0 * f.time_s, f.velocity_east_m_s - 150.0] for f in fixes.values()])
    assert len(errors) == 20000
    assert errors[:, 0].std() == pytest.approx(1.0, rel=0.03) and abs(errors[:, 0].mean()) < 0.03
    assert errors[:, 1].std() == pytest.approx(1.0, rel=0.03)
    assert errors[:, 2].std() == pytest.approx(0.2, rel=0.03)
    assert np.std(airspeeds) == pytest.approx(0.5, rel=0.03) and np.mean(airspeeds) == pytest.approx(150.0, abs=0.02)
    assert np.std(rolls) == pytest.approx(math.radians(0.5), rel=0.03)


def test_same_seed_same_readings_other_seed_other_readings():
    params = SensorParams(gps_rate_hz=5.0, gps_lag_s=0.1, gps_noise_m=1.0, airspeed_noise_m_s=1.0)
    runs = []
    for seed in (3, 3, 4):
        model = SensorModel(params, seed)
        runs.append([model.observe(0.05 * k, _truth(0.05 * k)) for k in range(100)])
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


@pytest.mark.parametrize("speed,from_deg", [(10.0, 0.0), (15.0, 135.0)])
def test_wind_estimate_converges_within_1_m_s_with_noisy_sensors(speed, from_deg):
    """A kinematic aircraft circling in a steady wind, sensed with noise: the estimate is within 1 m/s in 60 s."""
    wind = Wind(speed, from_deg)
    aircraft = KinematicAircraft(np.array([0.0, 0.0, 0.0, 150.0, math.radians(15)]), KinematicPlantParams(), 100.0, wind)
    model = SensorModel(SensorParams(gps_rate_hz=5.0, gps_lag_s=0.2, gps_noise_m=1.0, gps_velocity_noise_m_s=0.3,
                                     airspeed_noise_m_s=1.0, attitude_noise_rad=math.radians(0.5)), seed=2)
    estimator = WindEstimator()
    for k in range(1200):
        t = 0.05 * k
        nav = model.observe(t, aircraft.snapshot()).snapshot
        estimate = estimator.update(t, (nav.velocity_north_m_s, nav.velocity_east_m_s), nav.airspeed_m_s, nav.yaw_rad)
        aircraft.advance(np.array([150.0, math.radians(15)]), 0.05)
    assert np.hypot(*(estimate - wind.steady_ne)) < 1.0


def test_sensor_params_refuse_nonsense():
    with pytest.raises(ValueError, match="gps_noise_m"):
        SensorParams(gps_noise_m=-1.0)
    with pytest.raises(ValueError, match="gps_rate_hz"):
        SensorParams(gps_rate_hz=0.01)
    assert SensorParams().ideal and not replace(SensorParams(), gps_lag_s=0.1).ideal


def test_navigation_solution_keeps_up_with_a_turning_aircraft_despite_the_lag():
    """A 30 deg banked turn in wind, GPS 5 Hz 200 ms late: the carried-forward position stays within 1.5 m of the
    truth (held, it would lag 30-60 m behind at 150 m/s), the velocity within 1 m/s."""
    aircraft = KinematicAircraft(np.array([0.0, 0.0, 0.0, 150.0, math.radians(30)]), KinematicPlantParams(), 100.0,
                                 Wind(10.0, 45.0))
    model = SensorModel(SensorParams(gps_rate_hz=5.0, gps_lag_s=0.2), seed=1)
    worst_m, worst_m_s = 0.0, 0.0
    for k in range(600):
        t = 0.05 * k
        truth = aircraft.snapshot()
        nav = model.observe(t, truth).snapshot
        if t >= 1.0:
            worst_m = max(worst_m, math.hypot(nav.north_m - truth.north_m, nav.east_m - truth.east_m))
            worst_m_s = max(worst_m_s, math.hypot(nav.velocity_north_m_s - truth.velocity_north_m_s,
                                                  nav.velocity_east_m_s - truth.velocity_east_m_s))
        aircraft.advance(np.array([150.0, math.radians(30)]), 0.05)
    assert worst_m < 1.5 and worst_m_s < 1.0, (worst_m, worst_m_s)


def test_a_shorter_lag_set_in_flight_takes_effect_at_once():
    """SIM_GPS_LAG_MS 1000 -> 0 at 5 s: the fixes still pending do not hold back the new, prompt ones."""
    model = SensorModel(SensorParams(gps_rate_hz=10.0, gps_lag_s=1.0), seed=1)
    for k in range(101):
        model.observe(0.05 * k, _truth(0.05 * k))
    model.params = replace(model.params, gps_lag_s=0.0)
    sensed = model.observe(5.1, _truth(5.1))
    assert sensed.fix.time_s == pytest.approx(5.1)


def test_a_setting_error_crosses_a_process_boundary_whole():
    import pickle

    from mission.setting_error import SettingError

    error = SettingError("SensorParams", "gps_rate_hz", 0.05, "must be 0 (ideal) or within [0.1, {0}]", ("max",))
    again = pickle.loads(pickle.dumps(error))
    assert str(again) == str(error) and again.field == "gps_rate_hz" and again.refs == ("max",)


def test_the_estimate_fuses_each_fix_once_and_the_wind_message_says_where_it_blows_from():
    from bridge.vehicle import SimulatedPlane, VehicleLimits
    from mavlink.dialect import new_codec
    from mission.geodetic import GeodeticOrigin

    estimator = WindEstimator(time_constant_s=10.0)
    model = SensorModel(SensorParams(gps_rate_hz=5.0), seed=1)
    truth = _truth(0.0)
    drifting = truth._replace(velocity_north_m_s=-10.0)  # 10 m/s from the north, flying east at 150 m/s airspeed
    first = estimator.fuse_fix(model.observe(0.0, drifting).fix)
    again = estimator.fuse_fix(model.observe(0.05, drifting).fix)  # the same fix (5 Hz): nothing new
    assert first == pytest.approx([-10.0, 0.0], abs=1e-9) and again == pytest.approx(first)
    plane = SimulatedPlane(1, new_codec(1, 1), GeodeticOrigin(-35.36, 149.17, 584.0),
                           VehicleLimits(95.0, 205.0, 35.0, 300.0, 6000.0), drifting)
    plane.telemetry(0.0, drifting)
    wind = plane.wind_message()
    assert wind.direction == pytest.approx(0.0, abs=0.01) and wind.speed == pytest.approx(10.0, abs=0.01)


def test_the_air_velocity_with_no_sideslip_lies_in_the_tilted_body_plane():
    """Level and wings level: the airspeed along the heading, bit for bit. In an 18 deg bank at 2.74 deg of pitch
    (the JSBSim A-4 in the paper's turn, level flight) the path points alpha sin(bank) = 0.88 deg off the heading,
    alpha = atan(tan(pitch) / cos(bank)), and the speed is the airspeed."""
    from mission.wind import air_velocity_ne

    assert air_velocity_ne(150.0, 0.7) == (150.0 * math.cos(0.7), 150.0 * math.sin(0.7))
    bank, pitch, heading = math.radians(18.0), math.radians(2.74), math.radians(90.0)
    n, e = air_velocity_ne(150.0, heading, bank, pitch, 0.0)
    alpha = math.atan(math.tan(pitch) / math.cos(bank))
    assert math.hypot(n, e) == pytest.approx(150.0, rel=1e-12)  # level flight: all of it horizontal
    off = math.degrees(math.atan2(e, n) - heading)
    assert off == pytest.approx(-math.degrees(alpha * math.sin(bank)), abs=0.01)  # to the left of a right bank's nose
    assert abs(off) == pytest.approx(0.88, abs=0.02)


@pytest.mark.jsbsim
@pytest.mark.slow
def test_in_a_jsbsim_turn_in_still_air_the_estimate_stays_near_zero():
    """The A-4 in an 18 deg banked turn, still air: before, the airspeed along the heading read 1.9 m/s of wind."""
    from mission.geodetic import GeodeticOrigin
    from sim.airframes import DEFAULT_AIRFRAME, get_airframe
    from sim.jsbsim_plant import JsbsimAircraft, JsbsimPlantParams

    plane = JsbsimAircraft(np.array([0.0, 0.0, math.pi / 2, 150.0, 0.0]), JsbsimPlantParams(
        get_airframe(DEFAULT_AIRFRAME), GeodeticOrigin(-35.363261, 149.165230, 584.0), 3000.0))
    estimator = WindEstimator()
    for k in range(120):
        plane.advance(np.array([150.0, math.radians(18.0)]), 0.5)
        estimator.fuse_fix(fix_of(0.5 * (k + 1), plane.snapshot()))
    assert np.hypot(*estimator.estimate_ne) < 0.3
