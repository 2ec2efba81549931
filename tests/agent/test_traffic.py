"""ADS-B traffic: the bridge reports the other aircraft; an agent flies stand-ins for neighbours gone silent."""

import math

import numpy as np

from agent.reach import far_neighbours
from agent.traffic import TRAFFIC_INTERVAL_S, TrafficTable, stand_in_delay_s
from bridge.vehicle import SimulatedPlane, VehicleLimits
from controller.encounters import EncounterRules
from controller.neighbours import NeighbourPrediction
from controller.settings import NmpcSettings
from mavlink.dialect import mavlink, new_codec
from mission.geodetic import GeodeticOrigin
from sim.snapshot import AircraftSnapshot

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)


def _snap(north, east, v_n, v_e):
    return AircraftSnapshot(north_m=north, east_m=east, altitude_m=3000.0, roll_rad=0.0, pitch_rad=0.0,
                            yaw_rad=math.atan2(v_e, v_n) % (2 * math.pi), roll_rate_rad_s=0.0, pitch_rate_rad_s=0.0,
                            yaw_rate_rad_s=0.0, airspeed_m_s=math.hypot(v_n, v_e), velocity_north_m_s=v_n,
                            velocity_east_m_s=v_e, velocity_down_m_s=0.0, throttle=0.5)


def _traffic_from_a_plane():
    plane = SimulatedPlane(1, new_codec(1, 1), ORIGIN, VehicleLimits(95, 205, 35, 300, 6000), _snap(0, 0, 0, 150))
    plane.streams.set_interval(mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE, 0.5, 0.0)
    plane.traffic = [(2, _snap(1000.0, 2000.0, 100.0, -120.0)), (3, _snap(-500.0, 300.0, 0.0, 150.0))]
    out = plane.telemetry(0.0, _snap(0, 0, 0, 150))
    decoder = new_codec(255, 190)
    return [decoder.parse_buffer(m.pack(new_codec(1, 1)))[0] for m in out if m.get_type() == "ADSB_VEHICLE"]


def test_the_bridge_reports_the_other_aircraft_and_the_agent_reads_them_back():
    reports = _traffic_from_a_plane()
    assert [m.ICAO_address for m in reports] == [2, 3]
    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    assert all(table.take(m, 10.0) for m in reports)
    heard = [NeighbourPrediction(1, 9.5, 0.5, np.zeros((6, 2)), 5.0, False),
             NeighbourPrediction(2, 9.5, 0.5, np.zeros((6, 2)), 5.0, False)]
    assert table.stand_ins(heard, 10.0, 0.5, 5) == []  # both heard on the exchange: no stand-in
    stand_ins = table.stand_ins(heard[1:], 10.5, 0.5, 5)  # vehicle 1 (system id 2) fell silent
    assert [p.vehicle_id for p in stand_ins] == [1]
    p = stand_ins[0]
    assert p.avoiding_obstacle and p.distance_error_m == 0.0 and p.stamp_s == 10.5  # it has priority: it cannot yield
    expected = np.array([[1000.0 + 100.0 * (0.5 + 0.5 * k), 2000.0 - 120.0 * (0.5 + 0.5 * k)] for k in range(6)])
    np.testing.assert_allclose(p.positions_ne, expected, atol=0.05)  # 1e-7 deg and cm/s on the wire


def test_no_stand_in_for_a_neighbour_never_heard_or_for_stale_traffic():
    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    for m in _traffic_from_a_plane():
        table.take(m, 0.0)
    assert table.stand_ins([], 0.0, 0.5, 5) == []  # the first steps of a run: nobody heard yet
    table.stand_ins([NeighbourPrediction(1, 0.0, 0.5, np.zeros((6, 2)), 5.0, False)], 0.5, 0.5, 5)
    assert [p.vehicle_id for p in table.stand_ins([], 1.0, 0.5, 5)] == [1]
    assert table.stand_ins([], 2.5, 0.5, 5) == []  # the report is 2.5 s old: too old to fly on


def test_traffic_of_ourselves_or_outside_the_formation_is_ignored():
    table = TrafficTable(own_id=1, vehicles=2, origin=ORIGIN)
    reports = _traffic_from_a_plane()
    assert table.take(reports[0], 0.0) is False  # ICAO 2 = vehicle 1 = ourselves
    assert table.take(reports[1], 0.0) is False  # ICAO 3: not one of the 2 vehicles


def test_traffic_is_needed_only_for_a_silent_neighbour():
    """Not for one about to time out: on a machine short of CPU every neighbour is late by seconds, and asking for the
    reports then made every agent take every other aircraft's each second (see ``agent.traffic``)."""
    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    ts = 0.5

    def heard(*stamps):
        return [NeighbourPrediction(v, s, ts, np.zeros((6, 2)), 5.0, False) for v, s in stamps]

    assert not table.needed([])  # nobody heard yet: no stand-in could be flown
    assert not table.needed(heard((1, 9.0), (2, 8.5), (2, 9.5)))
    assert not table.needed(heard((1, 7.0), (2, 9.5)))  # 3 s old at 10 s, 3.5 s at the next step: still heard now
    assert table.needed(heard((2, 10.0)))  # 1 is silent
    assert {v: p.stamp_s for v, p in table.awaited(heard((2, 10.0))).items()} == {1: 9.0}  # the newest heard of it


def test_a_silent_neighbour_without_a_report_is_flown_on_from_its_last_prediction_until_one_can_come():
    """From its timeout until a report asked for then can count (``flown_on_s``): its last prediction extended by
    (3.8), stamped now, with priority; a report once there replaces it; after ``flown_on_s``, none without one."""
    ts = 0.5
    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN, flown_on_s=6.5)
    last = NeighbourPrediction(1, 10.0, ts, np.array([[100.0 * k, -40.0 * k] for k in range(6)]), 5.0, False)
    table.stand_ins([last], 10.0, ts, 5)
    (flown,) = table.stand_ins([], 13.5, ts, 5)  # timed out (3.5 s old), no report
    assert flown.vehicle_id == 1 and flown.stamp_s == 13.5 and flown.avoiding_obstacle and flown.distance_error_m == 0.0
    np.testing.assert_array_equal(flown.positions_ne, [[100.0 * k, -40.0 * k] for k in range(7, 13)])  # 7 steps on
    assert [p.stamp_s for p in table.stand_ins([], 16.5, ts, 5)] == [16.5]  # 6.5 s old: the last step flown on
    assert table.stand_ins([], 17.0, ts, 5) == []
    for m in _traffic_from_a_plane():  # ICAO 2 = vehicle 1 reported at 16.0 s: its stand-in from the report
        table.take(m, 16.0)
    (reported,) = table.stand_ins([], 17.0, ts, 5)
    np.testing.assert_allclose(reported.positions_ne[0], [1000.0 + 100.0, 2000.0 - 120.0], atol=0.05)
    assert TrafficTable(own_id=0, vehicles=5, origin=ORIGIN).flown_on_s == 0.0  # by default: reports only


def test_traffic_is_not_needed_for_a_neighbour_out_of_reach_until_it_may_come_within_it():
    """A silent neighbour far away needs no stand-in yet: the controller would skip it. Once it may be within reach
    (its last known position aging), the reports are asked."""
    rules = EncounterRules(encounter_radius_m=1200.0, conflict_miss_m=400.0, lookahead_s=20.0)
    ts = 0.5

    def at(vid, stamp_s, north_m):
        return NeighbourPrediction(vid, stamp_s, ts, np.array([[north_m, 0.0]] * 6), 5.0, False)

    lag = NmpcSettings().priority_lag_steps
    delay = stand_in_delay_s(ts, lag)  # what the agent adds
    assert delay == TRAFFIC_INTERVAL_S + (2 + lag) * ts == 3.5  # the report's interval, two steps and the lag

    def beyond(t_s):  # reach 1.2 km + 2 x 200 m/s x (20 s + 3.5 s + age): 10.6 km for a fresh position
        return lambda awaited: far_neighbours(awaited, np.zeros(2), t_s, rules, 200.0, delay)

    assert rules.reach_m(200.0, delay) == 10600.0
    near, far = at(1, 9.5, 3000.0), at(2, 9.5, 15000.0)
    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    assert not table.needed([near, far], beyond(10.0))  # both heard, fresh
    assert table.needed([far], beyond(10.5))  # the near one silent: asked at once

    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    assert not table.needed([near, far], beyond(10.0))
    assert table.needed([near])  # the far one silent: asked when reach is not judged ...
    assert not table.needed([near], beyond(10.5))  # ... not when it is (1 s old: 11.0 km)
    # silent since 9.5 s at 15 km: within 1.2 + 0.4 x (23.5 s + age) km once it is 11 s old
    assert not table.needed([at(1, 19.5, 3000.0)], beyond(20.0))
    assert table.needed([at(1, 20.5, 3000.0)], beyond(21.0))

    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)  # heard twice, then silent: aged from the newer
    table.needed([near, far])
    table.needed([near, at(2, 15.0, 15000.0)])
    assert table.awaited([near])[2].stamp_s == 15.0
    assert not table.needed([at(1, 25.0, 3000.0)], beyond(25.5))  # 10.5 s since 15.0 s
    assert table.needed([at(1, 26.0, 3000.0)], beyond(26.5))

    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    late = at(2, 7.0, 15000.0)  # its heartbeat 3.5 s old at the next step: late, not silent
    assert not table.needed([near, late]) and not table.needed([near, at(2, 7.0, 9000.0)])
    assert table.needed([near], beyond(10.5)) is False and table.needed([near]) is True  # silent now: as above
