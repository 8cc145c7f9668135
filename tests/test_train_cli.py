"""`hamletd train` end to end on a tiny config (a Ray worker, both phases), resume, bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from hamletd.config import load_config
from hamletd.control.policy_runtime import ArmPolicyRuntime
from tests.conftest import ROOT

TINY = """
[data]
flights = "{flights}"
[env]
envs_per_worker = 2
episodes_per_world = 3
chassis_profiles = ["hamlet", "tri"]
[env.randomisation]
chassis_noise_mps = [0.5, 2.0]
[il]
steps = 1000
steps_per_iteration = 500
epochs = 2
minibatch = 256
[rl]
steps = 1000
steps_per_iteration = 500
epochs = 2
minibatch = 256
[eval]
episodes = 1
"""
KEYS = {"phase", "iteration", "env_steps", "wall_s", "mean_return", "hit_rate", "success_rate"}


def _train(*args, cwd):
    return subprocess.run([sys.executable, "-m", "hamletd", "--config", str(ROOT / "hamletd" / "hamletd.toml"), "train", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


def test_smoke_run_writes_the_outputs_and_resumes(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY.format(flights=ROOT / "policies" / "data" / "flights.jsonl"))
    out = tmp_path / "run"
    done = _train("--train-config", str(config), "--out", str(out), "--steps", "2000", "--workers", "1", "--seed", "3", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "train:" in done.stderr  # the progress bar
    metrics = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [m["phase"] for m in metrics] == ["il", "il", "rl", "rl"]
    assert all(KEYS <= set(m) for m in metrics) and metrics[-1]["env_steps"] == 2000
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 3 and 8900 <= manifest["data"]["train_flights"] <= 9000 and manifest["launches"]
    assert manifest["onnx"]["max_error_vs_torch"] <= 1e-5 and manifest["final_metrics"] == metrics[-1]
    assert (out / "curves.png").stat().st_size > 1000 and list((out / "tb").iterdir())
    runtime = ArmPolicyRuntime(out / "policy.onnx", load_config(None).policy.history)
    assert runtime.infer(np.zeros((8, 8), np.float32)).shape == (5,)
    # --resume from a finished run has nothing left to do but the export: same iterations.
    again = _train("--train-config", str(config), "--out", str(out), "--steps", "2000", "--workers", "0", "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-2000:]
    assert len((out / "metrics.jsonl").read_text().splitlines()) == 4


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rl]\nclip_epsilon = 3\n")
    done = _train("--train-config", str(bad), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert done.returncode == 2 and done.stderr.strip().count("\n") == 0 and "rl.clip_epsilon" in done.stderr
    done = _train("--out", str(tmp_path / "nothing"), "--resume", cwd=tmp_path)
    assert done.returncode == 2 and "--resume" in done.stderr and done.stderr.strip().count("\n") == 0
    # --config after the subcommand, as every subcommand takes it (SPEC)
    done = _train("--config", str(tmp_path / "absent.toml"), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert done.returncode == 2 and "absent.toml" in done.stderr and done.stderr.strip().count("\n") == 0
    bad.write_text(f'[data]\nflights = "{ROOT / "policies" / "data" / "flights.jsonl"}"\n[env]\nchassis_profiles = ["nope"]\n')
    done = _train("--train-config", str(bad), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert done.returncode == 2 and "nope" in done.stderr
    bad.write_text("[env.shot_weights]\nvolley = 1.0\n")
    done = _train("--train-config", str(bad), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert done.returncode == 2 and "shot_weights.volley" in done.stderr and done.stderr.strip().count("\n") == 0
