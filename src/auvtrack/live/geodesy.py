"""Latitude and longitude of a local NED position: the flat-Earth map of a tangent plane at home.

Around the home point (latitude φ0, at the sea surface) the WGS-84 ellipsoid's radii of
curvature are the meridian radius R_M = a (1 − e²) / (1 − e² sin² φ0)^(3/2) and the prime
vertical radius R_N = a / (1 − e² sin² φ0)^(1/2).  North x and east y [m] are then

    φ = φ0 + x / R_M,   λ = λ0 + y / (R_N cos φ0)

(Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed., 2021,
§2.5.2, the flat-Earth navigation of a vehicle that stays within a few kilometres of its
origin), and the inverse.  Depth is the NED z, altitude −z.
"""

from __future__ import annotations

import math

__all__ = ["A_WGS84", "E2_WGS84", "radii", "ned_to_geodetic", "geodetic_to_ned"]

#: WGS-84 semi-major axis [m] and first eccentricity squared
A_WGS84 = 6378137.0
E2_WGS84 = 6.69437999014e-3


def radii(latitude_deg: float) -> tuple[float, float]:
    """(R_M, R_N) [m]: the meridian and prime-vertical radii of curvature at a latitude [deg]."""
    s = math.sin(math.radians(latitude_deg))
    w = 1.0 - E2_WGS84 * s * s
    return A_WGS84 * (1.0 - E2_WGS84) / w ** 1.5, A_WGS84 / math.sqrt(w)


def ned_to_geodetic(north: float, east: float, home: tuple[float, float]) -> tuple[float, float]:
    """(latitude, longitude) [deg] of a position north, east [m] of home (latitude, longitude) [deg]."""
    lat0, lon0 = home
    rm, rn = radii(lat0)
    lat = lat0 + math.degrees(north / rm)
    lon = lon0 + math.degrees(east / (rn * math.cos(math.radians(lat0))))
    lon = (lon + 180.0) % 360.0 - 180.0
    return lat, lon


def geodetic_to_ned(latitude: float, longitude: float, home: tuple[float, float]) -> tuple[float, float]:
    """(north, east) [m] of a latitude, longitude [deg] from home (latitude, longitude) [deg]."""
    lat0, lon0 = home
    rm, rn = radii(lat0)
    dlon = (longitude - lon0 + 180.0) % 360.0 - 180.0
    return math.radians(latitude - lat0) * rm, math.radians(dlon) * rn * math.cos(math.radians(lat0))
