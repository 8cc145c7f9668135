"""Closed loop: the executive's fixed-rate loops on the real clock drive the emulated robot through the
CAN drivers (arm and chassis sharing one virtual bus), from Backend.open() to Backend.close()."""

import asyncio
import math
import uuid

import numpy as np

from can_rigs import wait_for
from drivers.arm.mit_arm import MitArm
from drivers.can_channel import channels_for
from drivers.cameras.stereo_capture import StereoCapture
from drivers.chassis.odrive_cansimple import AxisState
from drivers.chassis.odrive_chassis import OdriveChassis
from drivers.emulators.fleet import emulate_robot
from hamletd.core.devices import ArmCommand, Backend, ChassisCommand
from hamletd.core.clock import MonotonicClock
from hamletd.config import HamletConfig
from hamletd.core.executive import Executive, Loop, RealtimePacer
from hamletd.core.stage import Stage

ARM_TARGET = np.array([0.4, -0.3, 0.6, 0.2, -0.5])
CHASSIS_TARGET = (-3.0, 0.5)


class NoFrames:
    """Cameras that never trigger (the arm and chassis are under test here)."""

    name = "none"

    def open(self):
        pass

    def start(self):
        pass

    def drain(self):
        return []

    def close(self):
        pass


class ArmToTarget(Stage):
    name = "arm_to_target"

    def __init__(self, arm):
        self.arm, self.faults, self.last = arm, [], None

    def step(self, t_ns):
        state = self.arm.read(t_ns)
        self.last = state
        if state.fault:
            self.faults.append(state.fault)
        self.arm.write(t_ns, ArmCommand(np.clip(8.0 * (ARM_TARGET - state.q), -2.0, 2.0)))


class ChassisToTarget(Stage):
    name = "chassis_to_target"

    def __init__(self, chassis):
        self.chassis, self.faults, self.last = chassis, [], None

    def step(self, t_ns):
        state = self.chassis.read(t_ns)
        self.last = state
        if state.fault:
            self.faults.append(state.fault)
        ex, ey = CHASSIS_TARGET[0] - state.x, CHASSIS_TARGET[1] - state.y
        scale = min(1.0, 2.0 / max(1e-9, 6.0 * math.hypot(ex, ey)))  # at most 2 m/s
        self.chassis.write(t_ns, ChassisCommand(6.0 * ex * scale, 6.0 * ey * scale, -4.0 * state.alpha))


def test_executive_drives_the_emulated_robot():
    name = f"robot-{uuid.uuid4().hex[:8]}"
    config = HamletConfig().with_overrides(drivers={"interface": "virtual", "arm_channel": name, "chassis_channel": name})
    clock = MonotonicClock()
    arm_channel, chassis_channel = channels_for(config.drivers, clock)
    assert arm_channel is chassis_channel  # one bus for both
    cameras = StereoCapture(NoFrames(), NoFrames(), clock, rate_hz=200, max_pair_skew_us=1000, exposure_us=800,
                            timestamp_source="end_of_frame", readout_us=0, grayscale=True)
    backend = Backend(
        name="can", clock=clock, pacer=RealtimePacer(clock, config.loops.spin_us * 1000),
        chassis=OdriveChassis(config.drivers.chassis, config.chassis.active, chassis_channel, clock, start_pose=(-3.6, 0.0, 0.0)),
        arm=MitArm(config.drivers.arm, arm_channel, clock), cameras=cameras,
    )
    with emulate_robot(config.drivers, config.chassis.active.wheels, clock) as robot:
        backend.open()
        arm_stage, chassis_stage = ArmToTarget(backend.arm), ChassisToTarget(backend.chassis)
        loops = [Loop("control", 200.0, [arm_stage]), Loop("chassis", 100.0, [chassis_stage])]
        executive = Executive(loops, backend.pacer)
        asyncio.run(executive.run(1_500_000_000))
        backend.close()

        assert arm_stage.faults == [] and chassis_stage.faults == []
        assert all(loop.stats.errors == 0 for loop in loops)
        assert loops[0].stats.ticks + loops[0].stats.overruns >= 295  # 1.5 s at 200 Hz, each release run or skipped
        assert np.abs(arm_stage.last.q - ARM_TARGET).max() < 0.03
        motor_q = np.array([m.position for m in robot.motors])  # the emulated rotors agree
        assert np.abs(motor_q - ARM_TARGET).max() < 0.03
        last = chassis_stage.last
        assert math.hypot(last.x - CHASSIS_TARGET[0], last.y - CHASSIS_TARGET[1]) < 0.05
        # Backend.close(): arm disabled, wheels stopped and idle
        wait_for(lambda: all(m.mode_changes[-1] == "disable" for m in robot.motors))
        wait_for(lambda: all(n.axis_state == AxisState.IDLE and n.input_vel == 0.0 for n in robot.nodes))
