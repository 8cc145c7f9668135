"""The ODrive chassis driver against emulated ODrive nodes on python-can's virtual bus: activation,
world-frame commands, odometry and localisation, and every fault path."""

import math
import struct
import uuid

import can
import numpy as np
import pytest

from can_rigs import BusWatch, configure_on_manual_clock, rig_fixture, wait_for
from drivers.can_channel import CanChannel
from drivers.chassis.odrive_cansimple import AxisState, Command, ControlMode, InputMode, arbitration_id
from drivers.chassis.odrive_chassis import OdriveChassis
from drivers.emulators.fleet import emulate_robot
from hamletd.core.devices import ChassisCommand
from hamletd.core.clock import MonotonicClock
from hamletd.config import HamletConfig
from hamletd.config.drivers import DriversConfig
from hamletd.core.errors import HardwareError


class Rig:
    def __init__(self, clock, start_pose=(0.0, 0.0, 0.0), node_setup=None, **chassis_fields):
        name = f"chassis-{uuid.uuid4().hex[:8]}"
        data = HamletConfig().drivers.model_dump()
        data.update(interface="virtual", arm_channel=name + "-arm", chassis_channel=name)
        data["chassis"].update(chassis_fields)
        self.config = DriversConfig.model_validate(data)
        self.clock = clock
        self.channel = CanChannel("virtual", name, clock)
        self.profile = HamletConfig().chassis.active
        self.robot = emulate_robot(self.config, self.profile.wheels, clock, start=False)
        self.nodes = self.robot.nodes
        for node in self.nodes:
            if node_setup is not None:
                node_setup(node)
        for host in self.robot.hosts:
            host.start()
        self.host = next(h for h in self.robot.hosts if h.bus.channel_info.endswith(name))
        self.chassis = OdriveChassis(self.config.chassis, self.profile, self.channel, clock, start_pose)
        self.watch = None

    def configure(self):
        """configure() waits for heartbeats; on a manual clock, time must pass meanwhile."""
        if not self.clock.is_manual:
            return self.chassis.configure()
        configure_on_manual_clock(self.clock, [self.chassis], 10_000_000)

    def tick(self, command=(0.0, 0.0, 0.0), dt_ms=10.0):
        """Advance the clock, write, wait until the nodes' frames of that time are in, read."""
        if self.watch is None:  # the channel opens in configure()
            self.watch = BusWatch(self.channel, self.host)
        self.clock.advance(int(dt_ms * 1e6))
        t = self.clock.now_ns()
        self.chassis.write(t, ChassisCommand(*command))
        self.watch.wait()
        return self.chassis.read(t)

    def close(self):
        self.chassis.close()
        self.robot.close()


rig = rig_fixture(Rig)


def active(r):
    r.configure()
    r.chassis.activate()
    wait_for(lambda: all(n.axis_state == AxisState.CLOSED_LOOP_CONTROL for n in r.nodes))
    for _ in range(11):  # past the next heartbeat, which confirms closed-loop control
        state = r.tick()
    assert state.fault is None
    return state


def test_activation_sequence(rig):
    r = rig()
    r.configure()
    assert all(n.axis_state == AxisState.IDLE for n in r.nodes)  # configure only listens
    active(r)
    for node in r.nodes:
        assert node.control_mode == ControlMode.VELOCITY_CONTROL and node.input_mode == InputMode.PASSTHROUGH
        assert node.requested_states == [AxisState.CLOSED_LOOP_CONTROL]
    r.chassis.close()
    wait_for(lambda: all(n.axis_state == AxisState.IDLE for n in r.nodes))


def test_world_frame_command_drives_and_odometry_follows(rig):
    r = rig(start_pose=(-3.0, 1.0, math.pi / 2))  # facing +y
    active(r)
    for _ in range(50):  # world +x at 1 m/s for 0.5 s: sideways for the chassis
        state = r.tick((1.0, 0.0, 0.0))
    # 20 ms wheel lag, give or take the one or two 10 ms ticks the emulated nodes' thread may
    # answer late on a loaded machine
    assert state.x == pytest.approx(-3.0 + 0.5 - 0.02, abs=0.025)
    assert state.y == pytest.approx(1.0, abs=1e-3)
    assert state.alpha == pytest.approx(math.pi / 2, abs=1e-3)
    assert (state.vx, state.vy, state.omega) == pytest.approx((1.0, 0.0, 0.0), abs=0.01)
    for _ in range(50):
        state = r.tick((0.0, 0.0, 1.0))
    assert state.alpha == pytest.approx(math.pi / 2 + 0.5, abs=0.03)
    assert state.omega == pytest.approx(1.0, abs=0.01)


def test_wheel_speeds_are_scaled_down_together(rig):
    r = rig()
    active(r)
    r.tick((20.0, 5.0, 0.0))
    kinematic = r.chassis._kinematics.wheel_speeds([20.0, 5.0, 0.0])
    # The nodes take their commands one frame at a time: wait until every wheel that turns has its own.
    wait_for(lambda: all(n.input_vel != 0.0 for n, k in zip(r.nodes, kinematic) if k != 0.0))
    speeds = np.array([n.input_vel for n in r.nodes])
    assert np.max(np.abs(speeds)) == pytest.approx(15.0, rel=1e-5)
    assert speeds / np.max(np.abs(speeds)) == pytest.approx(kinematic / np.max(np.abs(kinematic)), rel=1e-5)


def test_localisation_fix_corrects_the_pose(rig):
    r = rig(start_pose=(-3.6, 0.0, 0.0))
    active(r)
    t = r.clock.now_ns()
    assert r.chassis.apply_localisation(t, -3.0, 0.2, 0.1, std_m=0.01, std_alpha=0.01)
    state = r.tick()
    assert (state.x, state.y, state.alpha) == pytest.approx((-3.0, 0.2, 0.1), abs=0.01)


def test_silent_nodes_at_start_are_a_hardware_error(rig):
    def fast_heartbeats(node):
        node.heartbeat_period_ns = 20_000_000

    r = rig(clock=MonotonicClock(), heartbeat_timeout_ms=60.0, encoder_timeout_ms=30.0, node_setup=fast_heartbeats)
    r.nodes[1].silent = True
    r.nodes[3].silent = True
    with pytest.raises(HardwareError) as exc:
        r.configure()
    assert str(exc.value) == (f"chassis: no heartbeat from ODrive nodes 2, 4 and no encoder estimates from "
                              f"ODrive nodes 2, 4 on CAN {r.channel.name} within 60 ms")


def stopped(nodes, skip=()):
    return all(n.input_vel == 0.0 for i, n in enumerate(nodes) if i not in skip)


def test_encoder_timeout_fault_stops_every_wheel(rig):
    r = rig()
    active(r)
    r.tick((1.0, 0.0, 0.0))
    r.nodes[1].silent = True
    for _ in range(5):
        state = r.tick((1.0, 0.0, 0.0))
    assert state.fault is None
    state = r.tick((1.0, 0.0, 0.0), dt_ms=10)
    assert state.fault == "wheel 1 (ODrive node 2): no encoder estimates for 60 ms (timeout 50 ms)"
    wait_for(lambda: stopped(r.nodes, skip=(1,)))
    r.tick((1.0, 0.0, 0.0))  # ignored while faulted
    wait_for(lambda: stopped(r.nodes, skip=(1,)))


def test_heartbeat_timeout(rig):
    r = rig()
    active(r)
    r.nodes[2].heartbeat_period_ns = 10**15  # encoder estimates keep coming, heartbeats stop
    faults = [r.tick().fault for _ in range(40)]
    first = next(f for f in faults if f)
    assert first.startswith("wheel 2 (ODrive node 3): no heartbeat for ") and first.endswith("(timeout 300 ms)")


def test_axis_error_is_decoded(rig):
    r = rig()
    active(r)
    r.tick((1.0, 0.0, 0.0))
    r.nodes[2].inject_error(0x200 | 0x20)
    faults = [r.tick((1.0, 0.0, 0.0)).fault for _ in range(12)]  # within one heartbeat period
    assert faults[-1] == "wheel 2 (ODrive node 3): axis error 0x220 (DRV_FAULT | DC_BUS_UNDER_VOLTAGE)"
    wait_for(lambda: stopped(r.nodes))
    # activation clears the node's errors and the latched fault
    r.chassis.activate()
    wait_for(lambda: r.nodes[2].axis_state == AxisState.CLOSED_LOOP_CONTROL)
    assert all(r.tick().fault is None for _ in range(12))


def test_node_that_never_reaches_closed_loop(rig):
    r = rig()
    r.nodes[0].calibrated = False
    r.configure()
    r.chassis.activate()
    faults = [r.tick(dt_ms=20).fault for _ in range(30)]
    assert faults[20] is None  # 420 ms
    assert faults[-1] == "wheel 0 (ODrive node 1): not in closed-loop control 500 ms after activation (IDLE)"


def test_node_leaving_closed_loop(rig):
    r = rig()
    active(r)
    r.nodes[3].axis_state = AxisState.IDLE
    faults = [r.tick().fault for _ in range(12)]
    assert faults[-1] == "wheel 3 (ODrive node 4): left closed-loop control (IDLE)"


def test_watchdog_of_the_node_is_fed_by_writes(rig):
    def watchdog(node):
        node.watchdog_timeout_ns = 50_000_000

    r = rig(node_setup=watchdog)
    active(r)
    assert all(r.tick((0.5, 0.0, 0.0)).fault is None for _ in range(30))
    # a loop that stops writing lets the ODrive watchdog trip: decoded like any axis error
    for _ in range(12):
        before = r.channel.stats.rx_frames
        r.clock.advance(10_000_000)
        wait_for(lambda: r.channel.stats.rx_frames >= before + 4)
    fault = r.chassis.read(r.clock.now_ns()).fault
    assert fault == "wheel 0 (ODrive node 1): axis error 0x1000000 (WATCHDOG_TIMER_EXPIRED)"


def test_polled_encoder_estimates(rig):
    def polled_only(node):
        node.encoder_period_ns = 0  # answers RTR requests only

    r = rig(poll_encoder_estimates=True, node_setup=polled_only)
    active(r)
    for _ in range(30):
        state = r.tick((0.0, 1.0, 0.0))
    assert state.fault is None and state.vy == pytest.approx(1.0, abs=0.02) and state.y > 0.2


def test_bad_encoder_frames_are_refused(rig):
    r = rig()
    active(r)
    r.host.bus.send(can.Message(arbitration_id=arbitration_id(1, Command.GET_ENCODER_ESTIMATES),
                                data=struct.pack("<ff", math.nan, 0.0), is_extended_id=False))
    r.host.bus.send(can.Message(arbitration_id=arbitration_id(2, Command.HEARTBEAT), data=bytes(2), is_extended_id=False))
    wait_for(lambda: r.channel.stats.bad_frames == 2)
    assert r.tick().fault is None
