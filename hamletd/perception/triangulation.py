"""From left/right pixel detections to world points: pairing, epipolar matching, triangulation.

Views are paired by timestamp (at most cameras.max_pair_skew_us apart). Within a pair, every left
detection is matched to right detections near its epipolar line (undistorted pixels, symmetric
distance), best first; false detections rarely fall on the line, and those that do usually
triangulate outside the court volume or behind a camera, and are dropped. Matching is not forced
one to one: a false detection nearer the line than the shuttle would otherwise steal its partner.
Whatever remains is a candidate (at most max_blobs_per_frame); the tracker's gate picks the
shuttle among them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from calibration.rig_file import StereoRig
from hamletd.config import HamletConfig
from hamletd.core.court import HALF_LENGTH, HALF_WIDTH_DOUBLES
from hamletd.perception.measurement import Measurement
from hamletd.perception.stereo_uncertainty import TriangulationUncertainty
from hamletd.core.devices import CameraView, StereoSample

MAX_HEIGHT_M = 12.0  # hall ceilings; nothing flies higher


@dataclass(frozen=True)
class StereoFrame:
    """Detections of the left and right camera at (about) one instant."""

    t_ns: int
    left: np.ndarray  # (k, 2) raw pixels
    right: np.ndarray  # (m, 2) raw pixels


def _skew_matrix(t: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])


def pair_views(samples: list[StereoSample], max_skew_ns: int) -> list[tuple[int, CameraView, CameraView]]:
    """Left and right views matched by exposure time, nearest first, each used once, time ordered.

    A sample's own partner is usually the match; across samples, a late right view can still meet
    its left one. Views with no partner within ``max_skew_ns`` are not triangulated.
    """
    if len(samples) == 1:  # the usual tick: one sample, its own pair (the search below gives the same)
        left, right = samples[0].left, samples[0].right
        return [((left.t_ns + right.t_ns) // 2, left, right)] if abs(left.t_ns - right.t_ns) <= max_skew_ns else []
    lefts = sorted((s.left for s in samples), key=lambda v: v.t_ns)
    rights = sorted((s.right for s in samples), key=lambda v: v.t_ns)
    options = sorted(
        (abs(l.t_ns - r.t_ns), i, j)
        for i, l in enumerate(lefts)
        for j, r in enumerate(rights)
        if abs(l.t_ns - r.t_ns) <= max_skew_ns
    )
    used_l: set[int] = set()
    used_r: set[int] = set()
    pairs = []
    for _, i, j in options:
        if i in used_l or j in used_r:
            continue
        used_l.add(i)
        used_r.add(j)
        pairs.append(((lefts[i].t_ns + rights[j].t_ns) // 2, lefts[i], rights[j]))
    pairs.sort(key=lambda p: p[0])
    return pairs


class StereoTriangulator:
    def __init__(self, rig: StereoRig, config: HamletConfig) -> None:
        pc = config.perception
        self._rig = rig
        self._P1, self._P2 = rig.projection_matrices()
        # Fundamental matrix between undistorted pixels: x_r^T F x_l = 0.
        self._F = (np.linalg.inv(rig.K2).T @ _skew_matrix(rig.T) @ rig.R @ np.linalg.inv(rig.K1)).tolist()
        self._max_epipolar = pc.max_epipolar_px
        self._max_candidates = pc.max_blobs_per_frame
        self._uncertainty = TriangulationUncertainty(
            rig.camera_centres_world(), (float(rig.K1[0, 0]), float(rig.K2[0, 0])), pc.pixel_sigma_px, pc.position_floor_m
        )
        m = pc.volume_margin_m
        self._lo = (-HALF_LENGTH - m, -HALF_WIDTH_DOUBLES - m, -0.5)
        self._hi = (HALF_LENGTH + m, HALF_WIDTH_DOUBLES + m, MAX_HEIGHT_M)
        # depth of a world point in each camera: row 3 of [R | T]
        self._depth_rows = [
            (tuple(float(c) for c in rig.R_world[2]), float(rig.T_world[2])),
            (tuple(float(c) for c in rig.R_world_right[2]), float(rig.T_world_right[2])),
        ]

    @property
    def uncertainty(self) -> TriangulationUncertainty:
        return self._uncertainty

    def _undistort(self, pts: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
        """(n, 1, 2) undistorted pixels: the layout cv2 returns, and takes for triangulation."""
        return cv2.undistortPoints(pts.reshape(-1, 1, 2), K, D, None, None, K)  # positional: cv2 parses keywords slowly

    def _epipolar_distances(self, left: list[list[float]], right: list[list[float]]) -> list[tuple[float, int, int]]:
        """(distance, i, j) of every left/right pair within max_epipolar_px of each other's
        epipolar line (symmetric distance, undistorted pixels), in plain floats: a frame has a
        handful of detections and per-call numpy overhead would dominate."""
        (f00, f01, f02), (f10, f11, f12), (f20, f21, f22) = self._F
        # F x_l: line (a, b, c) in the right image; only its normal's length is needed of F^T x_r
        lines_r = [(f00 * u + f01 * v + f02, f10 * u + f11 * v + f12, f20 * u + f21 * v + f22) for u, v in left]
        norms_l = [math.hypot(f00 * u + f10 * v + f20, f01 * u + f11 * v + f21) or 1e-12 for u, v in right]
        out = []
        for i, (a, b, c) in enumerate(lines_r):
            nr = math.hypot(a, b) or 1e-12
            for j, (u, v) in enumerate(right):
                algebraic = abs(a * u + b * v + c)
                d = 0.5 * (algebraic / nr + algebraic / norms_l[j])
                if d <= self._max_epipolar:
                    out.append((d, i, j))
        out.sort()
        return out

    def triangulate(self, frame: StereoFrame) -> list[Measurement]:
        """Candidate shuttle positions of one stereo frame, best epipolar agreement first."""
        if len(frame.left) == 0 or len(frame.right) == 0:
            return []
        left = self._undistort(frame.left, self._rig.K1, self._rig.D1)
        right = self._undistort(frame.right, self._rig.K2, self._rig.D2)
        matches = self._epipolar_distances(left.reshape(-1, 2).tolist(), right.reshape(-1, 2).tolist())
        if not matches:
            return []
        if len(matches) == len(left) == len(right) == 1:
            X = cv2.triangulatePoints(self._P1, self._P2, left, right)  # the usual frame: no gather needed
        else:
            X = cv2.triangulatePoints(self._P1, self._P2, left[[m[1] for m in matches]], right[[m[2] for m in matches]])
        out: list[Measurement] = []
        for x, y, z, w in X.T.tolist():
            if len(out) >= self._max_candidates:
                break
            if w == 0.0 or not math.isfinite(w):
                continue
            p = (x / w, y / w, z / w)
            if not self._plausible(p):
                continue
            out.append(Measurement(t_ns=frame.t_ns, p=np.array(p), cov=self._uncertainty.covariance(p)))
        return out

    def _plausible(self, p: tuple[float, float, float]) -> bool:
        """Finite, inside the court volume, in front of both cameras."""
        (x, y, z), (x0, y0, z0), (x1, y1, z1) = p, self._lo, self._hi
        if not (x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1):  # NaN fails too; an infinity is out of range
            return False
        for (r0, r1, r2), t in self._depth_rows:
            if r0 * x + r1 * y + r2 * z + t <= 0.0:
                return False
        return True
