"""Tracking the shuttle's current flight: acquisition, outlier gating, dropouts, new flights.

Fed one frame at a time (a frame time and the candidate points triangulated for it, possibly none,
possibly false ones), in time order. Per frame: the DragEKF is advanced to the frame, the candidate
with the smallest Mahalanobis distance inside the gate is fused, the others are kept as evidence of
a new flight. A flight starts from three consistent unexplained points (acquisition.py): from
nothing (a serve, the start), or while a track is missing frames (a stroke or a reversal moved the
shuttle off the predicted path). A flight ends when it reaches the floor or after a dropout longer
than max_gap_s.

The stated measurement covariance may be optimistic (blur, a worse calibration than believed), and
a gate on a too small covariance would throw the real shuttle away. So the covariance is scaled by a
factor (>= 1) that keeps the median normalised innovation where a chi-square of 3 dof has it;
outliers and false candidates do not move a median.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from hamletd.core.clock import NS_PER_S
from hamletd.config.perception import PerceptionConfig
from hamletd.core.physical_constants import GRAVITY
from hamletd.perception.acquisition import AcquisitionLimits, Point, find_flight_start
from hamletd.perception.drag_ekf import DragEKF
from hamletd.perception.measurement import Measurement

MAX_UNEXPLAINED = 32  # bounds the acquisition search (and its cost) whatever the input
CHI2_3DOF_MEDIAN = 2.366
NOISE_SCALE_WINDOW = 15
NOISE_SCALE_MIN_SAMPLES = 8
NOISE_SCALE_MAX = 100.0
NOISE_SCALE_GAIN = 0.25  # exponent of each multiplicative correction: smooth, no oscillation
TURNOVER_CORRELATION_S = 0.005  # the turnover's unexplained acceleration stays for about a frame


def _all_finite(a: np.ndarray) -> bool:
    # A finite sum means finite entries: one reduction per frame, the elementwise test only if it
    # overflowed. np.add.reduce is ndarray.sum without its Python wrapper (about half its cost here).
    return math.isfinite(np.add.reduce(a, axis=None)) or bool(np.isfinite(a).all())


class FlightTracker:
    def __init__(self, config: PerceptionConfig) -> None:
        self._cfg = config
        self._k0 = 1.0 / config.aero_length_init_m
        # sigma of k = 1/L from sigma of L (first order)
        self._k0_sigma = config.aero_length_sigma_m / config.aero_length_init_m**2
        self._k_bounds = (1.0 / config.aero_length_max_m, 1.0 / config.aero_length_min_m)
        self._gate_sq = config.gate_sigma**2
        self._limits = AcquisitionLimits(
            window_ns=int(config.acquire_window_s * NS_PER_S),
            min_speed=config.min_flight_speed_mps,
            max_speed=config.max_flight_speed_mps,
            k_max=self._k_bounds[1],
            gate_sigma=config.gate_sigma,
        )
        self._max_gap_ns = int(config.max_gap_s * NS_PER_S)
        self._turnover_ns = int(config.turnover_s * NS_PER_S)
        self.ekf: DragEKF | None = None
        self.flight_id = 0
        self.flight_started_ns: int | None = None
        self.t_ns: int | None = None  # time of the filter's state
        self.last_fused_ns: int | None = None
        self.n_fused = 0
        self.misses = 0
        self.updated = False
        self.noise_scale = 1.0
        self._innovations: deque[float] = deque(maxlen=NOISE_SCALE_WINDOW)
        self._innovation_sq_sum = 0.0
        self._unexplained: list[Point] = []

    # -- queries ------------------------------------------------------------------------------
    @property
    def tracking(self) -> bool:
        return self.ekf is not None

    @property
    def residual_rms_m(self) -> float:
        """RMS distance of the fused points from where the filter expected them."""
        return math.sqrt(self._innovation_sq_sum / self.n_fused) if self.n_fused else 0.0

    # -- one frame ----------------------------------------------------------------------------
    def step(self, t_ns: int, candidates: Sequence[Measurement]) -> None:
        """Process the frame at ``t_ns`` (not earlier than the previous one) and its candidates."""
        self.updated = False
        if self.ekf is not None:
            try:
                self._advance(t_ns)
                best = self._best_candidate(candidates)
                if best is not None:
                    self._fuse(best)
                    candidates = [c for c in candidates if c is not best]
                else:
                    self.misses += 1
                healthy = _all_finite(self.ekf.x) and _all_finite(self.ekf.P)
            except np.linalg.LinAlgError:
                healthy = False
            if not healthy or self._track_over(t_ns):
                # a filter that lost its numbers is no track: the next consistent points start anew
                self._end_flight()
        if candidates:
            self._consider_new_flight(candidates)

    def expire(self, t_ns: int) -> None:
        """End the flight if nothing was fused for longer than max_gap_s before ``t_ns``."""
        if self.ekf is not None and self.last_fused_ns is not None and t_ns - self.last_fused_ns > self._max_gap_ns:
            self._end_flight()

    def _advance(self, t_ns: int) -> None:
        assert self.ekf is not None and self.t_ns is not None
        dt = (t_ns - self.t_ns) / NS_PER_S
        if dt <= 0.0:
            return
        self.ekf.advance(dt, self._accel_psd(t_ns))
        self.t_ns = t_ns

    def _accel_psd(self, t_ns: int) -> float:
        """Unexplained acceleration: model error, plus the turnover early in a flight, whose
        size scales with the drag k |v|^2."""
        psd = self._cfg.model_accel_psd
        assert self.ekf is not None and self.flight_started_ns is not None
        if t_ns - self.flight_started_ns < self._turnover_ns and self._cfg.turnover_accel_ratio > 0.0:
            vx, vy, vz = self.ekf.x[3:6].tolist()
            drag = self.ekf.k * (vx * vx + vy * vy + vz * vz)
            psd += (self._cfg.turnover_accel_ratio * drag) ** 2 * TURNOVER_CORRELATION_S
        return psd

    def _best_candidate(self, candidates: Sequence[Measurement]) -> Measurement | None:
        assert self.ekf is not None
        best, best_d2 = None, math.inf
        for c in candidates:
            d2 = self.ekf.gate_distance_sq(c.p, self._noise_cov(c))
            if d2 < best_d2:
                best, best_d2 = c, d2
        if best is None:
            return None
        self._adapt_noise_scale(best_d2)
        return best if best_d2 <= self._gate_sq else None

    def _noise_cov(self, m: Measurement) -> np.ndarray:
        """The measurement's covariance as the filter takes it: scaled by noise_scale (at 1, the
        usual case, the stated one itself: no copy)."""
        return m.cov if self.noise_scale == 1.0 else self.noise_scale * m.cov

    def _adapt_noise_scale(self, d2: float) -> None:
        self._innovations.append(d2)
        if len(self._innovations) < NOISE_SCALE_MIN_SAMPLES:
            return
        median = sorted(self._innovations)[len(self._innovations) // 2]
        scale = self.noise_scale * (median / CHI2_3DOF_MEDIAN) ** NOISE_SCALE_GAIN
        self.noise_scale = min(max(scale, 1.0), NOISE_SCALE_MAX)

    def _fuse(self, m: Measurement) -> None:
        assert self.ekf is not None
        self.ekf.fuse(m.p, self._noise_cov(m))
        self._innovation_sq_sum += float(self.ekf.y @ self.ekf.y)
        self.n_fused += 1
        self.misses = 0
        self.last_fused_ns = m.t_ns
        self.updated = True

    def _track_over(self, t_ns: int) -> bool:
        assert self.ekf is not None and self.last_fused_ns is not None
        if t_ns - self.last_fused_ns > self._max_gap_ns:
            return True
        z, vz = float(self.ekf.x[2]), float(self.ekf.x[5])
        return z <= self._cfg.landed_height_m and vz < 0.0

    def _end_flight(self) -> None:
        self.ekf = None
        self.t_ns = None
        self.misses = 0

    # -- new flights --------------------------------------------------------------------------
    def _consider_new_flight(self, candidates: Sequence[Measurement]) -> None:
        """Start a flight from the most consistent triple ending in one of this frame's unexplained
        candidates (all of them weighed, so a decoy listed first cannot win), else remember them."""
        points = [Point.of(m) for m in candidates]
        horizon = points[0].t_ns - self._limits.window_ns
        self._unexplained = [p for p in self._unexplained if p.t_ns >= horizon][-MAX_UNEXPLAINED:]
        if self.ekf is None or self.misses >= self._cfg.new_flight_misses:
            best = None
            for point in points:
                found = find_flight_start(self._unexplained, point, self._limits)
                if found is not None and (best is None or found[0] < best[0]):
                    best = found
            if best is not None:
                self._unexplained = []
                self._start_flight(best[1])
                return
        self._unexplained.extend(points)

    def _start_flight(self, triple: tuple[Point, Point, Point]) -> None:
        """A new flight from its first three points: the EKF starts at the first with the chord's
        velocity (its variance covering noise and the largest plausible acceleration), then fuses
        the other two like any later point."""
        first, last = triple[0], triple[2]
        span = (last.t_ns - first.t_ns) / NS_PER_S
        v = [(last.p[i] - first.p[i]) / span for i in range(3)]
        speed = math.sqrt(sum(c * c for c in v))
        accel = GRAVITY + 3.0 * self._k_bounds[1] * speed * speed
        v_var = (first.sigma**2 + last.sigma**2) / span**2 + (accel * span) ** 2
        P = np.zeros((7, 7))
        P[:3, :3] = first.source.cov
        P[3:6, 3:6] = np.eye(3) * v_var
        P[6, 6] = self._k0_sigma**2
        self.ekf = DragEKF(np.array([*first.p, *v, self._k0]), P, self._k_bounds)
        self.flight_id += 1
        self.flight_started_ns = first.t_ns
        self.t_ns = first.t_ns
        self.last_fused_ns = first.t_ns
        self.n_fused = 1
        self.misses = 0
        # noise_scale is the sensor's, not the flight's: it carries over
        self._innovation_sq_sum = 0.0
        for point in triple[1:]:
            self._advance(point.t_ns)
            self._fuse(point.source)
