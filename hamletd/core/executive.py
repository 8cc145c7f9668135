"""The fixed-rate executive: loops on absolute deadlines, in a fixed order, on one clock.

Every loop has a rate; its n-th release is ``t0 + n * 1e9 / rate`` computed exactly in integers,
so there is no drift however long it runs. Loops due at the same instant run in the order they
were declared. How the executive waits for a deadline is the pacer's business:

* ``RealtimePacer`` (robot, ``bench loops``): ``asyncio.sleep`` until a short tail before the
  deadline, then spin on the clock. ``asyncio.sleep`` alone wakes ~0.7-1.2 ms late at p99 on a
  loaded 2-core machine; the spin tail absorbs that and the GIL hand-over from helper threads
  (python-can's notifier, Zenoh callbacks' hand-off).
* ``LockstepPacer`` (``--sim``, replay): tells the owner of the manual clock to advance to the
  deadline (the simulator steps its physics there), so the same loop code runs as fast as the CPU
  allows and is deterministic for a seed.

Best-effort work (publishing, logging) is never done here: stages only append messages to the
telemetry, whose tick hook hands the tick's batch to the writer process without blocking, so a slow
consumer never delays a tick.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable, Protocol, Sequence

from hamletd.core.clock import NS_PER_S, Clock, WallTimer
from hamletd.core.loop_stats import LoopStats
from hamletd.core.stage import Stage

log = logging.getLogger(__name__)


class Pacer(Protocol):
    clock: Clock

    async def wait_until(self, deadline_ns: int) -> int | None:
        """Return at (or as soon as possible after) ``deadline_ns`` on ``clock``.

        Returns how late the wake was on real time (ns), or None when nothing runs on real time
        (pure lockstep), where lateness and deadline misses have no meaning.
        """
        ...


class RealtimePacer:
    """Sleep, then spin the last ``spin_ns`` on a real clock."""

    def __init__(self, clock: Clock, spin_ns: int = 1_100_000) -> None:
        self.clock = clock
        self.spin_ns = spin_ns

    async def wait_until(self, deadline_ns: int) -> int:
        now = self.clock.now_ns
        remaining = deadline_ns - now()
        if remaining > self.spin_ns:
            await asyncio.sleep((remaining - self.spin_ns) / NS_PER_S)
        else:
            # Let callbacks handed over from other threads run even when the tick is busy.
            await asyncio.sleep(0)
        t = now()
        while t < deadline_ns:
            t = now()
        return t - deadline_ns


class LockstepPacer:
    """Advance a manual clock's owner to each deadline; optionally no faster than real time."""

    def __init__(
        self,
        clock: Clock,
        advance_to: Callable[[int], None],
        realtime: RealtimePacer | None = None,
    ) -> None:
        self.clock = clock
        self._advance_to = advance_to
        self._realtime = realtime
        self._origin: tuple[int, int] | None = None  # (manual t, real t) at the first wait

    async def wait_until(self, deadline_ns: int) -> int | None:
        if self._realtime is None:
            # No real waiting, but callbacks handed over from other threads still get their turn.
            await asyncio.sleep(0)
            self._advance_to(deadline_ns)
            return None
        real = self._realtime.clock
        if self._origin is None:
            self._origin = (self.clock.now_ns(), real.now_ns())
        manual0, real0 = self._origin
        # The owner computes the interval up to the deadline first (from the commands the last
        # tick wrote, as in lockstep), then the loops sleep until its real time: the stages wake
        # on time with the devices' data ready, as on the robot, and the simulator's cost sits in
        # the slack after the last tick rather than at the start of this one.
        self._advance_to(deadline_ns)
        return await self._realtime.wait_until(real0 + deadline_ns - manual0)


@dataclass
class Loop:
    """A named group of stages run in order at ``rate_hz``."""

    name: str
    rate_hz: float
    stages: Sequence[Stage]
    stats: LoopStats = field(init=False)
    _num: int = field(init=False, repr=False)
    _den: int = field(init=False, repr=False)
    _t0: int = field(default=0, init=False, repr=False)
    _n: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"loop {self.name}: rate_hz must be > 0")
        rate = Fraction(str(self.rate_hz))
        self._num, self._den = rate.numerator, rate.denominator
        self.stats = LoopStats(self.name, self.rate_hz)

    def release_ns(self, n: int) -> int:
        """The n-th release time: exact integer arithmetic, no accumulated rounding."""
        return self._t0 + (n * NS_PER_S * self._den) // self._num

    @property
    def next_release_ns(self) -> int:
        return self.release_ns(self._n)

    @property
    def period_ns(self) -> int:
        return self.release_ns(self._n + 1) - self.release_ns(self._n)


class TickHook(Protocol):
    """Work after every completed tick, outside the loops' timing (systemd watchdog, telemetry
    hand-off). A hook must be short and must not raise."""

    def tick(self, now_ns: int) -> None:
        ...


class Executive:
    """Runs loops on absolute deadlines; a stage exception is logged and counted, never fatal."""

    def __init__(self, loops: Sequence[Loop], pacer: Pacer, hooks: Sequence[TickHook] = ()):
        names = [loop.name for loop in loops]
        if len(set(names)) != len(names):
            raise ValueError(f"loop names must be unique: {names}")
        self.loops = list(loops)
        self.pacer = pacer
        self.clock = pacer.clock
        self.hooks = list(hooks)
        self._stop_requested = False
        self._error_logged: set[tuple[str, str]] = set()

    def request_stop(self) -> None:
        """Finish the current tick, then stop (safe to call from a signal handler)."""
        self._stop_requested = True

    @property
    def stop_requested(self) -> bool:
        return self._stop_requested

    def _stages(self) -> list[Stage]:
        seen: list[Stage] = []
        for loop in self.loops:
            for stage in loop.stages:
                if all(stage is not s for s in seen):
                    seen.append(stage)
        return seen

    async def run(self, duration_ns: int | None = None, start_ns: int | None = None) -> None:
        """Run until ``request_stop`` or until ``duration_ns`` of this clock have elapsed."""
        clock = self.clock
        t0 = clock.now_ns() if start_ns is None else start_ns
        end_ns = None if duration_ns is None else t0 + duration_ns
        for loop in self.loops:
            loop._t0 = t0
            loop._n = 0
        started: list[Stage] = []
        try:
            for stage in self._stages():
                stage.start(t0)
                started.append(stage)
            await self._run_ticks(end_ns)
        finally:
            for stage in reversed(started):
                try:
                    stage.stop()
                except Exception:
                    log.exception("stage %s failed to stop cleanly", stage.name)

    async def _run_ticks(self, end_ns: int | None) -> None:
        clock = self.clock
        loops = self.loops
        while not self._stop_requested:
            deadline = min(loop.next_release_ns for loop in loops)
            if end_ns is not None and deadline >= end_ns:
                break
            late = await self.pacer.wait_until(deadline)
            if self._stop_requested:
                break
            wake_wall = WallTimer.now_ns()
            for loop in loops:
                if loop.next_release_ns > deadline:
                    continue
                self._run_loop_tick(loop, late, wake_wall)
            if self.hooks:
                now = clock.now_ns()
                for hook in self.hooks:
                    hook.tick(now)

    def _run_loop_tick(self, loop: Loop, late_ns: int | None, wake_wall_ns: int) -> None:
        wall_begin = WallTimer.now_ns()
        release = loop.next_release_ns
        for stage in loop.stages:
            try:
                stage.step(release)
            except Exception as exc:  # a bug in one stage must not stop the robot's other loops
                loop.stats.errors += 1
                key = (stage.name, type(exc).__name__)
                if key not in self._error_logged:
                    self._error_logged.add(key)
                    log.exception("stage %s raised %s (further ones counted in diag)", stage.name, type(exc).__name__)
        compute = WallTimer.now_ns() - wall_begin
        period = loop.period_ns
        if late_ns is None:
            loop.stats.record(0, 0, compute, missed=False)
            loop._n += 1
            return
        # The loops that ran before this one on the same tick delay its start.
        start_late = late_ns + wall_begin - wake_wall_ns
        loop.stats.record(late_ns, start_late, compute, missed=start_late + compute > period)
        loop._n += 1
        if not self.clock.is_manual:
            # Releases that already passed are skipped, not run back to back.
            end = self.clock.now_ns()
            while loop.next_release_ns < end:
                loop._n += 1
                loop.stats.overruns += 1
