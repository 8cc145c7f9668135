"""--inject (SPEC): parsing and its one-line refusals, and each fault in a short --sim run seen by
the daemon's own detection paths, reacted to, and published on diag/faults (MCAP) with its timing."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hamletd.core.errors import InputError
from hamletd.wiring.fault_injection import ACTION_HOLD, ACTION_IDLE, Injection, fault_source, parse_injection
from hamletd.wiring.stress_bench import measure_faults

ROOT = Path(__file__).resolve().parent.parent


def test_injections_parse_per_spec():
    assert parse_injection("arm_silent:4@2.5", 4) == Injection("arm_silent", 4, 2_500_000_000)
    assert parse_injection("wheel_fault:0@0", 4) == Injection("wheel_fault", 0, 0)
    assert parse_injection("camera_stall@1e-3", 4) == Injection("camera_stall", None, 1_000_000)
    assert parse_injection("writer_crash@7", 3).device_name == "writer"


@pytest.mark.parametrize("text, fragment", [
    ("arm_silent@1", "needs a DEVICE"), ("arm_silent:5@1", "unknown DEVICE '5'"), ("arm_silent:-1@1", "unknown DEVICE"),
    ("wheel_fault:4@1", "unknown DEVICE '4': wheel index of the chassis profile 0-3"), ("wheel_fault:@1", "needs a DEVICE"),
    ("camera_stall:left@1", "unknown DEVICE 'left'"), ("power_cut@1", "unknown KIND 'power_cut'"),
    ("arm_silent:1", "expected KIND[:DEVICE]@S"), ("arm_silent:1@soon", "S must be seconds"), ("camera_stall@nan", "S must be in"),
])
def test_bad_injections_are_refused(text, fragment):
    with pytest.raises(InputError, match="--inject") as info:
        parse_injection(text, 4)
    assert fragment in str(info.value)


@pytest.mark.parametrize("args", [["--sim", "--inject", "arm_silent:9@1"], ["--sim", "--inject", "wheel_fault@1"],
                                  ["--sim", "--inject", "camera_stall@1", "--inject", "writer_crash:7@2"]])
def test_bad_inject_on_the_command_line_is_one_line_and_exit_2(args):
    r = subprocess.run([sys.executable, "-m", "hamletd", *args, "--duration", "1"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--inject" in r.stderr, r.stderr


def test_driver_fault_texts_name_the_device_and_the_fault():
    assert fault_source("arm joint 2 (elbow_pitch, CAN id 3): no reply for 25 ms (timeout 20 ms)", "arm") == ("arm/2", "no_reply")
    assert fault_source("wheel 1 (ODrive node 2): axis error 0x20 (DRV_FAULT)", "chassis") == ("wheel/1", "axis_error")
    assert fault_source("CAN virtual can0: bus-off", "chassis") == ("can/can0", "bus_off")
    assert fault_source("chassis: refused non-finite command (nan, 0, 0)", "chassis") == ("chassis", "refused_command")


def test_each_fault_in_the_simulator_is_seen_and_reacted_to(tmp_path):
    """One short run per device fault (the writer's restart is in test_faults_writer.py)."""
    result = measure_faults(_config(), ("arm_silent:2@0.5372", "wheel_fault:1@0.5372", "camera_stall@0.5372"), tmp_path)
    rows = {r["fault"]: r for r in result["cases"]}
    arm, wheel, cameras = rows["arm_silent"], rows["wheel_fault"], rows["camera_stall"]
    assert all(r["seen"] for r in result["cases"])
    # a silent joint: past the 20 ms reply timeout, counted from the first read it left unanswered
    assert arm["device"] == "arm/2" and 20.0 < arm["detection_ms"] <= 30.0
    # an axis error: in the next heartbeat (every 100 ms)
    assert wheel["device"] == "wheel/1" and 0.0 <= wheel["detection_ms"] <= 105.0
    for r in (arm, wheel):  # both actuators safe within one tick of the slower loop (chassis, 10 ms)
        assert r["action"] == ACTION_IDLE and r["time_to_safe_ms"] <= 10.0 and r["mode_after"] == "idle"
    # cameras: 6 frames missing; the arm holds in the very tick; frames back after 0.5 s
    assert cameras["action"] == ACTION_HOLD and cameras["detection_ms"] <= 35.0 and cameras["time_to_safe_ms"] == 0.0
    assert cameras["recovered_s"] == pytest.approx(1.0372, abs=0.006) and cameras["mode_after"] == "run"
    for r in result["cases"]:
        assert [m["device"] for m in r["diag_faults_logged"]][:1] == [r["device"]]
        assert r["diag_faults_logged"][0]["fault"] == r["fault"]
    assert [m["action"] for m in cameras["diag_faults_logged"]] == [ACTION_HOLD, "recovered"]


def _config():
    from hamletd.config import load_config

    return load_config(ROOT / "hamletd.toml")


def test_inject_without_sim_is_refused_in_one_line():
    r = subprocess.run([sys.executable, "-m", "hamletd", "--inject", "camera_stall@1", "--duration", "1"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--sim" in r.stderr, r.stderr
