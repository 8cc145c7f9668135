"""The return: the shuttle velocity after the stroke that lands on the aim point and clears the net.

The drag flight model (a = g - |v| v / L) is inverted by shooting. Drag acts along the velocity, so
a return launched toward the aim point stays in the vertical plane through it: the azimuth is
fixed by geometry, and only the elevation and the speed remain. For a given elevation the landing
range grows monotonically with the launch speed, so a bracketed secant (Illinois) on the speed
hits the range; the elevation starts at the configured one and rises until the flight passes over
the net tape with the configured clearance.

The flight is integrated in its vertical plane with scalar RK4 (``drag_law.rk4_step_planar``: a few hundred
microseconds a shot) because this runs in the control loop whenever the hit prediction changes.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hamletd.core.court import net_height
from hamletd.core.physical_constants import GRAVITY
from hamletd.perception.drag_law import rk4_step_planar

_DT = 0.01  # s, RK4 step of the planar flight (error well under a centimetre over a return)
_T_MAX = 6.0
_SPEED_MIN, _SPEED_MAX = 2.0, 80.0
_ELEVATION_STEP_DEG = 5.0
_ELEVATION_MAX_DEG = 70.0
_TABLE_SPREAD = 0.015  # the table's guesses are within 0.6 % (launch 0.5-2.6 m, L 2.5-5.5 m, 3-13 m)


@dataclass(frozen=True)
class PlanarShot:
    range_m: float  # horizontal distance to the first floor contact
    height_at_m: float  # height where the flight passes the horizontal distance asked for (the net)


@dataclass(frozen=True)
class ReturnShot:
    velocity: np.ndarray  # world frame, right after the stroke
    speed: float
    elevation_rad: float
    landing_xy: np.ndarray
    net_clearance_m: float  # height above the net tape where the return crosses x = 0
    feasible: bool  # lands at the aim point (within 5 cm) and clears the net as asked


def planar_flight(h0: float, speed: float, elevation: float, aero_length: float, at_range: float) -> PlanarShot:
    """Landing range and the height at horizontal distance ``at_range`` of a flight in its plane
    (linear interpolation at the crossings)."""
    inv_l = 1.0 / aero_length
    s = (0.0, h0, speed * math.cos(elevation), speed * math.sin(elevation))
    height_at = math.nan
    t = 0.0
    while t < _T_MAX:
        nxt = rk4_step_planar(s, _DT, inv_l)
        r, z, nr, nz = s[0], s[1], nxt[0], nxt[1]
        if r < at_range <= nr and math.isnan(height_at):
            height_at = z + (nz - z) * (at_range - r) / (nr - r)
        if nz <= 0.0:
            return PlanarShot(r + (nr - r) * z / (z - nz), height_at)
        s = nxt
        t += _DT
    return PlanarShot(s[0], height_at)


class RangeTable:
    """The launch speed for a landing range at one elevation, read off precomputed flights: the
    shooting's first guess, so that it brackets the answer at once (a guess carried over from
    another flight missed by up to 2x and cost 7-8 flights, 3.6 ms, the control tick's longest
    phase).

    The drag law a = g - |v| v / L has no scale but L: in units of L and sqrt(g L) the flights of
    one elevation form a one-parameter family in the launch height, so one table of flights with
    L = 1 serves every aerodynamic length.
    """

    _HEIGHTS = np.linspace(0.0, 1.2, 13)  # launch height / L (steps of 0.1: guesses within 0.6 %, 7 rows gave 2.7 %)
    _SPEEDS = np.geomspace(0.5, 25.0, 24)  # launch speed / sqrt(g L)

    def __init__(self, elevation_deg: float) -> None:
        self.elevation_deg = float(elevation_deg)
        elevation = math.radians(self.elevation_deg)
        unit_speed = math.sqrt(GRAVITY)  # sqrt(g L) at L = 1
        self._ranges = np.array(
            [[planar_flight(h, s * unit_speed, elevation, 1.0, 0.0).range_m for s in self._SPEEDS] for h in self._HEIGHTS]
        )  # (heights, speeds), rising along the speeds

    def speed_for(self, h0: float, distance: float, aero_length: float) -> float:
        h = min(max(h0 / aero_length, float(self._HEIGHTS[0])), float(self._HEIGHTS[-1]))
        i = min(int(np.searchsorted(self._HEIGHTS, h, side="right")) - 1, len(self._HEIGHTS) - 2)
        w = (h - self._HEIGHTS[i]) / (self._HEIGHTS[i + 1] - self._HEIGHTS[i])
        d = distance / aero_length
        lo = float(np.interp(d, self._ranges[i], self._SPEEDS))
        hi = float(np.interp(d, self._ranges[i + 1], self._SPEEDS))
        return float((lo + w * (hi - lo)) * math.sqrt(GRAVITY * aero_length))  # a Python float: numpy scalars would slow the flights 2.5x


@functools.lru_cache(maxsize=4)
def range_table(elevation_deg: float) -> RangeTable:
    """The table of one elevation, built once per process (~0.1 s)."""
    return RangeTable(elevation_deg)


def _speed_for_range(
    h0: float, elevation: float, aero_length: float, distance: float, net_range: float, guess: float, spread: float = 0.07
) -> tuple[float, PlanarShot]:
    """Launch speed whose flight lands ``distance`` away (Illinois method on a bracket ``spread``
    either side of the guess)."""
    lo, hi = _SPEED_MIN, _SPEED_MAX
    s0 = min(max(guess, lo * 1.01), hi * 0.99)
    # A tight bracket around the warm start saves most of the flights.
    a, b = s0 * (1.0 - spread), s0 * (1.0 + spread)
    fa_shot = planar_flight(h0, a, elevation, aero_length, net_range)
    fb_shot = planar_flight(h0, b, elevation, aero_length, net_range)
    fa, fb = fa_shot.range_m - distance, fb_shot.range_m - distance
    if fa > 0.0:
        a, fa_shot = lo, planar_flight(h0, lo, elevation, aero_length, net_range)
        fa = fa_shot.range_m - distance
    if fb < 0.0:
        b, fb_shot = hi, planar_flight(h0, hi, elevation, aero_length, net_range)
        fb = fb_shot.range_m - distance
    if fa > 0.0:
        return a, fa_shot
    if fb < 0.0:
        return b, fb_shot  # out of range even at the top speed: the longest return
    # Illinois stops as soon as the landing is within a centimetre; scipy's brentq must shrink the
    # speed bracket instead and takes ~50% more flights (13 against 8.4 a plan, measured), and
    # this runs in the control loop.
    side = 0
    best = (abs(fa), a, fa_shot) if abs(fa) < abs(fb) else (abs(fb), b, fb_shot)
    for _ in range(30):
        c = (a * fb - b * fa) / (fb - fa)
        shot = planar_flight(h0, c, elevation, aero_length, net_range)
        fc = shot.range_m - distance
        if abs(fc) < best[0]:
            best = (abs(fc), c, shot)
        if abs(fc) < 0.01:
            break
        if fc * fb > 0.0:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
    return best[1], best[2]


def plan_return(
    p_hit: np.ndarray,
    aero_length: float,
    target_xy: tuple[float, float],
    net_clearance_m: float,
    elevation_deg: float,
    speed_guess: float = 15.0,
    table: RangeTable | None = None,
) -> ReturnShot:
    """The return velocity from ``p_hit`` (world) landing on ``target_xy`` over the net; ``table``
    (of the first elevation) gives the first speed guess, ``speed_guess`` the others'."""
    x0, y0, h0 = float(p_hit[0]), float(p_hit[1]), max(float(p_hit[2]), 0.05)
    dx, dy = float(target_xy[0]) - x0, float(target_xy[1]) - y0
    distance = math.hypot(dx, dy)
    ux, uy = dx / distance, dy / distance
    net_range = -x0 / ux if ux > 1e-6 and x0 < 0.0 else 0.0
    y_net = y0 + uy * net_range
    tape = net_height(y_net)
    first_deg = elevation_deg = float(elevation_deg)
    while True:
        elevation = math.radians(elevation_deg)
        last = elevation_deg + _ELEVATION_STEP_DEG > _ELEVATION_MAX_DEG
        # Gravity only ever bends the flight down (drag acts along it): it stays under its launch
        # line, so an elevation whose line passes under the tape cannot clear it (a hit at the net).
        if net_range > 0.0 and h0 + net_range * math.tan(elevation) < tape + net_clearance_m:
            if not last:
                elevation_deg += _ELEVATION_STEP_DEG
                continue
            elevation_deg = first_deg  # none can: the first elevation's shot, the cheapest, marked infeasible
            elevation = math.radians(elevation_deg)
        if table is not None and table.elevation_deg == elevation_deg:
            guess = table.speed_for(h0, distance, aero_length)
            speed, shot = _speed_for_range(h0, elevation, aero_length, distance, net_range, guess, _TABLE_SPREAD)
        else:
            speed, shot = _speed_for_range(h0, elevation, aero_length, distance, net_range, speed_guess)
        clearance = shot.height_at_m - tape if net_range > 0.0 else math.inf
        clears = clearance >= net_clearance_m
        if clears or last:
            break
        elevation_deg += _ELEVATION_STEP_DEG
        speed_guess = speed
    c, s = math.cos(elevation), math.sin(elevation)
    velocity = np.array((speed * c * ux, speed * c * uy, speed * s))
    landing_xy = np.array((x0 + shot.range_m * ux, y0 + shot.range_m * uy))
    return ReturnShot(
        velocity=velocity,
        speed=speed,
        elevation_rad=elevation,
        landing_xy=landing_xy,
        net_clearance_m=clearance,
        feasible=clears and abs(shot.range_m - distance) < 0.05,
    )
