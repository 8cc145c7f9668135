"""SPEC: every subcommand takes --config PATH; a bad one given is one line and exit 2, even where
the command itself does not depend on the config."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("command", [
    ["zenoh", "certs", "--out", "{tmp}/certs"],
    ["calibrate", "stereo", "--left", "{tmp}/l", "--right", "{tmp}/r", "--board", "9x6", "--square", "0.025", "--out", "{tmp}/rig.toml"],
    ["train", "--out", "{tmp}/train"],
    ["config", "check"],
])
def test_a_missing_config_is_one_line_and_exit_2(tmp_path, command):
    args = [part.format(tmp=tmp_path) for part in command] + ["--config", str(tmp_path / "absent.toml")]
    r = subprocess.run([sys.executable, "-m", "hamletd", *args], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "absent.toml" in r.stderr, r.stderr
    assert not (tmp_path / "certs").exists()
