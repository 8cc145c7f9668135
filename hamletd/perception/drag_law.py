"""The predictor's flight model F^_o: SPEC's drag law a = g - |v| v / L, and how it is stepped.

A feather shuttle flies a drag-dominated path with the aerodynamic length L (m) fitted per
shuttle (the paper's theta); its terminal speed is sqrt(g L). States are (x, y, z, vx, vy, vz) in
the world frame. Control (hit selection, the return shot) and telemetry (the drawn path) integrate
F^_o with these functions too. The simulator's true shuttle is its own model
(``sim_backend.shuttle.ShuttleForces``): this law is what the robot believes, not what the world does.

``rk4_step`` is the law on the generic integrator (``hamletd.core.flight_numerics``, numpy, any
batch shape). The hot loops use two fast paths of it on plain floats, tested against it:
``rk4_step_scalar`` (~1.5 us a step against ~45 us for numpy on one 6-vector, whose per-call
overhead dominates at this size) and ``rk4_step_planar``, the same in the flight's vertical plane.

The predictor's steps are sized to the drag time scale, h = STEP_DRAG_FRACTION * L / |v| capped at
MAX_STEP_S: against a 0.1 ms reference this puts landings within about 1 mm for L in [3.8, 5.5] m
and launch speeds up to 40 m/s, in 12-25 steps for a whole flight.
"""

from __future__ import annotations

import math
from math import sqrt

import numpy as np

from hamletd.core import flight_numerics
from hamletd.core.flight_numerics import State
from hamletd.core.physical_constants import GRAVITY

G_VEC = np.array([0.0, 0.0, -GRAVITY])
STEP_DRAG_FRACTION = 0.25
MAX_STEP_S = 0.07
MIN_STEP_S = 1e-4

PlanarState = tuple[float, float, float, float]  # r along the horizontal velocity, z, vr, vz


def drag_acceleration(v: np.ndarray, aero_length: float) -> np.ndarray:
    """SPEC flight model: a = g - |v| v / L (v of shape (..., 3))."""
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    return G_VEC - speed * v / aero_length


def terminal_speed(aero_length: float) -> float:
    return math.sqrt(GRAVITY * aero_length)


def rk4_step(state: np.ndarray, dt: float, aero_length: float) -> np.ndarray:
    """One RK4 step of the drag law on numpy states of shape (..., 6)."""

    def derivative(_t: float, s: np.ndarray) -> np.ndarray:
        out = np.empty_like(s)
        out[..., :3] = s[..., 3:]
        out[..., 3:] = drag_acceleration(s[..., 3:], aero_length)
        return out

    return flight_numerics.rk4_step(derivative, 0.0, state, dt)


def rk4_step_scalar(
    x: float, y: float, z: float, vx: float, vy: float, vz: float, dt: float, aero_length: float
) -> State:
    """``rk4_step`` of one state in plain floats (the fast path of the predictor, the EKF and the fits).

    ``s`` carries the sign of the drag (-|v| / L), which saves a negation per component.
    """
    k = -1.0 / aero_length
    h2 = 0.5 * dt
    s = sqrt(vx * vx + vy * vy + vz * vz) * k
    a1x, a1y, a1z = s * vx, s * vy, s * vz - GRAVITY
    v2x, v2y, v2z = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
    s = sqrt(v2x * v2x + v2y * v2y + v2z * v2z) * k
    a2x, a2y, a2z = s * v2x, s * v2y, s * v2z - GRAVITY
    v3x, v3y, v3z = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
    s = sqrt(v3x * v3x + v3y * v3y + v3z * v3z) * k
    a3x, a3y, a3z = s * v3x, s * v3y, s * v3z - GRAVITY
    v4x, v4y, v4z = vx + dt * a3x, vy + dt * a3y, vz + dt * a3z
    s = sqrt(v4x * v4x + v4y * v4y + v4z * v4z) * k
    a4x, a4y, a4z = s * v4x, s * v4y, s * v4z - GRAVITY
    w = dt / 6.0
    return (
        x + w * (vx + 2.0 * (v2x + v3x) + v4x),
        y + w * (vy + 2.0 * (v2y + v3y) + v4y),
        z + w * (vz + 2.0 * (v2z + v3z) + v4z),
        vx + w * (a1x + 2.0 * (a2x + a3x) + a4x),
        vy + w * (a1y + 2.0 * (a2y + a3y) + a4y),
        vz + w * (a1z + 2.0 * (a2z + a3z) + a4z),
    )


def rk4_step_planar(s: PlanarState, h: float, inv_l: float) -> PlanarState:
    """``rk4_step`` in the flight's vertical plane (inv_l = 1 / L), the fast path of control's planning.

    Drag acts along the velocity and gravity is vertical, so a flight stays in the vertical plane
    of its horizontal velocity: two coordinates describe it, a few microseconds a step.
    """
    r, z, vr, vz = s
    g = GRAVITY
    k = math.sqrt(vr * vr + vz * vz) * inv_l
    a1r, a1z = -k * vr, -g - k * vz
    v2r, v2z = vr + 0.5 * h * a1r, vz + 0.5 * h * a1z
    k = math.sqrt(v2r * v2r + v2z * v2z) * inv_l
    a2r, a2z = -k * v2r, -g - k * v2z
    v3r, v3z = vr + 0.5 * h * a2r, vz + 0.5 * h * a2z
    k = math.sqrt(v3r * v3r + v3z * v3z) * inv_l
    a3r, a3z = -k * v3r, -g - k * v3z
    v4r, v4z = vr + h * a3r, vz + h * a3z
    k = math.sqrt(v4r * v4r + v4z * v4z) * inv_l
    a4r, a4z = -k * v4r, -g - k * v4z
    h6 = h / 6.0
    return (
        r + h6 * (vr + 2.0 * v2r + 2.0 * v3r + v4r),
        z + h6 * (vz + 2.0 * v2z + 2.0 * v3z + v4z),
        vr + h6 * (a1r + 2.0 * a2r + 2.0 * a3r + a4r),
        vz + h6 * (a1z + 2.0 * a2z + 2.0 * a3z + a4z),
    )


def drag_step_size(s: State, aero_length: float) -> float:
    """A step a fixed fraction of the drag time scale L/|v| (accuracy argued in the module doc)."""
    _, _, _, vx, vy, vz = s
    return step_for_speed(math.sqrt(vx * vx + vy * vy + vz * vz), STEP_DRAG_FRACTION * aero_length)


def step_for_speed(speed: float, drag_span: float) -> float:
    """``drag_step_size`` at ``speed`` with ``drag_span`` = STEP_DRAG_FRACTION x L precomputed."""
    if speed * MAX_STEP_S <= drag_span:
        return MAX_STEP_S
    return max(drag_span / speed, MIN_STEP_S)


def propagate(s: State, duration: float, aero_length: float) -> State:
    """p^_o, v^_o after ``duration`` seconds (negative: backwards) in drag-sized steps (the predictor's)."""
    remaining = abs(duration)
    sign = 1.0 if duration >= 0.0 else -1.0
    while remaining > 0.0:
        h = min(drag_step_size(s, aero_length), remaining)
        s = rk4_step_scalar(*s, sign * h, aero_length)
        remaining -= h
    return s


def propagate_fixed_step(state: np.ndarray, duration: float, aero_length: float, dt: float = 1e-3) -> np.ndarray:
    """State after ``duration`` seconds in equal numpy steps <= dt: the fine reference."""
    if duration <= 0.0:
        return np.array(state, dtype=float)
    steps = max(1, math.ceil(duration / dt - 1e-9))
    h = duration / steps
    s = np.array(state, dtype=float)
    for _ in range(steps):
        s = rk4_step(s, h, aero_length)
    return s


def sample_states(state: np.ndarray, aero_length: float, dt: float, steps: int, until_floor: bool = False) -> np.ndarray:
    """World states (steps + 1, 6) every ``dt`` seconds from ``state`` (x, y, z, vx, vy, vz), stepped
    in the flight's plane; with ``until_floor`` they end at the first one at or below the floor
    (searches that have no use for a flight past its landing spend half their time there)."""
    x, y, z, vx, vy, vz = (float(v) for v in state)
    vh = math.hypot(vx, vy)
    ux, uy = (vx / vh, vy / vh) if vh > 1e-9 else (1.0, 0.0)
    inv_l = 1.0 / aero_length
    s: PlanarState = (0.0, z, vh, vz)
    out = np.empty((steps + 1, 6))
    for i in range(steps + 1):
        r, zz, vr, vzz = s
        out[i] = (x + r * ux, y + r * uy, zz, vr * ux, vr * uy, vzz)
        if until_floor and zz <= 0.0:
            return out[: i + 1]
        s = rk4_step_planar(s, dt, inv_l)
    return out
