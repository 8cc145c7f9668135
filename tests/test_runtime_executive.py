"""The executive on the manual clock: order, exact deadlines, statistics, fault isolation; and on
the real clock: sleep-then-spin pacing and skipped releases after an overrun."""

import asyncio

import pytest

from hamletd.core.clock import ManualClock, MonotonicClock
from hamletd.core.executive import Executive, LockstepPacer, Loop, RealtimePacer
from hamletd.core.stage import Stage


class Recorder(Stage):
    def __init__(self, name, log, clock=None):
        self.name = name
        self.log = log
        self.clock = clock
        self.started = self.stopped = False

    def start(self, t_ns):
        self.started = True

    def step(self, t_ns):
        self.log.append((self.name, t_ns, None if self.clock is None else self.clock.now_ns()))

    def stop(self):
        self.stopped = True


def lockstep(clock):
    return LockstepPacer(clock, clock.set)


def test_loops_due_on_the_same_tick_run_in_declared_order():
    clock = ManualClock(0)
    log = []
    a, b, c = Recorder("a", log), Recorder("b", log), Recorder("c", log)
    ex = Executive([Loop("fast", 200, [a, b]), Loop("slow", 100, [c])], lockstep(clock))
    asyncio.run(ex.run(duration_ns=20_000_000))
    assert [e[0] for e in log[:3]] == ["a", "b", "c"]  # t = 0: fast then slow
    assert [e[0] for e in log[3:5]] == ["a", "b"]  # t = 5 ms: only the fast loop
    times = sorted({t for _, t, _ in log})
    assert times == [0, 5_000_000, 10_000_000, 15_000_000]
    assert a.started and a.stopped and c.stopped


def test_stages_see_the_clock_at_their_release():
    clock = ManualClock(1_000)
    log = []
    ex = Executive([Loop("l", 200, [Recorder("r", log, clock)])], lockstep(clock))
    asyncio.run(ex.run(duration_ns=50_000_000))
    assert all(t == now for _, t, now in log)
    assert log[0][1] == 1_000


def test_no_drift_over_a_long_run_with_a_rate_that_is_not_an_integer_period():
    # 3 Hz has a period of 333,333,333.33 ns: rounding each period would drift by 1 ns per tick.
    clock = ManualClock(0)
    log = []
    loop = Loop("l", 3, [Recorder("r", log)])
    ex = Executive([loop], lockstep(clock))
    asyncio.run(ex.run(duration_ns=3_600 * 1_000_000_000 + 1))
    assert len(log) == 3 * 3_600 + 1
    assert log[-1][1] == 3_600 * 1_000_000_000  # exactly one hour later, to the nanosecond
    assert loop.stats.ticks == len(log)


def test_statistics_count_ticks_and_lockstep_reports_no_lateness():
    clock = ManualClock(0)
    loop = Loop("l", 200, [Recorder("r", [])])
    ex = Executive([loop], lockstep(clock))
    asyncio.run(ex.run(duration_ns=1_000_000_000))
    s = loop.stats.summary()
    assert s["ticks"] == 200 and s["deadline_misses"] == 0
    assert s["wake_late_us"] == {"p50": 0.0, "p99": 0.0, "max": 0.0}
    assert s["compute_us"]["max"] > 0.0  # measured on the machine even in lockstep
    assert set(s) >= {"name", "rate_hz", "wake_late_us", "compute_us", "deadline_misses", "ticks"}


class Exploding(Stage):
    name = "exploding"

    def step(self, t_ns):
        raise RuntimeError("bug")


def test_a_failing_stage_is_counted_and_the_loops_keep_running():
    clock = ManualClock(0)
    log = []
    bad = Loop("bad", 100, [Exploding(), Recorder("after", log)])
    good = Loop("good", 100, [Recorder("good", log)])
    ex = Executive([bad, good], lockstep(clock))
    asyncio.run(ex.run(duration_ns=100_000_000))
    assert bad.stats.errors == 10
    assert sum(1 for e in log if e[0] == "good") == 10
    assert sum(1 for e in log if e[0] == "after") == 10  # later stages of the same loop still run


def test_same_seedless_run_is_deterministic():
    def run():
        clock = ManualClock(0)
        log = []
        ex = Executive([Loop("a", 200, [Recorder("a", log)]), Loop("b", 30, [Recorder("b", log)])], lockstep(clock))
        asyncio.run(ex.run(duration_ns=2_000_000_000))
        return log

    assert run() == run()


def test_request_stop_ends_after_the_current_tick():
    clock = ManualClock(0)
    ex = None
    log = []

    class Stopper(Stage):
        name = "stopper"

        def step(self, t_ns):
            log.append(t_ns)
            if t_ns >= 20_000_000:
                ex.request_stop()

    ex = Executive([Loop("l", 200, [Stopper()])], lockstep(clock))
    asyncio.run(ex.run())
    assert log[-1] == 20_000_000


def test_loop_names_must_be_unique():
    with pytest.raises(ValueError):
        Executive([Loop("x", 1, []), Loop("x", 2, [])], lockstep(ManualClock()))


class Sleeper(Stage):
    """Burns real time on some ticks, like a stage that overruns."""

    name = "sleeper"

    def __init__(self, clock, burn_ns_at):
        self.clock = clock
        self.burn = burn_ns_at
        self.n = 0
        self.times = []

    def step(self, t_ns):
        self.times.append(t_ns)
        if self.n in self.burn:
            end = self.clock.now_ns() + self.burn[self.n]
            while self.clock.now_ns() < end:
                pass
        self.n += 1


def test_realtime_pacer_meets_deadlines_and_skips_releases_after_an_overrun():
    clock = MonotonicClock()
    period = 5_000_000
    stage = Sleeper(clock, {10: 12_000_000})  # tick 10 runs 12 ms: releases 11 and 12 have passed
    loop = Loop("l", 200, [stage])
    ex = Executive([loop], RealtimePacer(clock, spin_ns=1_500_000))
    start = clock.now_ns() + period
    asyncio.run(ex.run(duration_ns=30 * period, start_ns=start))
    s = loop.stats.summary()
    assert loop.stats.deadline_misses == 1
    assert loop.stats.overruns == 2
    offsets = [(t - start) // period for t in stage.times]
    assert 11 not in offsets and 12 not in offsets and 13 in offsets
    # Releases stay on the absolute grid after the overrun.
    assert all((t - start) % period == 0 for t in stage.times)
    assert s["ticks"] == 28


def test_realtime_lockstep_steps_the_simulator_before_sleeping_so_ticks_start_on_their_deadline():
    real, sim = MonotonicClock(), ManualClock()
    period, step_cost = 5_000_000, 2_000_000
    first_advance: list[int] = []

    def advance(t_ns):  # a simulator interval that costs 2 ms of real time
        now = real.now_ns()
        if not first_advance:
            first_advance.append(now)
        while real.now_ns() < now + step_cost:
            pass
        sim.set(t_ns)

    starts: list[tuple[int, int]] = []

    class Probe(Stage):
        name = "probe"

        def step(self, t_ns):
            starts.append((t_ns, real.now_ns()))

    ex = Executive([Loop("l", 200, [Probe()])], LockstepPacer(sim, advance, RealtimePacer(real, spin_ns=1_500_000)))
    asyncio.run(ex.run(duration_ns=20 * period))
    lateness = sorted(wall - (first_advance[0] + t_ns) for t_ns, wall in starts[1:])
    # Stepped after the wake, every tick would start the 2 ms step late.
    assert lateness[len(lateness) // 2] < step_cost // 2
