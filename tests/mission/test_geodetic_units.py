"""The formation's geodetic frame and the unit conversions at the JSBSim boundary."""

import numpy as np
import pytest

from mission.geodetic import GeodeticOrigin, geodetic_from_ned, ned_from_geodetic, north_east_of, wrap_180
from sim.units import fps_to_m_s, ft_to_m, kt_to_m_s, m_s_to_fps, m_s_to_kt, m_to_ft

CMAC = GeodeticOrigin(-35.363261, 149.165230, 584.0)


def test_units_are_the_international_definitions():
    assert ft_to_m(1.0) == 0.3048
    assert m_to_ft(3048.0) == pytest.approx(10000.0, abs=1e-9)
    assert kt_to_m_s(3600.0) == pytest.approx(1852.0, abs=1e-9)
    assert m_s_to_kt(kt_to_m_s(123.4)) == pytest.approx(123.4, abs=1e-12)
    assert fps_to_m_s(m_s_to_fps(150.0)) == pytest.approx(150.0, abs=1e-12)


@pytest.mark.parametrize("origin", [CMAC, GeodeticOrigin(47.4, 8.5, 400.0), GeodeticOrigin(0.0, 179.99, 0.0)],
                         ids=["cmac", "zurich", "antimeridian"])
def test_geodetic_round_trip_is_exact(origin):
    rng = np.random.default_rng(3)
    north, east, down = rng.uniform(-20e3, 20e3, 200), rng.uniform(-20e3, 20e3, 200), rng.uniform(-3e3, 100, 200)
    lat, lon, alt = geodetic_from_ned(origin, north, east, down)
    assert np.all(np.abs(lon) <= 180.0)
    n2, e2, d2 = ned_from_geodetic(origin, lat, lon, alt)
    assert np.abs(n2 - north).max() < 1e-6 and np.abs(e2 - east).max() < 1e-6 and np.abs(d2 - down).max() < 1e-6


def test_geodetic_scale_matches_the_wgs84_degree():
    # one degree of latitude is 110.57 km at the equator and 111.69 km at the poles (WGS-84)
    n_eq, _, _ = ned_from_geodetic(GeodeticOrigin(0.0, 0.0), 1e-3, 0.0, 0.0)
    assert n_eq * 1e3 == pytest.approx(110574.0, rel=2e-4)
    # one degree of longitude at 60 deg is about half the equatorial one (111.32 km / 2, with flattening)
    _, e60, _ = ned_from_geodetic(GeodeticOrigin(60.0, 0.0), 60.0, 1e-3, 0.0)
    assert e60 * 1e3 == pytest.approx(55800.0, rel=1e-3)
    # altitude: down is positive below the origin
    assert ned_from_geodetic(CMAC, CMAC.latitude_deg, CMAC.longitude_deg, 3000.0)[2] == pytest.approx(584.0 - 3000.0)


@pytest.mark.parametrize("kwargs", [dict(latitude_deg=91.0, longitude_deg=0.0), dict(latitude_deg=0.0, longitude_deg=200.0),
                                    dict(latitude_deg=float("nan"), longitude_deg=0.0)])
def test_bad_origin_is_refused(kwargs):
    with pytest.raises(ValueError, match="GeodeticOrigin"):
        GeodeticOrigin(**kwargs)


def test_north_east_of_one_point_is_ned_from_geodetic_bit_for_bit():
    """The agents' ADS-B reports take the scalar way; a stand-in's position must not depend on which way it came."""
    rng = np.random.default_rng(11)
    for origin in (GeodeticOrigin(-35.363261, 149.165230, 584.0), GeodeticOrigin(47.4, 179.9, 0.0),
                   GeodeticOrigin(0.0, -179.95, 3000.0)):
        for _ in range(2000):
            lat = origin.latitude_deg + rng.uniform(-0.5, 0.5)
            lon = wrap_180(origin.longitude_deg + rng.uniform(-0.5, 0.5))
            lat_e7, lon_e7 = int(round(lat * 1e7)), int(round(lon * 1e7))  # as ADSB_VEHICLE carries them
            north, east, _ = ned_from_geodetic(origin, lat_e7 * 1e-7, lon_e7 * 1e-7, 0.0)
            assert north_east_of(origin, lat_e7 * 1e-7, lon_e7 * 1e-7) == (float(north), float(east))
