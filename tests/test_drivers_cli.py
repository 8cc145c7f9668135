"""`hamletd drivers scan | jog | emulate` end to end against emulated motors: in-process on the virtual
bus, and across processes on udp_multicast."""

import json
import logging
import random
import subprocess
import sys
import uuid

import pytest
import tomli_w

from can_rigs import wait_for
from drivers.emulators.fleet import emulate_robot
from hamletd.cli.main import main
from hamletd.core.clock import MonotonicClock
from hamletd.config import load_config


@pytest.fixture
def cli():
    """main() in-process; its logging set-up is undone afterwards."""
    root = logging.getLogger()
    saved = root.handlers[:], root.level
    yield main
    root.handlers[:], level = saved
    root.setLevel(level)


def config_file(tmp_path, **drivers) -> str:
    path = tmp_path / "robot.toml"
    path.write_text(tomli_w.dumps({"drivers": drivers}))
    return str(path)


@pytest.fixture
def virtual_robot(tmp_path):
    name = f"cli-{uuid.uuid4().hex[:8]}"
    path = config_file(tmp_path, interface="virtual", arm_channel=name + "-arm", chassis_channel=name + "-chassis")
    config = load_config(path)
    with emulate_robot(config.drivers, config.chassis.active.wheels, MonotonicClock()) as robot:
        yield path, robot


def test_scan_lists_every_device_as_the_spec_json(cli, virtual_robot, tmp_path, capsys):
    path, robot = virtual_robot
    robot.motors[2].position = 0.75
    out = tmp_path / "scan.json"
    assert cli(["drivers", "scan", "--config", path, "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert list(report) == ["arm", "chassis"]
    assert [a["joint"] for a in report["arm"]] == [0, 1, 2, 3, 4]
    assert [a["can_id"] for a in report["arm"]] == [1, 2, 3, 4, 5]
    assert set(report["arm"][0]) == {"joint", "can_id", "position", "velocity", "torque"}
    assert report["arm"][2]["position"] == pytest.approx(0.75, abs=1e-3)
    assert report["chassis"] == [{"node": n, "axis_state": 1, "axis_error": 0} for n in (1, 2, 3, 4)]
    # the query cannot move a motor: none was enabled, none applied a command
    assert all(not m.enabled and m.commands_received == 0 for m in robot.motors)
    text = capsys.readouterr().out
    assert "5/5 arm motors and 4/4 wheel nodes answered" in text


def test_scan_lists_only_the_devices_that_answered(cli, virtual_robot, tmp_path, capsys):
    path, robot = virtual_robot
    robot.motors[1].silent = True
    robot.nodes[3].silent = True
    robot.nodes[0].inject_error(0x200)
    out = tmp_path / "scan.json"
    assert cli(["drivers", "scan", "--config", path, "--timeout", "0.3", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert [a["joint"] for a in report["arm"]] == [0, 2, 3, 4]
    assert [c["node"] for c in report["chassis"]] == [1, 2, 3]
    assert report["chassis"][0]["axis_error"] == 0x200
    text = capsys.readouterr().out
    assert "joint 1 shoulder_pitch  CAN id 2    no reply" in text
    assert "wheel 3 node 4   no heartbeat" in text
    assert "DC_BUS_UNDER_VOLTAGE" in text


def test_scan_enables_motors_that_need_it_and_disables_them_again(cli, tmp_path):
    name = f"cli-{uuid.uuid4().hex[:8]}"
    data = load_config(config_file(tmp_path, interface="virtual", arm_channel=name, chassis_channel=name + "-c")).drivers.model_dump()
    data["arm"]["joints"][0]["enable_before_query"] = True
    path = config_file(tmp_path, **{k: v for k, v in data.items()})
    config = load_config(path)
    with emulate_robot(config.drivers, config.chassis.active.wheels, MonotonicClock()) as robot:
        robot.motors[0].needs_enable_to_reply = True
        out = tmp_path / "scan.json"
        assert cli(["drivers", "scan", "--config", path, "--json", str(out), "--timeout", "0.5"]) == 0
        assert [a["joint"] for a in json.loads(out.read_text())["arm"]] == [0, 1, 2, 3, 4]
        assert robot.motors[0].mode_changes == ["enable", "disable"]
        assert robot.motors[0].commands_received == 1  # the zero-gain query: kp = kd = 0, no torque
        assert robot.motors[0].command[2:4] == (0.0, 0.0)


def test_scan_on_a_bus_that_cannot_open(cli, tmp_path, capsys):
    path = config_file(tmp_path)
    assert cli(["drivers", "scan", "--config", path, "--interface", "socketcan", "--arm-channel", "nosuchcan0"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("hamletd: CAN socketcan nosuchcan0: cannot open the bus: ") and err.count("\n") == 1


def test_jog_refuses_without_confirmation_or_too_fast(cli, virtual_robot, capsys):
    path, robot = virtual_robot
    assert cli(["drivers", "jog", "elbow_pitch", "0.3", "--duration", "0.5", "--config", path]) == 2
    err = capsys.readouterr().err
    assert "refusing to move joint 2 (elbow_pitch) without --yes-i-am-clear" in err and err.count("\n") == 1
    assert cli(["drivers", "jog", "2", "3.0", "--duration", "0.5", "--yes-i-am-clear", "--config", path]) == 2
    assert "faster than drivers.arm.jog_max_velocity_radps = 1.0" in capsys.readouterr().err
    assert cli(["drivers", "jog", "knee", "0.3", "--duration", "0.5", "--yes-i-am-clear", "--config", path]) == 2
    assert "JOINT: 'knee' is not a joint" in capsys.readouterr().err
    assert all(m.mode_changes == [] for m in robot.motors)  # nothing was even enabled


def test_jog_moves_one_joint_slowly(cli, virtual_robot, capsys):
    path, robot = virtual_robot
    assert cli(["drivers", "jog", "elbow_pitch", "0.5", "--duration", "0.4", "--yes-i-am-clear", "--config", path]) == 0
    # triangular profile (0.2 s ramps): at most 0.5 rad/s * 0.4 s / 2 = 0.1 rad, less what the
    # emulated gear friction takes from a pure-damping velocity loop
    assert 0.04 < robot.motors[2].position <= 0.1
    assert all(m.position == 0.0 for i, m in enumerate(robot.motors) if i != 2)  # held still
    wait_for(lambda: robot.motors[2].mode_changes == ["enable", "disable"])  # the emulator's thread takes the last frame
    out = capsys.readouterr().out
    # 0.4 s at 200 Hz: 80-odd releases, each run or skipped by a late tick (a loaded machine)
    ticks = int(out.split(" rad in ")[1].split()[0])
    skipped = int(out.split(" Hz (")[1].split()[0]) if "releases skipped" in out else 0
    assert out.startswith("joint 2 (elbow_pitch): ") and 78 <= ticks + skipped <= 89


def test_jog_stops_on_a_fault(cli, virtual_robot, capsys):
    path, robot = virtual_robot
    robot.motors[2].error_code = 5
    assert cli(["drivers", "jog", "2", "0.5", "--duration", "1.0", "--yes-i-am-clear", "--config", path]) == 1
    err = capsys.readouterr().err
    assert "hamletd: jog stopped on fault: arm joint 2 (elbow_pitch, CAN id 3): encoder fault (code 5)" in err
    assert abs(robot.motors[2].position) < 0.01
    wait_for(lambda: robot.motors[0].mode_changes[-1:] == ["disable"])  # the emulator's thread takes the last frame


def test_scan_across_processes_on_udp_multicast(cli, tmp_path):
    port = random.randint(40000, 49999)
    path = config_file(tmp_path, interface="udp_multicast", arm_channel="239.74.163.2", chassis_channel="239.74.163.2",
                       bus_options={"port": port})
    emulator = subprocess.Popen([sys.executable, "-m", "hamletd", "drivers", "emulate", "--config", path, "--duration", "30"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        ready = emulator.stdout.readline()
        assert ready.startswith("emulating 5 MIT motors"), emulator.stderr.read()
        out = tmp_path / "scan.json"
        assert cli(["drivers", "scan", "--config", path, "--json", str(out)]) == 0
        report = json.loads(out.read_text())
        assert [a["can_id"] for a in report["arm"]] == [1, 2, 3, 4, 5]
        assert [c["node"] for c in report["chassis"]] == [1, 2, 3, 4]
    finally:
        emulator.terminate()
        assert emulator.wait(timeout=10) == 0
