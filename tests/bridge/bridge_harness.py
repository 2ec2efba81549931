"""A world served in a background thread, and a pymavlink client for it, for the bridge tests."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager
from pathlib import Path

from formation.run.over_mavlink import free_udp_base  # noqa: E402
from formation.run.sitl import SitlOptions, build_world  # noqa: E402
from formation.scenario.loader import load_scenario  # noqa: E402
from mavlink.connection import mavutil
from tests.paths import SCENARIOS


def free_base_port() -> int:
    """A base port whose 5 vehicle ports (base + 10 i) are free on loopback now (below the ephemeral range)."""
    return free_udp_base(5, 10)


@contextmanager
def served(tmp_path: Path, plant: str = "jsbsim", scenario: str = "paper_arrow", **options):
    """Yield (world, base_port) with the world running in a thread until the block ends."""
    base = free_base_port()
    sc = load_scenario(SCENARIOS / f"{scenario}.toml").with_overrides(plant=plant)
    world = build_world(sc, SitlOptions(out_dir=tmp_path / "tlogs", base_port=base, **options))
    stop = threading.Event()
    failure: list[BaseException] = []

    def serve() -> None:
        try:
            world.run(stop.is_set)
        except BaseException as exc:  # surfaced in the test thread below
            failure.append(exc)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    world.stop_serving = stop.set  # the test can silence every vehicle, sockets kept open
    world.serving_thread = thread  # not alive once stop_serving has taken effect
    try:
        yield world, base
    finally:
        stop.set()
        thread.join(timeout=10)
        world.close()
    if failure:
        raise failure[0]


def client(port: int, **kwargs):
    """A pymavlink client listening where vehicle frames are sent; waits for the first heartbeat."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, **kwargs)
    if conn.wait_heartbeat(timeout=10) is None:
        raise TimeoutError(f"no heartbeat on udp port {port}")
    return conn


def wait_for(conn, predicate, timeout_s: float = 10.0, types=None):
    """The first message (of ``types``) for which ``predicate`` holds; AssertionError after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        msg = conn.recv_match(type=types, blocking=True, timeout=0.2)
        if msg is not None and predicate(msg):
            return msg
    raise AssertionError(f"no {types or 'message'} matching {predicate!r} within {timeout_s:g} s")
