"""The whole daemon on the simulator in lockstep, driven by a caller's supervisor: what the benches
and training run (no logging, no Zenoh: the run's results are the simulator's outcomes)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from hamletd.config import HamletConfig
from hamletd.control.stage import ControlStage
from hamletd.control.teacher import PrivilegedTeacher
from hamletd.core.blackboard import NullTelemetry
from hamletd.core.clock import WallTimer, seconds_to_ns
from hamletd.core.executive import Loop
from hamletd.core.stage import Stage
from hamletd.core.truth import TruthSource
from hamletd.wiring.daemon import Daemon, build_daemon
from hamletd.wiring.sim_session import SUPERVISOR_HZ
from sim_backend.backend import build_backend
from sim_backend.world import SimWorld


@dataclass(frozen=True)
class SimulatorRun:
    world: SimWorld  # closed: its referee's outcomes, its clock
    control: ControlStage  # the daemon's, with its policy statistics and fallback count
    wall_seconds: float


class _Supervisor(Stage):
    """Asks ``on_tick(world)`` at SUPERVISOR_HZ of simulated time whether the run is done."""

    name = "bench_supervisor"

    def __init__(self, world: SimWorld, on_tick: Callable[[SimWorld], bool]) -> None:
        self._world, self._on_tick = world, on_tick
        self.daemon: Daemon | None = None

    def step(self, t_ns: int) -> None:
        if self._on_tick(self._world) and self.daemon is not None:
            self.daemon.executive.request_stop()


class _Watcher(Stage):
    """Hands ``observe(t_ns, world, control)`` every tick of its loop (a trace of the run)."""

    name = "bench_watcher"

    def __init__(self, world: SimWorld, observe: Callable[[int, SimWorld, ControlStage], None]) -> None:
        self._world, self._observe = world, observe
        self.control: ControlStage | None = None

    def step(self, t_ns: int) -> None:
        if self.control is not None:
            self._observe(t_ns, self._world, self.control)


def run_on_simulator(
    config: HamletConfig,
    prepare: Callable[[SimWorld], None],
    on_tick: Callable[[SimWorld], bool],
    max_sim_s: float,
    teacher_factory: Callable[[TruthSource], PrivilegedTeacher] | None = None,
    observe: Callable[[int, SimWorld, ControlStage], None] | None = None,
) -> SimulatorRun:
    """The daemon on the simulator in lockstep until ``on_tick(world)`` says it is done.

    ``prepare(world)`` queues the serves; ``on_tick`` runs at 20 Hz of simulated time (progress,
    the next shot of a rally). ``teacher_factory(truth)`` gives the ControlStage a privileged
    teacher (training, pi^_PM). ``observe(t_ns, world, control)``, if given, is called at the control
    rate (``hamletd.wiring.serve_trace``).
    """
    backend = build_backend(config)
    world = backend.world
    try:
        prepare(world)
        supervisor = _Supervisor(world, on_tick)
        loops = [Loop(supervisor.name, SUPERVISOR_HZ, [supervisor])]
        watcher = _Watcher(world, observe) if observe is not None else None
        if watcher is not None:
            loops.append(Loop(watcher.name, config.loops.control_hz, [watcher]))
        teacher = teacher_factory(world.truth) if teacher_factory is not None else None
        daemon = build_daemon(config, backend, NullTelemetry(), mode="run", teacher=teacher, extra_loops=loops)
        supervisor.daemon = daemon
        if watcher is not None:
            watcher.control = daemon.control
        backend.open()
        wall = WallTimer()
        daemon.run(seconds_to_ns(max_sim_s))
        wall_s = wall.elapsed_s()
    finally:
        backend.close()
    return SimulatorRun(world, daemon.control, wall_s)
