"""The recursive estimate of theta: an extended Kalman filter on x = [p, v, k = 1/L].

Why a recursive filter and not a batch fit every frame: with no process noise an EKF on the drag
model is recursive nonlinear least squares of (p0, v0, L) linearised along the current estimate, at
a fixed cost per frame, where a Gauss-Newton fit over the whole flight costs O(n) integrations per
iteration. `hamletd bench predict` shows it within noise of a robust offline least-squares fit on
the same flights. k = 1/L enters the dynamics linearly (a = g - k |v| v), which keeps the filter
well behaved for an unknown L. White acceleration noise covers model error, and is raised during
the post-stroke turnover, where the drag law does not hold, so that those frames are forgotten
rather than bias the fit.

The measurement update is filterpy's (Joseph form). filterpy's ExtendedKalmanFilter class is not
used: its per-call copies cost ~45 us a frame against ~17 us for the same update through
``filterpy.kalman.update``, and the propagation here is nonlinear (RK4) anyway. (Written out for
H = [I3 0] the update is ~15 us cheaper and spares filterpy's import, whose package pulls in
scipy.stats, ~1.8 s of start-up; the library is kept: it is the project's Kalman filter.)
"""

from __future__ import annotations

import math
import struct

import numpy as np
from filterpy.kalman import update as kalman_update

from hamletd.core.flight_numerics import State
from hamletd.perception.drag_law import rk4_step_scalar
from hamletd.perception.sym3 import adjugate, quadratic_form

H_POSITION = np.hstack([np.eye(3), np.zeros((3, 4))])
MAX_SUBSTEP_S = 0.01  # longer gaps are bridged in substeps so the linearisation stays valid
_PACK_7X7 = struct.Struct("49d").pack


def _matrix_7x7(*values: float) -> np.ndarray:
    """A read-only 7x7 matrix of 49 floats in row order: packing them costs ~1.5 us where
    np.array of the list costs ~3.5 us, and the filter builds two of them every frame."""
    return np.frombuffer(_PACK_7X7(*values)).reshape(7, 7)


def drag_transition(v: tuple[float, float, float], k: float, dt: float) -> np.ndarray:
    """Phi = I + A dt + A^2 dt^2 / 2 of the drag model a = g - k |v| v about velocity v.

    A = [[0, I, 0], [0, Jv, Jk], [0, 0, 0]] with Jv = -k (|v| I + v v^T / |v|), Jk = -|v| v.
    Built in plain floats, written out: at 7x7 numpy's per-call overhead (or Python loops) would
    dominate. Read-only.
    """
    vx, vy, vz = v
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    if s > 1e-9:
        ks = -k / s
        a00, a11, a22 = -k * s + ks * vx * vx, -k * s + ks * vy * vy, -k * s + ks * vz * vz
        a01, a02, a12 = ks * vx * vy, ks * vx * vz, ks * vy * vz
    else:
        a00 = a11 = a22 = a01 = a02 = a12 = 0.0
    jx, jy, jz = -s * vx, -s * vy, -s * vz  # Jk
    # Jv^2 (symmetric) and Jv Jk
    b00, b11, b22 = a00 * a00 + a01 * a01 + a02 * a02, a01 * a01 + a11 * a11 + a12 * a12, a02 * a02 + a12 * a12 + a22 * a22
    b01 = a00 * a01 + a01 * a11 + a02 * a12
    b02 = a00 * a02 + a01 * a12 + a02 * a22
    b12 = a01 * a02 + a11 * a12 + a12 * a22
    cx, cy, cz = a00 * jx + a01 * jy + a02 * jz, a01 * jx + a11 * jy + a12 * jz, a02 * jx + a12 * jy + a22 * jz
    h = 0.5 * dt * dt
    # rows of p: [I, I dt + Jv h, Jk h]; of v: [0, I + Jv dt + Jv^2 h, Jk dt + Jv Jk h]; of k: [0, 0, 1]
    return _matrix_7x7(
        1.0, 0.0, 0.0, h * a00 + dt, h * a01, h * a02, h * jx,
        0.0, 1.0, 0.0, h * a01, h * a11 + dt, h * a12, h * jy,
        0.0, 0.0, 1.0, h * a02, h * a12, h * a22 + dt, h * jz,
        0.0, 0.0, 0.0, 1.0 + dt * a00 + h * b00, dt * a01 + h * b01, dt * a02 + h * b02, dt * jx + h * cx,
        0.0, 0.0, 0.0, dt * a01 + h * b01, 1.0 + dt * a11 + h * b11, dt * a12 + h * b12, dt * jy + h * cy,
        0.0, 0.0, 0.0, dt * a02 + h * b02, dt * a12 + h * b12, 1.0 + dt * a22 + h * b22, dt * jz + h * cz,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    )


def white_acceleration_noise(dt: float, accel_psd: float, k_psd: float) -> np.ndarray:
    """Q of a white acceleration (psd (m/s^2)^2/Hz) on each axis and a random walk on k (read-only)."""
    a, b, c = accel_psd * dt**3 / 3.0, accel_psd * dt**2 / 2.0, accel_psd * dt
    return _matrix_7x7(
        a, 0.0, 0.0, b, 0.0, 0.0, 0.0,
        0.0, a, 0.0, 0.0, b, 0.0, 0.0,
        0.0, 0.0, a, 0.0, 0.0, b, 0.0,
        b, 0.0, 0.0, c, 0.0, 0.0, 0.0,
        0.0, b, 0.0, 0.0, c, 0.0, 0.0,
        0.0, 0.0, b, 0.0, 0.0, c, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, k_psd * dt,
    )


class DragEKF:
    """State x (7,), covariance P (7, 7); propagation by RK4 of the drag model, position updates."""

    def __init__(self, x: np.ndarray, P: np.ndarray, k_bounds: tuple[float, float]) -> None:
        self.x = np.asarray(x, dtype=float).reshape(7).copy()
        self.P = np.asarray(P, dtype=float).copy()
        self.y = np.zeros(3)  # the last innovation
        self._k_min, self._k_max = k_bounds

    def state(self) -> State:
        x0, x1, x2, x3, x4, x5, _ = self.x.tolist()
        return (x0, x1, x2, x3, x4, x5)

    @property
    def k(self) -> float:
        return float(self.x[6])

    def advance(self, dt: float, accel_psd: float) -> None:
        """Propagate the estimate and its covariance by dt seconds (dt >= 0)."""
        if dt <= 0.0:
            return
        n = max(1, math.ceil(dt / MAX_SUBSTEP_S - 1e-9))
        h = dt / n
        # built per call, not cached: frame intervals jitter, so h (the key) differs every frame
        q = white_acceleration_noise(h, accel_psd, 0.0)
        for _ in range(n):
            x, y, z, vx, vy, vz, k = self.x.tolist()
            phi = drag_transition((vx, vy, vz), k, h)
            self.x[:6] = rk4_step_scalar(x, y, z, vx, vy, vz, h, 1.0 / k)
            self.P = np.dot(np.dot(phi, self.P), phi.T) + q  # np.dot: less dispatch than @, same BLAS result

    def gate_distance_sq(self, z: np.ndarray, R: np.ndarray) -> float:
        """Squared Mahalanobis distance of a position measurement from the prediction (plain floats:
        it runs for every candidate, and numpy's 3x3 solve costs several times the arithmetic)."""
        (p00, p01, p02), (_, p11, p12), (_, _, p22) = self.P[:3, :3].tolist()
        (r00, r01, r02), (_, r11, r12), (_, _, r22) = R.tolist()
        adj, det = adjugate((p00 + r00, p11 + r11, p22 + r22, p01 + r01, p02 + r02, p12 + r12))
        if det == 0.0:
            raise np.linalg.LinAlgError("singular innovation covariance")
        zx, zy, zz = z.tolist()
        px, py, pz = self.x[:3].tolist()
        return quadratic_form(adj, zx - px, zy - py, zz - pz) / det

    def fuse(self, z: np.ndarray, R: np.ndarray) -> None:
        """Measurement update with a position z (world frame) of covariance R; k kept physical."""
        self.y = z - self.x[:3]
        self.x, self.P = kalman_update(self.x, self.P, z, R, H_POSITION)
        self.x[6] = min(max(self.x.item(6), self._k_min), self._k_max)
