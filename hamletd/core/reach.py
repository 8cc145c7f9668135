"""What the robot can physically reach: the arm's reach band from the URDF and the chassis'
time-optimal motion. Both sides use it: the simulator's reachability oracle
(``sim_backend.reachability``) and hit selection (``hamletd.control.hit_selection``).

Reach band: the racket face centre's positions over the arm's joint ranges, sampled by forward
kinematics of the URDF chain from the chassis link to ``racket_face``, as (height, horizontal
distance from the chassis centre). Per height bin it keeps the largest distance; any azimuth
counts (the arm yaw, and the chassis heading, turn it).

Chassis motion: a point mass with |v| <= V and |a| <= A (the norms: the planner and the body
plant clip both in every direction alike), starting at p0 with velocity v0. A point p is
taken as reachable by time t when

  |p - p0 - v0 t| <= A t^2 / 2              (acceleration only: exact without a speed limit)
  |p - p0| <= D(t, |v0|)                     (speed only: accelerate at A up to V along the line, then coast)

D(t, s) = s t + A t^2 / 2 while s + A t <= V, else V t - (V - s)^2 / (2 A). Both are necessary
conditions, so the set is a (slight) superset of what the plant can do; from rest (v0 = 0) the
first is implied by the second and the set is exact: a disc of radius D(t, 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from hamletd.core.errors import InputError
from hamletd.core.robot_model import JOINT_NAMES, RACKET_FACE_LINK, ROBOT_LINK, joint_chain, read_urdf_joints

BIN_M = 0.05  # height bins of the reach band
# Samples per arm joint (JOINT_NAMES order): the pitches decide height and distance, so they are
# sampled finely; the yaw and the roll only turn the arm about axes that move it little.
_SAMPLES = (3, 25, 21, 3, 21)


def _rpy(rpy: np.ndarray) -> np.ndarray:
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], [-sp, cp * sr, cp * cr]]
    )


def _rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues rotations about ``axis`` by each angle: (n, 3, 3)."""
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * kx + (1.0 - c) * (kx @ kx)


@dataclass(frozen=True)
class ReachBand:
    """Where the racket face centre can be, relative to the chassis centre on the floor."""

    z_min: float  # lowest and highest face centre over the joint ranges (floor excluded)
    z_max: float
    radius: np.ndarray  # per height bin from z_min: largest horizontal distance from the chassis centre

    def max_radius(self, z: np.ndarray | float, margin: float = 0.0) -> np.ndarray:
        """Largest horizontal distance at which a point at height ``z`` meets the face, grown by
        ``margin`` (the racket head, the shuttle); -inf outside the band so grown."""
        z = np.asarray(z, dtype=float)
        index = np.floor((z - self.z_min) / BIN_M).astype(int)
        inside = (z >= self.z_min - margin) & (z <= self.z_max + margin)
        radius = self.radius[np.clip(index, 0, len(self.radius) - 1)] + margin
        return np.where(inside, radius, -np.inf)


@lru_cache(maxsize=4)
def reach_band(urdf_path: str) -> ReachBand:
    """The arm's reach band read from a URDF (cached: a few hundred thousand FK samples)."""
    path = Path(urdf_path)
    joints = read_urdf_joints(path)
    chain = joint_chain(joints, ROBOT_LINK, RACKET_FACE_LINK, path)
    grids = {}
    for name, count in zip(JOINT_NAMES, _SAMPLES):
        joint = joints.get(name)
        if joint is None or not (math.isfinite(joint.lower) and math.isfinite(joint.upper)):
            raise InputError(f"{path}: joint {name} missing or without finite limits")
        grids[name] = np.linspace(joint.lower, joint.upper, count)
    mesh = np.meshgrid(*(grids[n] for n in JOINT_NAMES), indexing="ij")
    q = {n: m.ravel() for n, m in zip(JOINT_NAMES, mesh)}
    n = mesh[0].size
    rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    pos = np.zeros((n, 3))
    for joint in chain:
        pos = pos + rot @ joint.origin_xyz
        rot = rot @ _rpy(joint.origin_rpy)
        if joint.kind in ("revolute", "continuous"):
            rot = rot @ _rotations(joint.axis, q[joint.name])
    z = pos[:, 2]
    keep = z > 0.0
    z, r = z[keep], np.hypot(pos[keep, 0], pos[keep, 1])
    z_min, z_max = float(z.min()), float(z.max())
    bins = int(math.floor((z_max - z_min) / BIN_M)) + 1
    radius = np.zeros(bins)
    np.maximum.at(radius, np.floor((z - z_min) / BIN_M).astype(int), r)
    # A bin's neighbours' samples lie within one bin of it: the sampling's gaps closed.
    widened = np.maximum(radius, np.maximum(np.r_[radius[1:], 0.0], np.r_[0.0, radius[:-1]]))
    return ReachBand(z_min, z_max, widened)


def straight_reach(t: np.ndarray, speed0: float, max_speed: float, max_accel: float) -> np.ndarray:
    """D(t, s): the farthest a chassis gets along a line in ``t`` seconds starting at speed s along it."""
    t = np.asarray(t, dtype=float)
    s = min(max(speed0, 0.0), max_speed)
    t_top = (max_speed - s) / max_accel
    return np.where(t <= t_top, s * t + 0.5 * max_accel * t * t, max_speed * t - (max_speed - s) ** 2 / (2.0 * max_accel))


def chassis_reaches(
    p0: np.ndarray, v0: np.ndarray, targets: np.ndarray, t: np.ndarray, slack: np.ndarray, max_speed: float, max_accel: float
) -> np.ndarray:
    """Whether the chassis, from ``p0`` (x, y) moving at ``v0``, can be within ``slack`` of each
    target (k, 2) by its time ``t`` (k,) seconds from now (module docstring: the model)."""
    p0, v0 = np.asarray(p0, dtype=float), np.asarray(v0, dtype=float)
    t = np.maximum(np.asarray(t, dtype=float), 0.0)
    coasting = np.linalg.norm(targets - p0 - v0 * t[:, None], axis=1)
    straight = np.linalg.norm(targets - p0, axis=1)
    return (coasting <= 0.5 * max_accel * t * t + slack) & (straight <= straight_reach(t, float(np.linalg.norm(v0)), max_speed, max_accel) + slack)


def _straight_time(distance: np.ndarray, speed0: float, max_speed: float, max_accel: float) -> np.ndarray:
    """The inverse of ``straight_reach``: the time D(t, s) takes to grow to ``distance``."""
    s = min(max(speed0, 0.0), max_speed)
    t_top = (max_speed - s) / max_accel
    d_top = s * t_top + 0.5 * max_accel * t_top * t_top
    accelerating = (np.sqrt(s * s + 2.0 * max_accel * np.minimum(distance, d_top)) - s) / max_accel
    return np.where(distance <= d_top, accelerating, (distance + (max_speed - s) ** 2 / (2.0 * max_accel)) / max_speed)


_WINDOW = 16  # grid times tried at once per target


def chassis_times(
    p0: np.ndarray, v0: np.ndarray, targets: np.ndarray, max_speed: float, max_accel: float, horizon_s: float = 4.0, dt: float = 0.01
) -> np.ndarray:
    """The least time (s, on a ``dt`` grid) in which the chassis reaches each target (k, 2); inf
    beyond ``horizon_s``.

    The answer is the first grid time at which ``chassis_reaches`` holds. Its speed-only condition
    grows with t, so no grid time before that condition's own time can pass: each target's search
    starts there (a grid point early, against rounding) and mostly ends in the first window, where
    trying the whole horizon cost hit selection half a millisecond per side.
    """
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    p0, v0 = np.asarray(p0, dtype=float), np.asarray(v0, dtype=float)
    times = np.arange(0.0, horizon_s + dt / 2, dt)
    n = len(times)
    straight = np.linalg.norm(targets - p0, axis=1)
    bound = _straight_time(straight, float(np.linalg.norm(v0)), max_speed, max_accel)
    first = np.clip(np.floor(np.minimum(bound, horizon_s + 1.0) / dt).astype(int) - 1, 0, n)
    result = np.full(len(targets), math.inf)
    pending = np.flatnonzero(first < n)
    start = first[pending]
    window = np.arange(_WINDOW)
    while pending.size:
        index = start[:, None] + window
        inside = index < n
        index = np.minimum(index, n - 1)
        m = len(pending)
        ok = chassis_reaches(p0, v0, np.repeat(targets[pending], _WINDOW, axis=0), times[index].ravel(), np.zeros(m * _WINDOW),
                             max_speed, max_accel).reshape(m, _WINDOW) & inside
        found = ok.any(axis=1)
        at = np.argmax(ok, axis=1)
        result[pending[found]] = times[index[found, at[found]]]
        more = ~found & (start + _WINDOW < n)
        pending, start = pending[more], start[more] + _WINDOW
    return result
