"""The fake devices: hamletd.core.devices' chassis, arm and stereo camera on the simulator's physics.

They behave like the real drivers seen from the daemon: states are stamped with the time they
were measured (the last physics step), commands take effect after the actuation delay, a
deactivated device is in its safe state (wheels braked to zero velocity, arm joints damped,
cameras not streaming) and ignores commands, ``close`` is idempotent. A non-finite or wrongly
shaped command is refused with ValueError, as a real driver refuses to put it on the bus.

Faults (``hamletd --sim --inject``) are scheduled on the device at a time of the daemon clock and
surface the way the real drivers see them: a silent arm joint stops refreshing its state and the
arm notices it past its reply timeout (drivers/arm/mit_arm.py); a wheel's axis error shows in the
node's next heartbeat (ODrive: every 100 ms); both latch a fault (``state.fault`` says why, the
device goes to its safe state and ignores commands) until ``activate()`` clears it; a stalled
camera pair delivers nothing for the stall and its frames are lost.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from hamletd.core.devices import (
    ArmCommand,
    ArmInterface,
    ArmState,
    ChassisCommand,
    ChassisInterface,
    ChassisState,
    StereoCameraInterface,
    StereoSample,
)
from hamletd.core.errors import HardwareError
from hamletd.core.robot_model import JOINT_NAMES, NUM_JOINTS
from sim_backend.physics_stepper import PhysicsStepper

log = logging.getLogger(__name__)

# ODrive's default cyclic heartbeat (axis error and state), as drivers/emulators/odrive_node.py.
HEARTBEAT_PERIOD_NS = 100_000_000
AXIS_ERROR_DRV_FAULT = 0x20  # ODrive 0.6 AxisError DRV_FAULT: the gate driver tripped


class _SimDevice:
    def __init__(self, physics: PhysicsStepper, name: str) -> None:
        self._physics = physics
        self._name = name
        self._configured = False
        self.active = False
        self.closed = False

    def configure(self) -> None:
        if self.closed:
            raise HardwareError(f"sim {self._name}: closed")
        self._configured = True

    def activate(self) -> None:
        if not self._configured:
            raise HardwareError(f"sim {self._name}: activate before configure")
        self.active = True

    def deactivate(self) -> None:
        self.active = False

    def close(self) -> None:
        self.deactivate()
        self.closed = True


class SimChassis(_SimDevice, ChassisInterface):
    def __init__(self, physics: PhysicsStepper) -> None:
        super().__init__(physics, "chassis")
        self._axis_errors: list[tuple[int, int, int]] = []  # (from t_ns, wheel, error bits), injected
        self._fault: str | None = None

    def inject_axis_error(self, wheel: int, at_ns: int, bits: int = AXIS_ERROR_DRV_FAULT) -> None:
        """From ``at_ns`` on, wheel ``wheel``'s node reports ``bits`` (until activate clears errors)."""
        self._axis_errors.append((at_ns, wheel, bits))

    def read(self, t_ns: int) -> ChassisState:
        """The exact pose, or under ``[sim] localisation = "fused"`` wheel odometry fused with the
        simulated vision fixes, as the real chassis driver reports it."""
        robot = self._physics.robot
        state = robot.chassis_state() if robot.localiser is None else robot.localiser.read(t_ns, robot.state_ns)
        if self._axis_errors and self._fault is None:
            last_heartbeat_ns = t_ns - t_ns % HEARTBEAT_PERIOD_NS
            for at_ns, wheel, bits in self._axis_errors:
                if at_ns <= last_heartbeat_ns:
                    self._latch(f"wheel {wheel} (sim node): axis error {bits:#x} (DRV_FAULT)")
                    break
        if self._fault is not None:
            state = replace(state, fault=self._fault)
        return state

    def _latch(self, problem: str) -> None:
        self._fault = problem
        log.error("%s; all wheels to zero velocity", problem)
        if not self._physics.robot_parked:
            self._physics.robot.command_chassis(self._physics.clock.now_ns(), 0.0, 0.0, 0.0)

    def activate(self) -> None:
        """Clear_Errors then closed loop, as the real driver: injected axis errors are cleared."""
        super().activate()
        now = self._physics.clock.now_ns()
        self._axis_errors = [e for e in self._axis_errors if e[0] > now]  # those still to come stay
        self._fault = None

    def apply_localisation(self, t_ns: int, x: float, y: float, alpha: float | None, std_m: float, std_alpha: float = 0.05) -> bool:
        """An external fix, fused like the real driver's; refused when the pose is exact."""
        localiser = self._physics.robot.localiser
        return localiser is not None and localiser.apply_fix(t_ns, x, y, alpha, std_m, std_alpha)

    def write(self, t_ns: int, command: ChassisCommand) -> None:
        values = (command.vx, command.vy, command.omega)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"sim chassis: non-finite command {values}")
        if self.active and self._fault is None and not self._physics.robot_parked:
            self._physics.robot.command_chassis(t_ns, *values)

    def deactivate(self) -> None:
        if self.active and not self._physics.robot_parked:
            self._physics.robot.command_chassis(self._physics.clock.now_ns(), 0.0, 0.0, 0.0)
        super().deactivate()


class SimArm(_SimDevice, ArmInterface):
    def __init__(self, physics: PhysicsStepper, reply_timeout_ms: float = 20.0) -> None:
        super().__init__(physics, "arm")
        self._timeout_ns = int(reply_timeout_ms * 1e6)
        self._silent_from: dict[int, int] = {}  # joint -> t_ns it stops answering (injected)
        self._last_heard: dict[int, tuple[float, float, float]] = {}  # joint -> its last (q, qd, tau)
        self._unanswered_since: dict[int, int] = {}  # joint -> first read it left unanswered
        self._activated_ns = 0
        self._fault: str | None = None

    def silence_joint(self, joint: int, at_ns: int) -> None:
        """From ``at_ns`` on, joint ``joint`` answers no more: its state stays what it last said."""
        if not 0 <= joint < NUM_JOINTS:
            raise ValueError(f"sim arm: no joint {joint}")
        self._silent_from[joint] = at_ns

    def read(self, t_ns: int) -> ArmState:
        state = self._physics.robot.arm_state()
        if not self._silent_from:
            return state
        q, qd, tau = state.q.copy(), state.qd.copy(), state.tau.copy()
        for joint, from_ns in self._silent_from.items():
            if state.t_ns < from_ns:
                self._last_heard[joint] = (float(q[joint]), float(qd[joint]), float(tau[joint]))
                continue
            q[joint], qd[joint], tau[joint] = self._last_heard.get(joint, (q[joint], qd[joint], tau[joint]))
            # As MitArm: silence counts from the first read left unanswered (after activation).
            since = self._unanswered_since.setdefault(joint, max(t_ns, self._activated_ns))
            silent_ns = t_ns - since
            if silent_ns > self._timeout_ns and self._fault is None:
                self._latch(f"arm joint {joint} ({JOINT_NAMES[joint]}, sim): no reply for {silent_ns / 1e6:.0f} ms "
                            f"(timeout {self._timeout_ns / 1e6:g} ms)")
        return ArmState(t_ns=state.t_ns, q=q, qd=qd, tau=tau, fault=self._fault)

    def _latch(self, problem: str) -> None:
        self._fault = problem
        log.error("%s; all arm joints to damping", problem)
        self._physics.robot.set_arm_mode("damping")

    def write(self, t_ns: int, command: ArmCommand) -> None:
        qd = np.asarray(command.qd, dtype=float)
        # math.isfinite on the floats: np.isfinite(...).all() costs several times more on five
        if qd.shape != (NUM_JOINTS,) or not all(map(math.isfinite, qd.tolist())):
            raise ValueError(f"sim arm: expected {NUM_JOINTS} finite joint velocities, got {command.qd!r}")
        for name in ("p_des", "v_des", "tau_ff"):
            values = getattr(command, name)
            if values is not None and (np.shape(values) != (NUM_JOINTS,) or not np.isfinite(values).all()):
                raise ValueError(f"sim arm: expected {NUM_JOINTS} finite values of {name}, got {values!r}")
        if self.active and self._fault is None and not self._physics.robot_parked:
            self._physics.robot.command_arm(t_ns, qd, command)

    def activate(self) -> None:
        super().activate()
        self._fault = None
        self._activated_ns = self._physics.clock.now_ns()
        self._unanswered_since.clear()  # judged afresh from activation on, as MitArm
        self._physics.robot.set_arm_mode("velocity")

    def deactivate(self) -> None:
        super().deactivate()
        self._physics.robot.set_arm_mode("damping")


class SimStereoCamera(_SimDevice, StereoCameraInterface):
    def __init__(self, physics: PhysicsStepper) -> None:
        super().__init__(physics, "cameras")
        self._stalls: list[tuple[int, int]] = []  # [from, to) t_ns: nothing delivered (injected)

    def stall(self, at_ns: int, duration_ns: int) -> None:
        """Both cameras deliver nothing in [at_ns, at_ns + duration_ns); those frames are lost."""
        self._stalls.append((at_ns, at_ns + duration_ns))

    def read(self, t_ns: int) -> list[StereoSample]:
        if not self.active:
            return []
        samples = self._physics.cameras.deliver(t_ns)
        if self._stalls and any(start <= t_ns < end for start, end in self._stalls):
            return []
        return samples

    def activate(self) -> None:
        super().activate()
        self._physics.cameras.start()

    def deactivate(self) -> None:
        super().deactivate()
        self._physics.cameras.stop()
