"""Which telemetry a vehicle streams, and when each message is due next.

Rates start at ``DEFAULT_RATES_HZ`` and change by SET_MESSAGE_INTERVAL (``bridge.commands``) or
by the older REQUEST_DATA_STREAM, whose groups map to messages as ArduPilot maps them. Every
schedule stays on its own grid (k * interval), so that rates which divide the control period
send at every control boundary.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

from mavlink.dialect import mavlink

__all__ = ["UDP_CHANNEL", "TCP_CHANNEL", "CHANNELS", "DEFAULT_RATES_HZ", "ON_REQUEST", "STREAMABLE", "DATA_STREAMS",
           "StreamSchedule", "due_on_channels", "streamed_on"]

UDP_CHANNEL = "udp"
"""The vehicle's UDP link: its client port and the peers it answers (one channel, as one ArduPilot UDP output)."""
TCP_CHANNEL = "tcp"
"""The vehicle's TCP server (5760-style, ArduPilot SITL's SERIAL0): a channel of its own."""
CHANNELS = (UDP_CHANNEL, TCP_CHANNEL)
"""Each channel streams at its own rates, as ArduPilot's do: SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM change
those of the channel they came in on (an agent turning off what it never reads leaves a ground station on the TCP
server its streams)."""

DEFAULT_RATES_HZ = MappingProxyType({
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 4.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 4.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 4.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 4.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
    mavlink.MAVLINK_MSG_ID_WIND: 1.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
})
"""What a vehicle streams from the start, and how often."""
ON_REQUEST = frozenset({mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE})
"""Streamed only when a client asks (SET_MESSAGE_INTERVAL): ADSB_VEHICLE, the other aircraft as an ADS-B receiver
hears them (one message per aircraft each interval)."""
STREAMABLE = frozenset(DEFAULT_RATES_HZ) | ON_REQUEST
"""The messages a client may ask to be streamed."""
DATA_STREAMS = MappingProxyType({
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
                                              mavlink.MAVLINK_MSG_ID_MISSION_CURRENT,
                                              mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
                                              mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    mavlink.MAV_DATA_STREAM_POSITION: (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA2: (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (mavlink.MAVLINK_MSG_ID_WIND,),
})
"""REQUEST_DATA_STREAM groups, as ArduPilot maps them."""


class StreamSchedule:
    """One interval and one next-due time (simulated seconds) per streamed message id."""

    def __init__(self) -> None:
        self._intervals_s = {mid: 1.0 / hz for mid, hz in DEFAULT_RATES_HZ.items()}
        self._next_due_s = {mid: 0.0 for mid in self._intervals_s}
        self._first_due_s = 0.0
        """The earliest of ``_next_due_s`` (inf when nothing is streamed): most frames have nothing due."""

    def set_interval(self, msg_id: int, interval_s: float | None, now_s: float) -> None:
        """Stream ``msg_id`` every ``interval_s`` from ``now_s`` on (None: stop streaming it)."""
        if interval_s is None:
            self._intervals_s.pop(msg_id, None)
            self._next_due_s.pop(msg_id, None)
        else:
            self._intervals_s[msg_id] = interval_s
            self._next_due_s[msg_id] = now_s
        self._first_due_s = min(self._next_due_s.values(), default=math.inf)

    def interval_s(self, msg_id: int) -> float | None:
        """The streaming interval of ``msg_id``, None when it is not streamed."""
        return self._intervals_s.get(msg_id)

    def request_data_stream(self, stream_id: int, rate_hz: float, start: bool, now_s: float) -> None:
        """REQUEST_DATA_STREAM: start (at ``rate_hz``) or stop a group's messages, or every group's."""
        groups = list(DATA_STREAMS) if stream_id == mavlink.MAV_DATA_STREAM_ALL else [stream_id]
        for g in groups:
            for mid in DATA_STREAMS.get(g, ()):
                self.set_interval(mid, 1.0 / rate_hz if start and rate_hz > 0 else None, now_s)

    def due(self, now_s: float, force: tuple[int, ...] = ()) -> list[int]:
        """The ids due at ``now_s`` (plus the ``force``d ones that are streamed at all); moves their schedules on."""
        if not force and now_s + 1e-9 < self._first_due_s:
            return []
        out = []
        for mid, interval in self._intervals_s.items():
            due = self._next_due_s[mid]
            if now_s + 1e-9 >= due or (mid in force):
                out.append(mid)
                # keep the schedule on its grid (k * interval), so that rates divide the control period
                self._next_due_s[mid] = (math.floor(now_s / interval + 1e-6) + 1) * interval
        if out:
            self._first_due_s = min(self._next_due_s.values())
        return out


def due_on_channels(schedules: Mapping[str, StreamSchedule], channels: tuple[str, ...], now_s: float,
                    force: tuple[int, ...] = ()) -> list[tuple[int, frozenset[str]]]:
    """(message id, the ``channels`` it is due on at ``now_s``) for every id due on any of them, each once, in the
    order the channels' schedules give them; moves those schedules on (``StreamSchedule.due``)."""
    if len(channels) == 1:  # the usual case (no TCP client), and most frames have nothing due
        ids = schedules[channels[0]].due(now_s, force)
        to = frozenset(channels) if ids else None
        return [(mid, to) for mid in ids]
    due = {channel: schedules[channel].due(now_s, force) for channel in channels}
    ids = dict.fromkeys(mid for channel in channels for mid in due[channel])
    return [(mid, frozenset(channel for channel in channels if mid in due[channel])) for mid in ids]


def streamed_on(schedules: Mapping[str, StreamSchedule], msg_id: int, channels: tuple[str, ...]) -> frozenset[str]:
    """Those of ``channels`` that stream ``msg_id`` at all."""
    return frozenset(channel for channel in channels if schedules[channel].interval_s(msg_id) is not None)
