"""The daemon as systemd runs it: READY=1 once up, WATCHDOG=1 from the executive, STOPPING=1 on
SIGTERM, then a clean shutdown with a complete log; and the CLI's exit codes."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def hamletd(*args, **kw):
    return subprocess.run([sys.executable, "-m", "hamletd", *args], capture_output=True, text=True, timeout=120, **kw)


def test_version_and_help():
    v = hamletd("--version")
    assert v.returncode == 0 and v.stdout.startswith("hamletd ")
    for sub in (["--help"], ["config", "--help"], ["bench", "--help"], ["bench", "loops", "--help"]):
        r = hamletd(*sub)
        assert r.returncode == 0, (sub, r.stderr)
        assert "usage:" in r.stdout


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--duration", "-1"], "--duration"),
        (["--seed", "x"], "--seed"),
        (["nosuchcommand"], "invalid choice"),
        (["--config", "/nonexistent.toml", "--sim"], "/nonexistent.toml"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, fragment):
    r = hamletd(*args)
    assert r.returncode == 2
    assert fragment in r.stderr
    assert r.stderr.strip().count("\n") == 0, r.stderr
    assert "Traceback" not in r.stderr


def test_sigterm_under_systemd_notify(tmp_path):
    sock_path = str(tmp_path / "notify.sock")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(sock_path)
    sock.settimeout(60.0)
    log = tmp_path / "run.mcap"
    env = dict(os.environ, NOTIFY_SOCKET=sock_path, WATCHDOG_USEC="400000")
    proc = subprocess.Popen(
        [sys.executable, "-m", "hamletd", "--sim", "--realtime", "--log", str(log), "--duration", "60"],
        env={**env, "WATCHDOG_PID": ""},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        messages = []
        deadline = time.monotonic() + 60
        while not any(m.startswith("READY=1") for m in messages) and time.monotonic() < deadline:
            messages.append(sock.recv(4096).decode())
        assert any(m.startswith("READY=1") for m in messages), messages
        pings = 0
        while pings < 3:  # at half of WATCHDOG_USEC: every 0.2 s of real time
            if sock.recv(4096).decode() == "WATCHDOG=1":
                pings += 1
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        sock.close()
    assert proc.returncode == 0, err
    assert "hamletd run summary" in out
    from hamletd.telemetry.mcap_read import RunLog  # the project's own reader

    topics = {m.topic for m in RunLog(log).messages()}
    assert {"state/robot", "raw/chassis", "raw/arm", "diag/loops"} <= topics


def test_bench_loops_reports_the_spec_fields(tmp_path):
    out = tmp_path / "loops.json"
    r = hamletd("bench", "loops", "--duration", "2", "--conditions", "idle", "--json", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import json

    doc = json.loads(out.read_text())
    names = [loop["name"] for loop in doc["loops"]]
    assert names[:4] == ["perception", "control", "chassis", "diagnostics"]
    for loop in doc["loops"]:
        assert set(loop) >= {"name", "rate_hz", "wake_late_us", "compute_us", "deadline_misses", "ticks"}
        assert set(loop["wake_late_us"]) == set(loop["compute_us"]) == {"p50", "p99", "max"}
    perception = doc["loops"][0]
    assert perception["rate_hz"] == 200 and 390 <= perception["ticks"] <= 401  # 2 s at 200 Hz on the real clock
    assert "perception" in r.stdout and "worst p99 wake lateness" in r.stdout


def test_bench_loops_reports_the_learned_policys_inference_in_the_control_loop(tmp_path):
    config = tmp_path / "learned.toml"
    config.write_text('[arm]\nstrategy = "learned"\n')
    out = tmp_path / "loops.json"
    r = hamletd("bench", "loops", "--duration", "4", "--conditions", "idle", "--config", str(config), "--json", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import json

    inference = json.loads(out.read_text())["conditions"][0]["policy_inference_us"]
    assert inference["runs"] > 50  # a serve in flight: the policy ran every control tick of it
    assert 0.0 < inference["p50"] <= inference["p99"] <= inference["max"]
    assert "learned policy inference in the control loop" in r.stdout
