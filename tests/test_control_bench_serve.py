"""`hamletd bench serve` per SPEC: the JSON's fields, --strategy none, bad input in one line."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hamletd.cli.main import main

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture()
def scenarios(tmp_path):
    path = tmp_path / "serves.json"
    path.write_text(json.dumps([{"name": "lift", "position": [5.6, 1.8, 2.4], "velocity": [-26.15, 0.0, 18.31], "jitter": False, "shot": "lift"}]))
    return path


@pytest.mark.parametrize("strategy", ["model", "none", None])  # None: no --strategy, SPEC's default (learned)
def test_bench_serve_writes_the_spec_json_and_a_png(tmp_path, scenarios, strategy, capsys):
    out = tmp_path / "serve.json"
    chosen = [] if strategy is None else ["--strategy", strategy]
    assert main(["bench", "serve", *chosen, "--trials", "1", "--scenarios", str(scenarios), "--seed", "3", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    strategy = strategy or "learned"
    assert set(doc) == {
        "strategy", "trials", "preset", "chassis", "hit_rate", "success_rate", "reachable_rate", "hit_rate_reachable",
        "success_rate_reachable", "sim_seconds", "wall_seconds", "outcomes",
    } | ({"fallback_rate"} if strategy == "learned" else set())
    assert doc["chassis"] == "hamlet"
    assert doc["preset"] in ("ideal", "hall")
    assert doc["strategy"] == strategy and doc["trials"] == 1
    [o] = doc["outcomes"]
    assert set(o) == {"scenario", "shot", "trial", "hit", "success", "reachable", "landing"}
    assert o["scenario"] == "lift" and o["shot"] == "lift" and o["trial"] == 0
    # a lift landing near home: reachable whatever the strategy (none included)
    assert o["reachable"] is True and doc["reachable_rate"] == 1.0
    assert doc["sim_seconds"] > 1.0 and doc["wall_seconds"] > 0.0
    assert out.with_suffix(".png").stat().st_size > 10_000
    table = capsys.readouterr().out
    assert "overall" in table and "lift" in table
    assert "success | reachable" in table  # the per-shot table
    if strategy == "none":
        # parked off the court: a miss, and the landing is the served shuttle's
        assert doc["hit_rate"] == 0.0 and not o["hit"]
        x, y = o["landing"]
        assert -6.0 < x < -3.0 and abs(y - 1.8) < 0.5
    elif strategy == "model":
        assert doc["hit_rate"] == 1.0 and doc["success_rate"] == 1.0
        assert doc["hit_rate_reachable"] == 1.0 and doc["success_rate_reachable"] == 1.0
    else:
        assert 0.0 <= doc["fallback_rate"] <= 1.0


def test_a_bad_scenarios_file_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"name": "x", "position": [5, 0], "velocity": [-20, 0, 10]}]))
    proc = subprocess.run([sys.executable, "-m", "hamletd", "bench", "serve", "--scenarios", str(bad)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("hamletd: ") and str(bad) in lines[0] and "position" in lines[0]


def test_a_bad_policy_model_is_one_line_and_exit_2(tmp_path, scenarios):
    model = tmp_path / "policy.onnx"
    model.write_text("not a model")
    config = tmp_path / "c.toml"
    config.write_text(f'[policy]\nmodel = "{model}"\n')
    proc = subprocess.run([sys.executable, "-m", "hamletd", "bench", "serve", "--config", str(config), "--strategy", "learned",
                           "--scenarios", str(scenarios), "--trials", "1"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()  # nothing before it: no heading, no pybullet banner
    assert len(lines) == 1 and lines[0].startswith(f"hamletd: {model}: not an ONNX file")


def test_strategy_model_runs_pi_pm_whatever_the_config_says(tmp_path, scenarios):
    # A config deploying the learned policy (here with no model file at all): --strategy model
    # and none are pi_PM's arm, never the ONNX policy.
    config = tmp_path / "c.toml"
    config.write_text(f'[arm]\nstrategy = "learned"\n[policy]\nmodel = "{tmp_path / "absent.onnx"}"\n')
    for strategy in ("model", "none"):
        out = tmp_path / f"{strategy}.json"
        assert main(["bench", "serve", "--config", str(config), "--strategy", strategy, "--trials", "1",
                     "--scenarios", str(scenarios), "--json", str(out)]) == 0
        assert json.loads(out.read_text())["strategy"] == strategy
