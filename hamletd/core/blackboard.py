"""The state the stages of one daemon share, and the hand-off to best-effort telemetry.

Stages run one after another on the loop thread, so the blackboard needs no locks: each field has
one writer (named below) and is replaced, never mutated, so a snapshot handed to telemetry stays
valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from hamletd.core.devices import ArmState, ChassisCommand, ChassisState, StereoSample
from hamletd.core.messages import (
    ArmCommandMsg,
    BallEstimate,
    BallObservation,
    ChassisPlan,
    FlightPrediction,
)

Mode = Literal["idle", "armed", "run"]


class Telemetry(Protocol):
    """Best-effort output: never blocks, never raises into a loop."""

    def publish(self, topic: str, message: Any) -> None:
        """Send ``message`` (an object with ``t_ns`` and ``to_json()``) on ``topic`` (Zenoh and MCAP)."""
        ...

    def record(self, topic: str, message: Any) -> None:
        """Log a raw input (MCAP only) so that replay can recompute everything else."""
        ...

    def tick(self, now_ns: int) -> None:
        """After each completed tick (executive hook): hand the tick's messages on."""
        ...


class NullTelemetry:
    """Telemetry that drops everything (unit tests, benchmarks of the loops alone)."""

    def publish(self, topic: str, message: Any) -> None:
        pass

    def record(self, topic: str, message: Any) -> None:
        pass

    def tick(self, now_ns: int) -> None:
        pass


@dataclass
class Blackboard:
    # written by the sensor stages
    chassis: ChassisState | None = None
    arm: ArmState | None = None
    samples: list[StereoSample] = field(default_factory=list)  # this tick's stereo samples, detections only
    # written by perception
    observations: list[BallObservation] = field(default_factory=list)  # this tick's triangulated points
    ball: BallEstimate | None = None
    prediction: FlightPrediction | None = None
    flight_started_ns: int | None = None  # start of the current incoming flight (t_cur = 0)
    # written by control
    plan: ChassisPlan | None = None
    arm_command: ArmCommandMsg | None = None
    chassis_command: ChassisCommand | None = None
    chassis_plant_accel_mps2: float | None = None  # what the chassis plant achieves (the chassis controller's estimate)
    # written by the command stage (ctl/mode, ctl/estop); the actuator guards drop mode to "idle"
    # on a device fault
    mode: Mode = "idle"
    estop: bool = False
    # written by the camera watch (hamletd.wiring.fault_injection): why the arm must hold still
    # even in "run" (cameras stalled: no swing on stale data), None when it need not
    hold: str | None = None
