"""`drivers jog`: move one arm joint slowly at a set velocity for a set time, stopping on any fault.

A single fixed-rate loop on the executive: read the arm, stop at the first fault, write the joint's
velocity on a trapezoidal profile (ramps of at most a quarter second, so the joint never jerks),
every other joint held at zero velocity. The arm ends in damping either way.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

import numpy as np

from hamletd.core.devices import ArmCommand, ArmInterface
from hamletd.core.clock import NS_PER_S
from hamletd.core.executive import Executive, Loop, Pacer
from hamletd.core.robot_model import NUM_JOINTS
from hamletd.core.stage import Stage

_MAX_RAMP_NS = NS_PER_S // 4


@dataclass
class JogResult:
    joint: int
    start_q: float
    end_q: float
    fault: str | None
    ticks: int
    skipped: int  # releases a late tick ran past (a loaded machine)


class JogStage(Stage):
    name = "jog"

    def __init__(self, arm: ArmInterface, joint: int, velocity: float, duration_ns: int) -> None:
        self._arm = arm
        self._joint = joint
        self._velocity = velocity
        self._duration_ns = duration_ns
        self._ramp_ns = min(_MAX_RAMP_NS, duration_ns // 2)
        self._t0 = 0
        self.executive: Executive | None = None
        self.start_q: float | None = None
        self.end_q = 0.0
        self.fault: str | None = None
        self.ticks = 0

    def start(self, t_ns: int) -> None:
        self._t0 = t_ns

    def step(self, t_ns: int) -> None:
        state = self._arm.read(t_ns)
        q = float(state.q[self._joint])
        if self.start_q is None:
            self.start_q = q
        self.end_q = q
        self.ticks += 1
        if state.fault is not None:
            self.fault = state.fault
            if self.executive is not None:
                self.executive.request_stop()
            return
        qd = np.zeros(NUM_JOINTS)
        qd[self._joint] = self._velocity * self._profile(t_ns - self._t0)
        self._arm.write(t_ns, ArmCommand(qd))

    def _profile(self, elapsed_ns: int) -> float:
        if self._ramp_ns == 0 or elapsed_ns >= self._duration_ns:
            return 0.0
        return min(1.0, elapsed_ns / self._ramp_ns, (self._duration_ns - elapsed_ns) / self._ramp_ns)


def jog(arm: ArmInterface, pacer: Pacer, joint: int, velocity: float, duration_ns: int, rate_hz: float) -> JogResult:
    """Run the jog on an activated arm; the caller deactivates and closes it."""
    stage = JogStage(arm, joint, velocity, duration_ns)
    loop = Loop("jog", rate_hz, [stage])
    executive = Executive([loop], pacer)
    stage.executive = executive
    # One tick past the end, so the last command sent is zero velocity.
    asyncio.run(executive.run(duration_ns + int(NS_PER_S / rate_hz) + 1))
    start_q = stage.start_q if stage.start_q is not None else stage.end_q
    return JogResult(joint, start_q, stage.end_q, stage.fault, stage.ticks, loop.stats.overruns)
