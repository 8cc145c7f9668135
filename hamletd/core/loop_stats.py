"""Per-loop timing statistics: wake lateness, start lateness, compute time, deadline misses, overruns.

Wake lateness is how late the executive woke for the tick (the pacer's jitter), the same for every
loop due on that tick. Start lateness adds the loops that ran before this one on the same tick:
it is when this loop's stages actually began.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Percentiles:
    p50: float
    p99: float
    max: float

    def as_dict(self) -> dict[str, float]:
        return {"p50": self.p50, "p99": self.p99, "max": self.max}


def _percentile(ordered: list[int], q: float) -> float:
    """np.percentile's default (linear between the closest ranks) of sorted samples."""
    position = q / 100.0 * (len(ordered) - 1)
    below = int(position)
    above = min(below + 1, len(ordered) - 1)
    return ordered[below] + (ordered[above] - ordered[below]) * (position - below)


def percentiles_us(samples_ns: np.ndarray) -> Percentiles:
    # One sort and two look-ups: np.percentile costs 60 us a call on these few hundred samples, and
    # diag/loops takes 18 of them each second inside the loops' thread.
    if samples_ns.size == 0:
        return Percentiles(0.0, 0.0, 0.0)
    ordered = np.sort(samples_ns).tolist()
    return Percentiles(_percentile(ordered, 50.0) / 1e3, _percentile(ordered, 99.0) / 1e3, ordered[-1] / 1e3)


class LoopStats:
    """Samples of the last ``capacity`` ticks plus run-long counters.

    Samples live in preallocated ring buffers so that recording a tick allocates nothing.
    """

    def __init__(self, name: str, rate_hz: float, capacity: int = 1 << 16) -> None:
        self.name = name
        self.rate_hz = rate_hz
        self._late = np.zeros(capacity, dtype=np.int64)
        self._start = np.zeros(capacity, dtype=np.int64)
        self._compute = np.zeros(capacity, dtype=np.int64)
        self._capacity = capacity
        self.ticks = 0
        self.deadline_misses = 0  # ticks that finished after the next release
        self.overruns = 0  # releases skipped because a tick ran past them
        self.errors = 0  # stage exceptions caught by the executive

    def record(self, late_ns: int, start_late_ns: int, compute_ns: int, missed: bool) -> None:
        i = self.ticks % self._capacity
        self._late[i] = late_ns
        self._start[i] = start_late_ns
        self._compute[i] = compute_ns
        self.ticks += 1
        if missed:
            self.deadline_misses += 1

    def _window(self, buf: np.ndarray, since_tick: int) -> np.ndarray:
        first = max(since_tick, self.ticks - self._capacity)
        n = self.ticks - first
        if n <= 0:
            return buf[:0]
        start = first % self._capacity
        end = start + n
        if end <= self._capacity:
            return buf[start:end]
        return np.concatenate((buf[start:], buf[: end - self._capacity]))

    def summary(self, since_tick: int = 0) -> dict:
        """SPEC's per-loop record (bench loops, diag/loops) over ticks since ``since_tick``."""
        return {
            "name": self.name,
            "rate_hz": self.rate_hz,
            "wake_late_us": percentiles_us(self._window(self._late, since_tick)).as_dict(),
            "start_late_us": percentiles_us(self._window(self._start, since_tick)).as_dict(),
            "compute_us": percentiles_us(self._window(self._compute, since_tick)).as_dict(),
            "deadline_misses": self.deadline_misses,
            "overruns": self.overruns,
            "errors": self.errors,
            "ticks": self.ticks,
        }
