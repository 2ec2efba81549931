"""ADS-B traffic: the bridge reports the other aircraft; an agent flies stand-ins for neighbours gone silent."""

import math

import numpy as np

from agent.reach import far_neighbours
from agent.traffic import TRAFFIC_INTERVAL_S, TrafficTable, stand_in_delay_s
from bridge.telemetry import encode_traffic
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
    plane.traffic = encode_traffic([(2, _snap(1000.0, 2000.0, 100.0, -120.0)), (3, _snap(-500.0, 300.0, 0.0, 150.0))],
                                   ORIGIN)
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


def test_traffic_is_needed_only_for_a_silent_neighbour_or_one_about_to_time_out():
    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    ts, timeout = 0.5, 3.0

    def heard(*stamps):
        return [NeighbourPrediction(v, s, ts, np.zeros((6, 2)), 5.0, False) for v, s in stamps]

    assert not table.needed([], 0.0, ts, timeout)  # nobody heard yet: no stand-in could be flown
    assert not table.needed(heard((1, 9.0), (2, 8.5), (2, 9.5)), 10.0, ts, timeout)
    assert not table.needed(heard((1, 7.5), (2, 9.5)), 10.0, ts, timeout)  # 1 is 2.5 s old: kept at the next step
    assert table.needed(heard((1, 7.0), (2, 9.5)), 10.0, ts, timeout)  # 3.5 s old at the next step: dropped then
    assert table.needed(heard((2, 10.0)), 10.5, ts, timeout)  # 1 is silent


def test_traffic_is_not_needed_for_a_neighbour_out_of_reach_until_it_may_come_within_it():
    """A silent neighbour far away, or a far one whose heartbeat is about to time out, needs no stand-in yet: the
    controller would skip it. Once it may be within reach (its last known position aging), the reports are asked."""
    rules = EncounterRules(encounter_radius_m=1200.0, conflict_miss_m=400.0, lookahead_s=20.0)
    ts, timeout = 0.5, 3.0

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
    assert not table.needed([near, far], 10.0, ts, timeout, beyond(10.0))  # both heard, fresh
    assert table.needed([far], 10.5, ts, timeout, beyond(10.5))  # the near one silent: asked at once

    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    assert not table.needed([near, far], 10.0, ts, timeout, beyond(10.0))
    assert table.needed([near], 10.5, ts, timeout)  # the far one silent: asked when reach is not judged ...
    assert not table.needed([near], 10.5, ts, timeout, beyond(10.5))  # ... not when it is (1 s old: 11.0 km)
    # silent since 9.5 s at 15 km: within 1.2 + 0.4 x (23.5 s + age) km once it is 11 s old
    assert not table.needed([at(1, 19.5, 3000.0)], 20.0, ts, timeout, beyond(20.0))
    assert table.needed([at(1, 20.5, 3000.0)], 21.0, ts, timeout, beyond(21.0))

    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)  # heard twice, then silent: aged from the newer
    table.needed([near, far], 10.0, ts, timeout)
    table.needed([near, at(2, 15.0, 15000.0)], 15.5, ts, timeout)
    assert table.awaited([near], 16.0, ts, timeout)[2].stamp_s == 15.0
    assert not table.needed([at(1, 25.0, 3000.0)], 25.5, ts, timeout, beyond(25.5))  # 10.5 s since 15.0 s
    assert table.needed([at(1, 26.0, 3000.0)], 26.5, ts, timeout, beyond(26.5))

    table = TrafficTable(own_id=0, vehicles=5, origin=ORIGIN)
    late = at(2, 7.0, 15000.0)  # its heartbeat 3.5 s old at the next step: it will have timed out by then
    assert table.needed([near, late], 10.0, ts, timeout)
    assert not table.needed([near, late], 10.0, ts, timeout, beyond(10.0))
    assert table.needed([near, at(2, 7.0, 9000.0)], 10.0, ts, timeout, beyond(10.0))  # one within reach is asked
