"""Five ground stations attached over TCP, one per vehicle, while the agents fly over UDP: the same flight (issue 13)."""

import re
import threading

import numpy as np
import pytest

from formation.run.over_mavlink import MavlinkRunOptions, fly_mavlink
from formation.scenario.loader import load_scenario
from mavlink.tlog import read_tlog
from tests.bridge.bridge_harness import SCENARIOS, mavutil

pytestmark = [pytest.mark.mavlink, pytest.mark.slow]


class _Stations:
    """A stream for fly_mavlink's progress lines: on the start-up line, five pymavlink TCP clients attach and read."""

    def __init__(self) -> None:
        self.counts: dict[int, int] = {}
        self.gps_counts: dict[int, int] = {}
        self.stop = threading.Event()
        self.threads: list[threading.Thread] = []

    def write(self, text: str) -> int:
        match = re.search(r"station tcp ports (\d+)\.\.(\d+)", text)
        if match:
            first, last = int(match.group(1)), int(match.group(2))
            for i, port in enumerate(range(first, last + 1, 10)):
                t = threading.Thread(target=self._station, args=(i + 1, port), daemon=True)
                t.start()
                self.threads.append(t)
        return len(text)

    def flush(self) -> None:
        pass

    def _station(self, system_id: int, port: int) -> None:
        conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255, source_component=190)
        try:
            while not self.stop.is_set():
                msg = conn.recv_match(type=["GLOBAL_POSITION_INT", "GPS_RAW_INT"], blocking=True, timeout=0.5)
                if msg is not None and msg.get_srcSystem() == system_id:
                    counts = self.counts if msg.get_type() == "GLOBAL_POSITION_INT" else self.gps_counts
                    counts[system_id] = counts.get(system_id, 0) + 1
        finally:
            conn.close()


def test_stations_on_every_vehicle_change_nothing(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text((SCENARIOS / "paper_arrow.toml").read_text(encoding="utf-8").replace("duration_s = 200.0",
                                                                                       "duration_s = 60.0"))
    scenario = load_scenario(path)
    plain = fly_mavlink(scenario, tmp_path / "plain")
    stations = _Stations()
    try:
        watched = fly_mavlink(scenario, tmp_path / "watched", MavlinkRunOptions(station_tcp=True), stream=stations)
    finally:
        stations.stop.set()
        for t in stations.threads:
            t.join(timeout=5)
    assert sorted(stations.counts) == [1, 2, 3, 4, 5] and min(stations.counts.values()) > 50  # every station saw its vehicle
    # the agents turned GPS_RAW_INT off on their UDP channel; the stations' TCP channel keeps its 4 Hz
    assert sorted(stations.gps_counts) == [1, 2, 3, 4, 5] and min(stations.gps_counts.values()) > 150
    records, _ = read_tlog(tmp_path / "plain" / "tlogs" / "vehicle1.tlog", types={"GPS_RAW_INT"})
    assert len(records) < 20  # without a station: only while the world held t = 0, before the agent's request
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_time_s", "solver")}  # noqa: E731
    assert strip(watched.metrics) == strip(plain.metrics)
    assert np.array_equal(watched.record.state, plain.record.state)
    assert watched.metrics["missed_deadlines"] == 0


def test_agents_over_tcp_fly_exactly_as_over_udp(tmp_path):
    """Issue 13: `formation agent` on tcp: (the vehicles' 5760-style servers) flies the same lockstep run as on UDP.

    The deadline is 10 s: the comparison is of what is flown, and once, with the machine busy, a 2 s deadline was
    missed over TCP (a missed deadline is a different flight, not a different transport)."""
    path = tmp_path / "short.toml"
    path.write_text((SCENARIOS / "paper_arrow.toml").read_text(encoding="utf-8").replace("duration_s = 200.0",
                                                                                       "duration_s = 60.0"))
    scenario = load_scenario(path)
    udp = fly_mavlink(scenario, tmp_path / "udp", MavlinkRunOptions(deadline_s=10.0))
    tcp = fly_mavlink(scenario, tmp_path / "tcp", MavlinkRunOptions(deadline_s=10.0, link="tcp"))
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_time_s", "solver")}  # noqa: E731
    assert strip(tcp.metrics) == strip(udp.metrics)
    assert np.array_equal(tcp.record.state, udp.record.state)
