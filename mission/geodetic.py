"""The formation's common frame on the Earth: a geodetic origin and a flat-earth NED about it.

Every program that turns latitude/longitude into the formation's north/east metres uses
these two functions: the JSBSim plant, the MAVLink bridge, the NMPC agents reading
GLOBAL_POSITION_INT, the log reports. One conversion, used everywhere, keeps them in one frame.

The conversion is the equirectangular (flat-earth) projection about the origin with the
WGS-84 radii of curvature at the origin's latitude, taken at the origin's altitude:

    north = (lat - lat0) * (M(lat0) + h0)
    east  = (lon - lon0) * (N(lat0) + h0) * cos(lat0)
    down  = h0 - h

It is exactly invertible (the round trip is tested to micrometres). Against the true
geodesic its error grows with the square of the distance: about 1 m at 10 km from the
origin at 47 deg latitude (tan(lat) * d^2 / (2 R) for east offsets), far below the
formation's 500 m spacing and the same approximation ArduPilot makes for its local offsets.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from mission.setting_error import SettingError

__all__ = ["WGS84_A_M", "WGS84_F", "ALTITUDE_RANGE_M", "wrap_180", "GeodeticOrigin", "ned_from_geodetic",
           "north_east_of", "geodetic_from_ned"]

WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis (equatorial radius), metres."""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening."""
_E2 = WGS84_F * (2.0 - WGS84_F)


ALTITUDE_RANGE_M = (-500.0, 30000.0)
"""Altitudes above mean sea level the bench accepts, for the origin and for flight."""


def wrap_180(deg):
    """Degrees in [-180, 180)."""
    return (deg + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class GeodeticOrigin:
    """Where the formation's NED frame sits: down = 0 at ``altitude_m`` above mean sea level."""

    latitude_deg: float
    longitude_deg: float
    altitude_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("latitude_deg", "longitude_deg", "altitude_m"):
            if not math.isfinite(getattr(self, name)):
                raise SettingError("GeodeticOrigin", name, getattr(self, name), "must be finite")
        if not -85.0 <= self.latitude_deg <= 85.0:
            raise SettingError("GeodeticOrigin", "latitude_deg", self.latitude_deg,
                               "must be within [-85, 85] (flat-earth frame)")
        if not -180.0 <= self.longitude_deg <= 180.0:
            raise SettingError("GeodeticOrigin", "longitude_deg", self.longitude_deg, "must be within [-180, 180]")
        low, high = ALTITUDE_RANGE_M
        if not low <= self.altitude_m <= high:
            raise SettingError("GeodeticOrigin", "altitude_m", self.altitude_m, f"must be within [{low:g}, {high:g}]")

    @functools.cached_property
    def metres_per_rad(self) -> tuple[float, float]:
        """(north, east) metres per radian of latitude and of longitude at the origin (worked out once: every
        position in and out of the wire is scaled by it)."""
        lat = math.radians(self.latitude_deg)
        s2 = math.sin(lat) ** 2
        meridian = WGS84_A_M * (1.0 - _E2) / (1.0 - _E2 * s2) ** 1.5
        prime_vertical = WGS84_A_M / math.sqrt(1.0 - _E2 * s2)
        return meridian + self.altitude_m, (prime_vertical + self.altitude_m) * math.cos(lat)


def ned_from_geodetic(origin: GeodeticOrigin, latitude_deg, longitude_deg, altitude_m):
    """(north_m, east_m, down_m) of points given in degrees and metres AMSL (scalars or arrays)."""
    k_north, k_east = origin.metres_per_rad
    dlat = np.radians(np.asarray(latitude_deg, dtype=float) - origin.latitude_deg)
    dlon_deg = wrap_180(np.asarray(longitude_deg, dtype=float) - origin.longitude_deg)
    north = dlat * k_north
    east = np.radians(dlon_deg) * k_east
    down = origin.altitude_m - np.asarray(altitude_m, dtype=float)
    return north, east, down


def north_east_of(origin: GeodeticOrigin, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
    """(north_m, east_m) of one point, as floats: ``ned_from_geodetic``'s numbers, bit for bit (the same operations
    in the same order, without numpy's cost on scalars: 1.5 against 9 us)."""
    k_north, k_east = origin.metres_per_rad
    north = math.radians(latitude_deg - origin.latitude_deg) * k_north
    east = math.radians(wrap_180(longitude_deg - origin.longitude_deg)) * k_east
    return north, east


def geodetic_from_ned(origin: GeodeticOrigin, north_m, east_m, down_m=0.0):
    """(latitude_deg, longitude_deg, altitude_m) of NED points: the inverse of ``ned_from_geodetic``."""
    k_north, k_east = origin.metres_per_rad
    lat = origin.latitude_deg + np.degrees(np.asarray(north_m, dtype=float) / k_north)
    lon = origin.longitude_deg + np.degrees(np.asarray(east_m, dtype=float) / k_east)
    lon = wrap_180(lon)
    alt = origin.altitude_m - np.asarray(down_m, dtype=float)
    return lat, lon, alt
