"""How uncertain a triangulated point is: the error grows with distance, and most along the rays.

Each camera pins the point to its ray up to sigma_i = d_i * pixel_sigma / f across the ray (d_i:
distance from that camera) and says nothing along it. The information of both rays adds,
    I = sum_i (I3 - u_i u_i^T) / sigma_i^2,
so the covariance is I^-1 (linearised least-squares triangulation): depth error ~ d^2 / baseline,
lateral ~ d. A floor (calibration, court registration and centroid bias) is added isotropically.
Computed in plain floats: it runs for every candidate point, and 3x3 numpy calls cost more than
the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hamletd.perception.sym3 import adjugate

SINGULAR_VARIANCE = 1e2  # on the baseline itself depth is unknown: a variance that gates nothing


class TriangulationUncertainty:
    def __init__(self, centres: tuple[np.ndarray, np.ndarray], focal_px: tuple[float, float], pixel_sigma: float, floor_m: float):
        self._centres = tuple(tuple(float(c) for c in centre) for centre in centres)
        self._focal = tuple(float(f) for f in focal_px)
        self._pixel_sigma = float(pixel_sigma)
        self._floor_var = float(floor_m) ** 2

    def covariance(self, p: Sequence[float]) -> np.ndarray:
        """3x3 covariance (m^2) of a point triangulated at world position p."""
        px, py, pz = float(p[0]), float(p[1]), float(p[2])
        xx = yy = zz = xy = xz = yz = 0.0
        for (cx, cy, cz), focal in zip(self._centres, self._focal):
            rx, ry, rz = px - cx, py - cy, pz - cz
            d2 = rx * rx + ry * ry + rz * rz
            if d2 < 1e-12:
                continue
            sigma = math.sqrt(d2) * self._pixel_sigma / focal
            w = 1.0 / (sigma * sigma)
            # (I - u u^T) w with u = r / |r|
            wd = w / d2
            xx += w - wd * rx * rx
            yy += w - wd * ry * ry
            zz += w - wd * rz * rz
            xy -= wd * rx * ry
            xz -= wd * rx * rz
            yz -= wd * ry * rz
        (a00, a11, a22, a01, a02, a12), det = adjugate((xx, yy, zz, xy, xz, yz))
        f = self._floor_var
        if not det > 1e-12 * (xx * yy * zz + 1e-300):
            return np.eye(3) * (SINGULAR_VARIANCE + f)
        inv = 1.0 / det
        # flat, then reshaped: np.array of nested rows costs ~0.7 us more
        return np.array(
            (
                a00 * inv + f, a01 * inv, a02 * inv,
                a01 * inv, a11 * inv + f, a12 * inv,
                a02 * inv, a12 * inv, a22 * inv + f,
            )
        ).reshape(3, 3)
