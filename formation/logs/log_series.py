"""One vehicle's flight out of a log of any format, for ``identify`` and ``resim``, and why it may not be used."""

from __future__ import annotations

from pathlib import Path

from formation.logs.log_reader import read_log
from formation.logs.log_summary import FlightLog, LogError
from formation.logs.vehicle_series import AIRBORNE_SPEED_M_S, ROTORCRAFT, VehicleSeries

__all__ = ["read_flight", "not_a_fixed_wing", "never_airborne"]


def read_flight(path: Path, system_id: int | None = None) -> tuple[VehicleSeries, FlightLog]:
    """The series of ``system_id`` (default: the first vehicle with an attitude) and the log read.

    Raises LogError for a file no reader can use, or without that vehicle or any attitude.
    """
    log = read_log(path)
    if system_id is None:
        system_id = next((s for s, v in log.vehicles.items() if v.attitude), None)
        if system_id is None:
            raise LogError(f"{path}: no attitude from any vehicle: no flight in this log")
    if system_id not in log.vehicles:
        raise LogError(f"{path}: no vehicle with system id {system_id} (it holds {sorted(log.vehicles) or 'none'})")
    return log.vehicles[system_id], log


def not_a_fixed_wing(flight: VehicleSeries) -> str | None:
    """Why ``flight`` is no fixed-wing flight (a rotorcraft), or None."""
    if flight.kind == ROTORCRAFT:
        return (f"system {flight.system_id} is a rotorcraft ({flight.kind_detail}): the formation model is a "
                "fixed-wing aircraft's")
    return None


def never_airborne(flight: VehicleSeries) -> str | None:
    """Why ``flight`` holds no airborne segment at all (``VehicleSeries.airborne_test``), or None if it flies."""
    span = flight.time_span_s()
    if span is None or flight.airborne_time_s() > 0:
        return None
    speed, what = flight.speed_for_airborne()
    fastest = max((v for _, v in speed), default=0.0)
    return (f"no airborne segment: system {flight.system_id} is on the ground for all {span[1] - span[0]:.1f} s of the "
            f"log ({what} at most {fastest:.1f} m/s, below {AIRBORNE_SPEED_M_S:g}; "
            f"{_states(flight)})")


def _states(flight: VehicleSeries) -> str:
    """What the log says of arming and landing, in a few words."""
    armed = {a for _, a in flight.armed}
    landed = {a for _, a in flight.landed}
    parts = ["armed" if armed == {True} else "disarmed" if armed == {False} else "armed part of the time" if armed
             else "arming not logged"]
    parts.append("landed throughout" if landed == {True} else "its landed state varies" if landed
                 else "landed state not logged")
    return ", ".join(parts)
