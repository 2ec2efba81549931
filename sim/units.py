"""Unit conversions at the JSBSim boundary (JSBSim works in ft, kt, deg; the project in SI)."""

from __future__ import annotations

__all__ = ["M_PER_FT", "M_S_PER_KT", "ft_to_m", "m_to_ft", "kt_to_m_s", "m_s_to_kt", "fps_to_m_s", "m_s_to_fps"]

M_PER_FT = 0.3048
"""International foot, exact."""
M_S_PER_KT = 1852.0 / 3600.0
"""International knot (1 NM = 1852 m per hour), exact."""


def ft_to_m(value_ft):
    """Feet to metres."""
    return value_ft * M_PER_FT


def m_to_ft(value_m):
    """Metres to feet."""
    return value_m / M_PER_FT


def kt_to_m_s(value_kt):
    """Knots to m/s."""
    return value_kt * M_S_PER_KT


def m_s_to_kt(value_m_s):
    """m/s to knots."""
    return value_m_s / M_S_PER_KT


def fps_to_m_s(value_fps):
    """Feet per second to m/s."""
    return value_fps * M_PER_FT


def m_s_to_fps(value_m_s):
    """m/s to feet per second."""
    return value_m_s / M_PER_FT
