"""The daemon: the stages of the paper's pipeline wired into fixed-rate loops on one backend.

Loops, in the order they run when due on the same tick:

* perception (200 Hz): commands in (ctl/estop, ctl/mode) -> cameras -> detection, triangulation,
  tracking, drag-fit prediction F^_o -> camera watch (a stall drops the prediction, the arm holds).
* control (200 Hz): arm state -> hit selection, chassis planner (T_b / sigma), eq. 1, arm strategy
  (pi_PM or the ONNX policy through the safety layer) -> arm command -> actuator guard.
* chassis (config): chassis state -> low-level position controller -> chassis command ->
  actuator guard -> state/robot.
* diagnostics (1 Hz): diag/loops.

The same ``build_daemon`` serves the robot (CAN backend, real clock), ``--sim`` (pybullet backend,
lockstep) and ``replay`` (logged inputs, lockstep): only the backend differs.
"""

from __future__ import annotations

import asyncio
import gc
import logging
from dataclasses import dataclass
from typing import Any, Sequence

from calibration.rig_file import load_rig
from hamletd.core.devices import Backend
from hamletd.core.blackboard import Blackboard, Mode, Telemetry
from hamletd.config import HamletConfig
from hamletd.control.stage import ChassisControlStage, ControlStage
from hamletd.wiring.device_stages import ActuatorGuard, ArmReadStage, ChassisReadStage, RobotStatePublisher
from hamletd.wiring.diagnostics import DiagnosticsStage
from hamletd.wiring.fault_injection import CameraWatch, FaultMonitor
from hamletd.core.executive import Executive, Loop, TickHook
from hamletd.perception.stage import PerceptionStage
from hamletd.telemetry.commands import CommandSource, CommandStage
from hamletd.telemetry.hub import TelemetryHub

log = logging.getLogger(__name__)


@dataclass
class Daemon:
    config: HamletConfig
    backend: Backend
    board: Blackboard
    telemetry: Telemetry
    executive: Executive
    faults: FaultMonitor | None = None  # diag/faults and their timing

    @property
    def control(self) -> ControlStage:
        """The arm's control stage (benches read its policy and fallbacks, training swaps its policy)."""
        return next(s for loop in self.executive.loops for s in loop.stages if isinstance(s, ControlStage))

    def run(self, duration_ns: int | None = None) -> None:
        """Run the loops (blocking) until stopped or ``duration_ns`` of the backend clock passed."""
        # Everything built so far lives for the whole run: collect once, then move it out of the
        # collector's reach, so a full collection mid-run scans only young objects (measured: one
        # 12 ms gen-2 pause in 15 s of bench loops without this, longer than two ticks).
        gc.collect()
        gc.freeze()
        try:
            run_coroutine(self.executive.run(duration_ns))
        finally:
            gc.unfreeze()


def run_coroutine(coro: Any) -> Any:
    """asyncio on uvloop when installed (lower wake-up latency), else the default loop."""
    try:
        import uvloop
    except ImportError:
        return asyncio.run(coro)
    return uvloop.run(coro)


def build_daemon(
    config: HamletConfig,
    backend: Backend,
    telemetry: Telemetry,
    commands: CommandSource | None = None,
    mode: Mode = "idle",
    watchdog: TickHook | None = None,
    teacher: Any = None,
    extra_loops: Sequence[Loop] = (),
    faults: FaultMonitor | None = None,
) -> Daemon:
    """All stages on ``backend``; ``mode`` is the start mode ("run" under --sim and in benches).

    ``extra_loops`` run after the daemon's own on each tick (the simulator session's supervisor);
    ``faults`` is where faults are reported (one on ``telemetry`` when None).
    """
    board = Blackboard(mode=mode)
    faults = faults if faults is not None else FaultMonitor(telemetry)
    if isinstance(telemetry, TelemetryHub):
        telemetry.on_writer_restart = faults.writer_restarted
    rig = load_rig(config.resolve_path(config.cameras.calibration))
    loops_cfg = config.loops
    diagnostics = DiagnosticsStage(telemetry)
    loops = [
        Loop(
            "perception",
            loops_cfg.perception_hz,
            [
                CommandStage(board, telemetry, commands),
                PerceptionStage(config, rig, backend.cameras, board, telemetry),
                CameraWatch(board, faults, config.cameras.rate_hz),
            ],
        ),
        Loop(
            "control",
            loops_cfg.control_hz,
            [
                ArmReadStage(backend.arm, board, telemetry),
                ControlStage(config, board, telemetry, backend.arm, teacher=teacher),
                ActuatorGuard("arm_guard", backend.arm, board, faults),
            ],
        ),
        Loop(
            "chassis",
            loops_cfg.chassis_hz,
            [
                ChassisReadStage(backend.chassis, board, telemetry),
                ChassisControlStage(config, board, telemetry, backend.chassis, teacher=teacher),
                ActuatorGuard("chassis_guard", backend.chassis, board, faults),
                RobotStatePublisher(board, telemetry),
            ],
        ),
        Loop("diagnostics", loops_cfg.diagnostics_hz, [diagnostics]),
        *extra_loops,
    ]
    diagnostics.bind(loops)
    hooks: list[TickHook] = [telemetry] if watchdog is None else [telemetry, watchdog]
    executive = Executive(loops, backend.pacer, hooks=hooks)
    return Daemon(config=config, backend=backend, board=board, telemetry=telemetry, executive=executive, faults=faults)
