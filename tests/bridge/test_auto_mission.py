"""AUTO: an uploaded mission flown waypoint by waypoint, MISSION_ITEM_REACHED and MISSION_CURRENT, then RTL."""

import math

import numpy as np

from bridge.vehicle import MODES, SimulatedPlane, VehicleLimits
from mavlink.dialect import mavlink, new_codec
from mission.geodetic import GeodeticOrigin, geodetic_from_ned
from sim.kinematic_plant import KinematicAircraft, KinematicPlantParams

ORIGIN = GeodeticOrigin(-35.363261, 149.165230, 584.0)
GCS = new_codec(255, 190)
WAYPOINTS_NE = [(5000.0, 0.0), (10000.0, 1000.0), (15000.0, 3000.0)]  # gentle turns: each passed within 90 m


def _wire(msg):
    return new_codec(1, 1).parse_buffer(msg.pack(GCS))[0]


def _upload(plane, items):
    """The mission protocol as a ground station runs it: MISSION_COUNT, then each requested MISSION_ITEM_INT."""
    replies = plane.handle(_wire(GCS.mission_count_encode(1, 1, len(items), 0)), 0.0)
    while replies and replies[0].get_type() == "MISSION_REQUEST_INT":
        seq = replies[0].seq
        frame, command, (north, east), alt = items[seq]
        lat, lon, _ = geodetic_from_ned(ORIGIN, north, east)
        msg = GCS.mission_item_int_encode(1, 1, seq, frame, command, 0, 1, 0, 0, 0, 0,
                                          int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7)), alt, 0)
        replies = plane.handle(_wire(msg), 0.0)
    assert replies[0].get_type() == "MISSION_ACK" and replies[0].type == mavlink.MAV_MISSION_ACCEPTED


def _fly(plane, aircraft, seconds, dt=0.05):
    """Fly the plane's commands; (time, north, east, mode) of every frame, and the messages it queued."""
    track, queued = [], []
    for k in range(int(seconds / dt)):
        t = k * dt
        airspeed, roll, altitude = plane.flight_command(t, aircraft.snapshot())
        aircraft.set_altitude(altitude)
        aircraft.advance(np.array([airspeed, roll]), dt)
        queued += plane.take_outbox()
        track.append((t, *aircraft.state[:2], plane.mode))
    return track, queued


def test_auto_flies_the_uploaded_waypoints_then_returns_to_launch():
    plane = SimulatedPlane(1, new_codec(1, 1), ORIGIN, VehicleLimits(95.0, 205.0, 35.0, 300.0, 6000.0),
                           KinematicAircraft(np.zeros(5) + [0, 0, 0, 150, 0], KinematicPlantParams()).snapshot())
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    home = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0), 584.0)
    jump = (rel, mavlink.MAV_CMD_DO_CHANGE_SPEED, (0.0, 0.0), 0.0)  # a DO_ command: skipped, not flown
    _upload(plane, [home] + [(rel, mavlink.MAV_CMD_NAV_WAYPOINT, ne, 500.0) for ne in WAYPOINTS_NE[:2]] + [jump]
            + [(rel, mavlink.MAV_CMD_NAV_WAYPOINT, WAYPOINTS_NE[2], 500.0)])
    aircraft = KinematicAircraft(np.array([0.0, 0.0, 0.0, 150.0, 0.0]), KinematicPlantParams(), 1000.0)
    start = plane.handle(_wire(GCS.command_long_encode(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)), 0.0)
    assert start[0].result == mavlink.MAV_RESULT_ACCEPTED and plane.mode == MODES["AUTO"]
    assert plane.mission_current_message().seq == 1
    track, queued = _fly(plane, aircraft, 130.0)
    reached = [m.seq for m in queued if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2, 4]  # item 3 (DO_CHANGE_SPEED) skipped
    assert [m.seq for m in queued if m.get_type() == "MISSION_CURRENT"] == [2, 4, 4]
    texts = [m.text for m in queued if m.get_type() == "STATUSTEXT"]
    assert "Reached waypoint #1" in texts and "Mission complete, changing mode to RTL" in texts
    points = np.array([(n, e) for _, n, e, _ in track])
    for north, east in WAYPOINTS_NE:  # every waypoint passed within WP_RADIUS (90 m)
        assert np.hypot(points[:, 0] - north, points[:, 1] - east).min() <= 90.0
    assert track[-1][3] == MODES["RTL"]
    assert plane.target_altitude_m == 1084.0  # 500 m above home (584 m) while it flew them; RTL keeps it


def test_mission_start_without_a_mission_is_refused_and_set_current_moves_on():
    plane = SimulatedPlane(1, new_codec(1, 1), ORIGIN, VehicleLimits(95.0, 205.0, 35.0, 300.0, 6000.0),
                           KinematicAircraft(np.array([0, 0, 0, 150.0, 0]), KinematicPlantParams()).snapshot())
    start = plane.handle(_wire(GCS.command_long_encode(1, 1, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0)), 0.0)
    assert start[0].result == mavlink.MAV_RESULT_DENIED and plane.mode != MODES["AUTO"]
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    _upload(plane, [(mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0), 584.0)]
            + [(rel, mavlink.MAV_CMD_NAV_WAYPOINT, ne, 500.0) for ne in WAYPOINTS_NE])
    replies = plane.handle(_wire(GCS.mission_set_current_encode(1, 1, 3)), 0.0)
    assert replies[0].get_type() == "MISSION_CURRENT" and replies[0].seq == 3
    assert math.isclose(replies[0].total, 4)


def test_a_waypoint_inside_the_turning_circle_is_passed_not_orbited():
    """A 3 km square at 150 m/s (a turning radius of 3.3 km at 35 deg): each corner is passed, the mission ends."""
    plane = SimulatedPlane(1, new_codec(1, 1), ORIGIN, VehicleLimits(95.0, 205.0, 35.0, 300.0, 6000.0),
                           KinematicAircraft(np.array([0, 0, 0, 150.0, 0]), KinematicPlantParams()).snapshot())
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    square = [(3000.0, 0.0), (3000.0, 3000.0), (0.0, 3000.0)]
    _upload(plane, [(mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0), 584.0)]
            + [(rel, mavlink.MAV_CMD_NAV_WAYPOINT, ne, 500.0) for ne in square])
    assert plane.request_mode(MODES["AUTO"]) == mavlink.MAV_RESULT_ACCEPTED
    aircraft = KinematicAircraft(np.array([0.0, 0.0, 0.0, 150.0, 0.0]), KinematicPlantParams(), 1000.0)
    track, queued = _fly(plane, aircraft, 200.0)
    assert [m.seq for m in queued if m.get_type() == "MISSION_ITEM_REACHED"] == [1, 2, 3]
    assert track[-1][3] == MODES["RTL"]
