"""Events of the predicted flight F^_o(t; theta): its landing and hit point, found on plain floats.

The predictor evaluates a whole remaining flight every frame (200 Hz), so ``landing_and_hit`` is
the hot path: drag-sized steps of the plain-float drag law (``drag_law.rk4_step_scalar``), the
crossing located on the cubic Hermite of z between two steps, then the state there from one exact
RK4 sub-step. ``first_crossing`` and ``landing`` are the fine reference on numpy (fixed 5 ms
steps), the yardstick of tests and tools.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from hamletd.core.flight_numerics import State, hermite_crossing
from hamletd.perception.drag_law import STEP_DRAG_FRACTION, drag_step_size, rk4_step, rk4_step_scalar, step_for_speed


@dataclass(frozen=True)
class Event:
    """A crossing of the predicted flight: seconds after the state it was searched from, and the state."""

    dt: float
    state: State


def _crossing_event(s0: State, s1: State, t0: float, h: float, level: float, aero_length: float) -> Event:
    u = hermite_crossing(s0[2], s0[5] * h, s1[2], s1[5] * h, level)
    return Event(t0 + u * h, rk4_step_scalar(*s0, u * h, aero_length))


def landing_and_hit(s: State, aero_length: float, hit_height: float, t_max: float) -> tuple[Event | None, Event | None]:
    """First floor contact, and the first descending pass of ``hit_height`` on the robot's half (x < 0),
    of the flight starting at ``s``; one integration pass serves both."""
    hit: Event | None = None
    hit_searching = True
    if s[2] <= 0.0:
        return None, None
    t = 0.0
    # The state in locals and the drag span computed once: a flight is 12-40 steps every frame, and
    # the calls and tuple indexing around each ~1.6 us step cost ~10% of the search.
    drag_span = STEP_DRAG_FRACTION * aero_length
    x, y, z, vx, vy, vz = s
    while t < t_max:
        h = step_for_speed(math.sqrt(vx * vx + vy * vy + vz * vz), drag_span)
        nxt = rk4_step_scalar(x, y, z, vx, vy, vz, h, aero_length)
        next_z = nxt[2]
        if hit_searching and z > hit_height >= next_z:
            event = _crossing_event((x, y, z, vx, vy, vz), nxt, t, h, hit_height, aero_length)
            # The descending pass happens once: on the opponent's half there is no hit for us.
            hit = event if event.state[0] < 0.0 else None
            hit_searching = False
        if next_z <= 0.0:
            return _crossing_event((x, y, z, vx, vy, vz), nxt, t, h, 0.0, aero_length), hit
        x, y, z, vx, vy, vz = nxt
        t += h
    return None, hit


def past_descending_crossing(s: State, aero_length: float, level: float, t_back_max: float) -> Event | None:
    """When the flight at ``s`` is below ``level`` and descending, where it passed ``level`` earlier
    (dt < 0), integrating backwards at most ``t_back_max`` seconds; None if it did not."""
    if s[2] >= level or s[5] >= 0.0:
        return None
    t = 0.0
    while -t < t_back_max:
        h = min(drag_step_size(s, aero_length), t_back_max + t)
        prev = rk4_step_scalar(*s, -h, aero_length)
        if prev[5] >= 0.0 and prev[2] < level:
            return None  # the apex was below the level
        if prev[2] >= level:
            # Search forward from the earlier state so the crossing is the descending one.
            u = hermite_crossing(prev[2], prev[5] * h, s[2], s[5] * h, level)
            return Event(t - h + u * h, rk4_step_scalar(*prev, u * h, aero_length))
        s = prev
        t -= h
    return None


@dataclass(frozen=True)
class Crossing:
    """Where a flight passes a height: time after the start state, and the state there."""

    t: float
    state: np.ndarray


def first_crossing(
    state: np.ndarray,
    aero_length: float,
    z_level: float,
    descending: bool = True,
    dt: float = 5e-3,
    t_max: float = 6.0,
) -> Crossing | None:
    """First time the flight passes ``z_level`` (downwards if ``descending``), or None within t_max."""
    s = np.array(state, dtype=float)
    t = 0.0
    while t < t_max:
        nxt = rk4_step(s, dt, aero_length)
        crosses = (s[2] > z_level >= nxt[2]) if descending else (s[2] < z_level <= nxt[2]) or (s[2] > z_level >= nxt[2])
        if crosses:
            tau = hermite_crossing(s[2], s[5] * dt, nxt[2], nxt[5] * dt, z_level) * dt
            return Crossing(t + tau, rk4_step(s, tau, aero_length) if tau > 0 else s)
        s = nxt
        t += dt
    return None


def landing(state: np.ndarray, aero_length: float, dt: float = 5e-3, t_max: float = 6.0) -> Crossing | None:
    """First floor contact (z = 0) of the flight."""
    return first_crossing(state, aero_length, 0.0, descending=True, dt=dt, t_max=t_max)
