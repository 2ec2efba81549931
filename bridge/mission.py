"""The MAVLink mission protocol on the simulated vehicle, as ArduPlane answers it (AUTO flies it: ``bridge.auto_flight``).

A ground station lists the mission (MISSION_REQUEST_LIST -> MISSION_COUNT, then
MISSION_REQUEST_INT or MISSION_REQUEST -> MISSION_ITEM_INT per item, MISSION_ACK), uploads one
(MISSION_COUNT -> MISSION_REQUEST_INT per item -> MISSION_ITEM_INT ... -> MISSION_ACK), or
clears it (MISSION_CLEAR_ALL -> MISSION_ACK). As in ArduPlane, item 0 is home and is kept: an
upload's item 0 replaces it only as an item, and clearing leaves home alone. Geofence and rally
points (other mission types) hold nothing: their count is 0 and an upload is refused.

The items are stored and listed back; AUTO flies the waypoints among them.
"""

from __future__ import annotations

from dataclasses import dataclass

from mavlink.dialect import mavlink

__all__ = ["MissionItem", "MissionStore"]

_MISSION = mavlink.MAV_MISSION_TYPE_MISSION


@dataclass(frozen=True)
class MissionItem:
    """One stored item, as MISSION_ITEM_INT carries it."""

    frame: int
    command: int
    params: tuple[float, float, float, float]
    x: int
    """Latitude, degrees * 1e7 (for global frames)."""
    y: int
    """Longitude, degrees * 1e7."""
    z: float
    """Altitude, m (in ``frame``)."""
    autocontinue: int = 1


class MissionStore:
    """One vehicle's mission: home as item 0, then the uploaded items; an upload in progress."""

    def __init__(self, home_lat_deg_e7: int, home_lon_deg_e7: int, home_alt_m: float) -> None:
        self.items = [MissionItem(mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_NAV_WAYPOINT, (0.0, 0.0, 0.0, 0.0),
                                  home_lat_deg_e7, home_lon_deg_e7, home_alt_m)]
        self._upload: list[MissionItem | None] | None = None

    def count(self, codec, mission_type: int, to: tuple[int, int]):
        """MISSION_COUNT for a request of the list."""
        n = len(self.items) if mission_type == _MISSION else 0
        return codec.mission_count_encode(*to, n, mission_type)

    def item(self, codec, seq: int, mission_type: int, to: tuple[int, int]):
        """MISSION_ITEM_INT ``seq``, or a MISSION_ACK of INVALID_SEQUENCE for one that is not there."""
        if mission_type != _MISSION or not 0 <= seq < len(self.items):
            return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
        it = self.items[seq]
        return codec.mission_item_int_encode(*to, seq, it.frame, it.command, int(seq == 0), it.autocontinue,
                                             *it.params, it.x, it.y, it.z, mission_type)

    def begin_upload(self, codec, count: int, mission_type: int, to: tuple[int, int]):
        """MISSION_COUNT from the station: the request for item 0, or an ACK (an empty mission, or refused)."""
        if mission_type != _MISSION:
            return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
        if not 0 <= count <= 700:  # ArduPlane's storage holds a few hundred items
            return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_NO_SPACE, mission_type)
        if count == 0:
            del self.items[1:]
            return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        self._upload = [None] * count
        return codec.mission_request_int_encode(*to, 0, mission_type)

    def take_item(self, codec, msg, to: tuple[int, int]):
        """MISSION_ITEM_INT (or MISSION_ITEM) of an upload: the next request, the final ACK, or None if unasked."""
        if self._upload is None or msg.mission_type != _MISSION:
            return None
        seq = msg.seq
        if not 0 <= seq < len(self._upload):
            return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
        x, y = (msg.x, msg.y) if msg.get_type() == "MISSION_ITEM_INT" else (int(msg.x * 1e7), int(msg.y * 1e7))
        self._upload[seq] = MissionItem(msg.frame, msg.command, (msg.param1, msg.param2, msg.param3, msg.param4),
                                        x, y, msg.z, msg.autocontinue)
        missing = next((k for k, it in enumerate(self._upload) if it is None), None)
        if missing is not None:
            return codec.mission_request_int_encode(*to, missing, msg.mission_type)
        self.items = [self.items[0]] + self._upload[1:]  # item 0 is home, as ArduPlane keeps it
        self._upload = None
        return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)

    def clear(self, codec, mission_type: int, to: tuple[int, int]):
        """MISSION_CLEAR_ALL: every item but home goes; the ACK."""
        if mission_type == _MISSION:
            del self.items[1:]
            self._upload = None
        return codec.mission_ack_encode(*to, mavlink.MAV_MISSION_ACCEPTED, mission_type)
