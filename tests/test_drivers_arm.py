"""The MIT-mode arm driver against emulated motors on python-can's virtual bus: sequencing, commands,
and every fault path (timeout, vendor error codes, motor mode lost, bus-off, receive failure, bad frames)."""

import logging
import uuid

import numpy as np
import pytest

from can_rigs import BusWatch, rig_fixture, wait_for
from drivers.arm.mit_arm import MitArm
from drivers.can_channel import CanChannel
from drivers.can_error_frames import BUS_OFF, RESTARTED
from drivers.emulators.fleet import emulate_robot
from hamletd.core.devices import ArmCommand
from hamletd.core.clock import MonotonicClock
from hamletd.config import HamletConfig
from hamletd.config.drivers import DriversConfig
from hamletd.core.errors import HardwareError
from hamletd.core.robot_model import ArmLimits

import can


def drivers_config(channel: str, joint_changes: dict[int, dict] | None = None, **arm_fields) -> DriversConfig:
    data = HamletConfig().drivers.model_dump()
    data.update(interface="virtual", arm_channel=channel, chassis_channel=channel + "-chassis")
    data["arm"].update(arm_fields)
    for index, changes in (joint_changes or {}).items():
        data["arm"]["joints"][index].update(changes)
    return DriversConfig.model_validate(data)


class Rig:
    def __init__(self, clock, joint_changes=None, limits=None, **arm_fields):
        name = f"arm-{uuid.uuid4().hex[:8]}"
        self.config = drivers_config(name, joint_changes, **arm_fields)
        self.clock = clock
        self.robot = emulate_robot(self.config, HamletConfig().chassis.active.wheels, clock)
        self.host = self.robot.hosts[0]
        self.motors = self.robot.motors
        self.channel = CanChannel("virtual", name, clock)
        self.arm = MitArm(self.config.arm, self.channel, clock, limits=limits)
        self.watch = None

    def tick(self, qd=(0.0,) * 5, dt_ms=5.0):
        """Advance the clock, write, wait until every answer is in, read."""
        if self.watch is None:  # the channel opens in configure()
            self.watch = BusWatch(self.channel, self.host)
        if self.clock.is_manual:
            self.clock.advance(int(dt_ms * 1e6))
        t = self.clock.now_ns()
        self.arm.write(t, ArmCommand(np.array(qd, dtype=float)))
        self.watch.wait()
        return self.arm.read(t)

    def close(self):
        self.arm.close()
        self.robot.close()


rig = rig_fixture(Rig)


def test_enable_command_damping_disable_sequence(rig):
    r = rig(joint_changes={1: {"direction": -1, "zero_offset_rad": 0.5}})
    for motor in r.motors:
        motor.coulomb_friction = 0.0  # so the pure-damping velocity loop tracks closely
    r.arm.configure()
    assert all(m.mode_changes == [] and not m.enabled for m in r.motors)  # configure only asks
    r.arm.activate()
    wait_for(lambda: all(m.enabled for m in r.motors))
    state = r.tick([0.4, 0.3, 0.0, 0.0, -0.2])
    assert state.fault is None
    wait_for(lambda: all(m.commands_received >= 1 for m in r.motors))
    p, v, kp, kd, t = r.motors[1].command
    assert kp == 0.0 and kd == pytest.approx(1.5, abs=0.002)
    assert t == pytest.approx(0.0, abs=288 / 4095)  # one count of the +-144 N m range
    assert v == pytest.approx(-0.3, abs=0.025)  # direction -1
    assert r.motors[0].command[1] == pytest.approx(0.4, abs=0.025)
    assert r.motors[4].command[1] == pytest.approx(-0.2, abs=0.025)

    for _ in range(40):  # 0.2 s of motion
        state = r.tick([0.4, 0.3, 0.0, 0.0, -0.2])
    assert state.qd[0] == pytest.approx(0.4, abs=0.05)
    assert state.qd[1] == pytest.approx(0.3, abs=0.05)  # joint side again
    assert state.q[1] == pytest.approx(0.5 - r.motors[1].position, abs=1e-3)

    r.arm.deactivate()
    wait_for(lambda: r.motors[0].command[1] == pytest.approx(0.0, abs=0.02))
    p, v, kp, kd, t = r.motors[0].command
    assert kp == 0.0 and kd == pytest.approx(1.0, abs=0.002)
    state = r.tick([1.0, 1.0, 1.0, 1.0, 1.0])  # ignored while inactive
    assert r.motors[2].command[1] == pytest.approx(0.0, abs=0.02)
    r.arm.close()
    wait_for(lambda: all(m.mode_changes[-1:] == ["disable"] for m in r.motors))
    r.arm.close()  # idempotent


def test_motors_that_answer_only_when_enabled(rig):
    r = rig(joint_changes={0: {"enable_before_query": True}})
    r.motors[0].needs_enable_to_reply = True
    r.arm.configure()
    assert r.motors[0].mode_changes == ["enable"] and r.motors[1].mode_changes == []


def test_silent_motor_at_start_is_a_hardware_error(rig):
    r = rig(clock=MonotonicClock(), probe_timeout_ms=60.0)
    r.motors[3].silent = True
    with pytest.raises(HardwareError) as exc:
        r.arm.configure()
    assert str(exc.value) == f"arm: no reply on CAN {r.channel.name} within 60 ms from arm joint 3 (forearm_roll, CAN id 4)"
    assert not r.channel.is_open  # released


def damped(motor, damping_kd=1.0):
    p, v, kp, kd, t = motor.command
    return kp == 0.0 and abs(v) < 0.02 and abs(kd - damping_kd) < 0.002


def test_reply_timeout_is_a_fault_and_a_safe_stop(rig):
    r = rig()
    r.arm.configure()
    r.arm.activate()
    wait_for(lambda: all(m.enabled for m in r.motors))
    assert r.tick([0.5] * 5).fault is None  # the enable replies are in before joint 2 falls silent
    r.motors[2].silent = True
    r.watch.wait()  # a reply of joint 2 still in flight would refresh its reply time past the fault
    assert r.tick([0.5] * 5, dt_ms=5).fault is None  # its first unanswered command
    assert r.tick([0.5] * 5, dt_ms=20).fault is None  # 20 ms: not yet more than the timeout
    state = r.tick([0.5] * 5, dt_ms=5)
    assert state.fault == "arm joint 2 (elbow_pitch, CAN id 3): no reply for 25 ms (timeout 20 ms)"
    wait_for(lambda: all(damped(m) for i, m in enumerate(r.motors) if i != 2))
    state = r.tick([0.5] * 5)  # commands are ignored while faulted
    assert state.fault is not None
    wait_for(lambda: all(damped(m) for i, m in enumerate(r.motors) if i != 2))
    # re-activation clears the fault; the motor is still silent, so it comes back after the timeout
    r.arm.activate()
    assert r.tick([0.5] * 5, dt_ms=5).fault is None
    assert r.tick([0.5] * 5, dt_ms=25).fault.startswith("arm joint 2 (elbow_pitch, CAN id 3): no reply")


def test_cubemars_error_code_is_decoded(rig):
    r = rig()
    r.arm.configure()
    r.arm.activate()
    assert r.tick().fault is None
    r.motors[1].error_code = 2
    state = r.tick()
    assert state.fault == "arm joint 1 (shoulder_pitch, CAN id 2): over-current (code 2)"
    wait_for(lambda: damped(r.motors[0]))


def test_damiao_faults_and_clear_on_activate(rig):
    r = rig(joint_changes={i: {"reply_format": "damiao"} for i in range(5)})
    r.arm.configure()
    r.arm.activate()
    wait_for(lambda: all(m.enabled for m in r.motors))
    assert r.tick().fault is None
    r.motors[3].error_code = 0xB
    r.motors[3].enabled = False
    assert r.tick().fault == "arm joint 3 (forearm_roll, CAN id 4): MOS over-temperature (state 0xb)"
    r.watch.wait()  # a reply still carrying 0xb, read after activate(), would latch the fault again
    r.arm.activate()  # sends the Damiao clear-error frame, then enable
    wait_for(lambda: "clear error" in r.motors[3].mode_changes and r.motors[3].enabled)
    assert r.tick().fault is None


def test_damiao_motor_dropping_out_of_motor_mode(rig):
    r = rig(joint_changes={i: {"reply_format": "damiao"} for i in range(5)})
    r.arm.configure()
    r.arm.activate()
    wait_for(lambda: all(m.enabled for m in r.motors))
    assert r.tick().fault is None  # the enable replies are in before time jumps
    assert r.tick(dt_ms=30).fault is None
    r.motors[4].enabled = False  # e.g. its own CAN timeout tripped
    assert r.tick().fault == "arm joint 4 (wrist_pitch, CAN id 5): motor reports disabled after enable"


def test_bus_off_is_a_fault_until_reactivated(rig):
    r = rig()
    r.arm.configure()
    r.arm.activate()
    assert r.tick().fault is None
    r.host.send_error_frame(BUS_OFF)
    wait_for(lambda: r.channel.stats.error_frames == 1)
    state = r.arm.read(r.clock.now_ns())
    assert state.fault == f"CAN {r.channel.name}: bus-off"
    r.host.send_error_frame(RESTARTED)
    wait_for(lambda: r.channel.fault is None)
    assert r.tick().fault == f"CAN {r.channel.name}: bus-off"  # latched
    r.arm.activate()
    assert r.tick().fault is None


def test_bad_frames_are_refused_and_logged_never_fatal(rig, caplog):
    r = rig()
    r.arm.configure()
    r.arm.activate()
    with caplog.at_level(logging.WARNING, logger="drivers.can_channel"):
        # too short, a CAN id no joint has, a 5-byte frame: all on the master id
        for data in (b"\x01\x02", bytes([9, 0, 0, 0, 0, 0, 0, 0]), bytes(5)):
            r.host.bus.send(can.Message(arbitration_id=0, data=data, is_extended_id=False))
        wait_for(lambda: r.channel.stats.bad_frames == 3)
    refusals = [rec for rec in caplog.records if "refused frame id 0x000" in rec.message]
    assert len(refusals) == 1  # the first is logged, the rest counted
    assert r.tick([0.1] * 5).fault is None  # still working


def test_non_finite_command_is_refused_with_a_fault(rig):
    r = rig()
    r.arm.configure()
    r.arm.activate()
    r.tick()
    r.arm.write(r.clock.now_ns(), ArmCommand(np.array([0.0, np.nan, 0.0, 0.0, 0.0])))
    assert "not 5 finite joint velocities" in r.arm.read(r.clock.now_ns()).fault
    wait_for(lambda: all(damped(m) for m in r.motors))


def test_joint_limits_stop_motion_past_them(rig):
    limits = ArmLimits(lower=np.full(5, -1.0), upper=np.full(5, 1.0), velocity=np.full(5, 2.0), effort=np.full(5, 10.0))
    r = rig(limits=limits)
    r.motors[0].position = 1.2  # beyond the upper limit
    r.arm.configure()
    r.arm.activate()
    r.tick([0.5, 9.0, 0.0, 0.0, 0.0])
    r.tick([0.5, 9.0, 0.0, 0.0, 0.0])
    assert r.motors[0].command[1] == pytest.approx(0.0, abs=0.02)  # would go further out
    assert r.motors[1].command[1] == pytest.approx(2.0, abs=0.025)  # URDF speed limit
    r.tick([-0.5, 0.0, 0.0, 0.0, 0.0])
    assert r.motors[0].command[1] == pytest.approx(-0.5, abs=0.025)  # back inside is fine


def test_receive_failure_is_a_fault(rig):
    r = rig(clock=MonotonicClock())
    r.arm.configure()
    r.arm.activate()
    r.channel._bus.shutdown()  # the interface goes away under the notifier
    wait_for(lambda: r.channel.fault is not None)
    state = r.arm.read(r.clock.now_ns())
    assert state.fault.startswith(f"CAN {r.channel.name}: ") and "failed" in state.fault
