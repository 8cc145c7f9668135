"""Device faults end to end on the CAN drivers: emulated MIT motors and ODrive nodes on one virtual
bus, the daemon's own device stages (read, actuator guard, FaultMonitor) on a manual clock.

Each fault must end in its documented reaction (hamletd/wiring/fault_injection.py): mode idle in
the tick that reads it, every arm joint damped (kp 0, v 0, damping kd), every wheel commanded to
zero, one diag/faults message naming the device and the driver's fault; error-passive is a warning
only; after the operator re-arms a clean device, "recovered".
"""

import uuid

import numpy as np
import pytest

from can_rigs import BusWatch, configure_on_manual_clock, rig_fixture, wait_for
from drivers.arm.mit_arm import MitArm
from drivers.can_channel import channels_for
from drivers.can_error_frames import BUS_OFF, CONTROLLER, RESTARTED
from drivers.chassis.odrive_cansimple import AxisState
from drivers.chassis.odrive_chassis import OdriveChassis
from drivers.emulators.fleet import emulate_robot
from hamletd.config import HamletConfig
from hamletd.core.blackboard import Blackboard
from hamletd.core.devices import ArmCommand, ChassisCommand
from hamletd.core.topics import DIAG_FAULTS
from hamletd.wiring.device_stages import ActuatorGuard, ArmReadStage, ChassisReadStage
from hamletd.wiring.fault_injection import ACTION_IDLE, ACTION_RECOVERED, FaultMonitor

TICK_NS = 5_000_000  # the control loop (200 Hz); the chassis loop runs every other tick


class Recorder:
    def __init__(self):
        self.published = []

    def publish(self, topic, message):
        self.published.append((topic, message))

    def record(self, topic, message):
        pass

    def tick(self, now_ns):
        pass

    def faults(self):
        return [m.to_json() for topic, m in self.published if topic == DIAG_FAULTS]


class Rig:
    """The robot's device boundary on emulators: what build_daemon puts around arm and chassis."""

    def __init__(self, clock):
        name = f"faults-{uuid.uuid4().hex[:8]}"
        config = HamletConfig().with_overrides(drivers={"interface": "virtual", "arm_channel": name, "chassis_channel": name})
        self.clock = clock
        self.channel, _ = channels_for(config.drivers, clock)
        self.robot = emulate_robot(config.drivers, config.chassis.active.wheels, clock)
        self.host = self.robot.hosts[0]
        self.motors, self.nodes = self.robot.motors, self.robot.nodes
        self.arm = MitArm(config.drivers.arm, self.channel, clock)
        self.chassis = OdriveChassis(config.drivers.chassis, config.chassis.active, self.channel, clock, start_pose=(-3.0, 0.0, 0.0))
        self.telemetry = Recorder()
        self.monitor = FaultMonitor(self.telemetry)
        self.board = Blackboard(mode="run")
        self.arm_stages = [ArmReadStage(self.arm, self.board, self.telemetry), ActuatorGuard("arm_guard", self.arm, self.board, self.monitor)]
        self.chassis_stages = [ChassisReadStage(self.chassis, self.board, self.telemetry),
                               ActuatorGuard("chassis_guard", self.chassis, self.board, self.monitor)]
        self._configure()
        self.watch = BusWatch(self.channel, self.host)
        self.n = 0
        for _ in range(30):  # activation, closed-loop control confirmed by a heartbeat
            self.tick()
        assert self.board.mode == "run" and self.telemetry.faults() == []

    def _configure(self):
        # configure() waits for replies and heartbeats: on a manual clock, time must pass meanwhile.
        configure_on_manual_clock(self.clock, [self.arm, self.chassis], 1_000_000)

    def tick(self):
        """One control tick (and a chassis tick every other one): command as the control stages
        do while running, wait for the answers of that time, then the daemon's stages."""
        self.clock.advance(TICK_NS)
        t = self.clock.now_ns()
        running = self.board.mode == "run"
        self.arm.write(t, ArmCommand(np.full(5, 0.3 if running else 0.0)))
        chassis_tick = self.n % 2 == 0
        if chassis_tick:
            self.chassis.write(t, ChassisCommand(1.0 if running else 0.0, 0.0, 0.0))
        self.watch.wait()
        for stage in self.arm_stages:
            stage.step(t)
        if chassis_tick:
            for stage in self.chassis_stages:
                stage.step(t)
        self.n += 1
        return t

    def run_until_fault(self, max_ticks):
        for _ in range(max_ticks):
            t = self.tick()
            if self.telemetry.faults():
                return t
        raise AssertionError(f"no fault within {max_ticks} ticks")

    def assert_safe(self):
        """The documented reaction: idle, every answering joint damped, every wheel at zero."""
        assert self.board.mode == "idle"
        for _ in range(2):  # the chassis guard runs on the next chassis tick at the latest
            self.tick()
        wait_for(lambda: all(damped(m) for m in self.motors if not m.silent))
        wait_for(lambda: all(n.input_vel == 0.0 for n in self.nodes))
        (event,) = self.monitor.events
        assert event.safe_ns is not None and event.safe_ns - event.detected_ns <= 2 * TICK_NS

    def rearm(self):
        self.board.mode = "run"  # ctl/mode run, as an operator would
        for _ in range(30):
            self.tick()

    def close(self):
        self.arm.close()
        self.chassis.close()
        self.robot.close()


def damped(motor, damping_kd=1.0):
    p, v, kp, kd, t = motor.command
    return kp == 0.0 and abs(v) < 0.02 and abs(kd - damping_kd) < 0.002


rig = rig_fixture(Rig)


def test_silent_arm_joint_is_seen_within_the_reply_timeout_and_stops_the_robot(rig):
    r = rig()
    r.motors[2].silent = True
    silent_from = r.clock.now_ns()
    t = r.run_until_fault(10)
    assert 20_000_000 < t - silent_from <= 20_000_000 + 2 * TICK_NS  # reply_timeout_ms 20, then the next tick
    (msg,) = r.telemetry.faults()
    assert msg == {"t_ns": t, "device": "arm/2", "fault": "no_reply", "action": ACTION_IDLE}
    r.assert_safe()


def test_wheel_axis_error_from_the_heartbeat_stops_the_robot(rig):
    r = rig()
    r.nodes[1].inject_error(0x20)
    from_ns = r.clock.now_ns()
    t = r.run_until_fault(30)
    assert t - from_ns <= 100_000_000 + 2 * TICK_NS  # the next heartbeat (every 100 ms) shows it
    (msg,) = r.telemetry.faults()
    assert (msg["device"], msg["fault"]) == ("wheel/1", "axis_error")
    r.assert_safe()
    # re-armed: activation clears the node's error, the fault is over
    r.rearm()
    assert r.telemetry.faults()[-1]["action"] == ACTION_RECOVERED
    assert all(n.axis_state == AxisState.CLOSED_LOOP_CONTROL for n in r.nodes)


def test_wheel_heartbeat_that_stops_is_a_fault_after_its_timeout(rig):
    r = rig()
    r.nodes[3].heartbeat_period_ns = 10**15  # encoder estimates go on, heartbeats stop
    from_ns = r.clock.now_ns()
    t = r.run_until_fault(120)
    assert t - from_ns <= 300_000_000 + 100_000_000 + 2 * TICK_NS  # heartbeat_timeout_ms past the last one
    (msg,) = r.telemetry.faults()
    assert (msg["device"], msg["fault"]) == ("wheel/3", "heartbeat_timeout")
    r.assert_safe()


def test_error_passive_is_a_warning_and_motion_goes_on(rig, caplog):
    r = rig()
    before = r.channel.stats.error_frames
    r.host.send_error_frame(CONTROLLER, bytes([0, 0x20, 0, 0, 0, 0, 0, 0]))  # TX error passive
    wait_for(lambda: r.channel.stats.error_frames == before + 1)
    assert r.channel.bus_state == "error-passive"
    for _ in range(10):
        r.tick()
    assert r.board.mode == "run" and r.telemetry.faults() == []
    assert not damped(r.motors[0]) and r.nodes[0].input_vel != 0.0
    assert sum("error-active -> error-passive" in rec.getMessage() for rec in caplog.records) == 1
    r.host.send_error_frame(CONTROLLER, bytes([0, 0x40, 0, 0, 0, 0, 0, 0]))  # back to error active
    wait_for(lambda: r.channel.bus_state == "error-active")


def test_bus_off_stops_the_robot_until_the_controller_restarts_and_an_operator_rearms(rig):
    r = rig()
    before = r.channel.stats.error_frames
    r.host.send_error_frame(BUS_OFF)
    wait_for(lambda: r.channel.stats.error_frames == before + 1)
    assert r.channel.bus_state == "bus-off"
    r.run_until_fault(2)
    msgs = r.telemetry.faults()
    assert [(m["device"], m["fault"]) for m in msgs] == [(f"can/{r.channel.channel}", "bus_off")]
    r.assert_safe()
    r.rearm()  # still bus-off: re-activation does not clear it
    assert r.board.mode == "idle"
    r.host.send_error_frame(RESTARTED)
    wait_for(lambda: r.channel.bus_state == "error-active")
    r.rearm()
    assert r.board.mode == "run"
    assert r.telemetry.faults()[-1] == {"t_ns": pytest.approx(r.telemetry.faults()[-1]["t_ns"]), "device": f"can/{r.channel.channel}",
                                        "fault": "bus_off", "action": ACTION_RECOVERED}
