"""The training environment: Gymnasium's contract, determinism per seed, the daemon's own path."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hamletd.config import load_config
from policies.arm_env import FlightDraw, HamletArmEnv
from tests.train_fixtures import tiny_flights, weights


@pytest.fixture
def env():
    e = HamletArmEnv(load_config(None), list(tiny_flights()), weights(), randomisation={"chassis_noise_mps": (0.5, 2.0)}, seed=4)
    yield e
    e.close()


def _teacher_episode(env, seed):
    obs, info = env.reset(seed=seed)
    trace, total, done = [obs.copy()], 0.0, False
    while not done:
        obs, reward, done, truncated, info = env.step(info["teacher_action"])
        assert not truncated
        trace.append(obs.copy())
        total += reward
    return np.stack(trace), total, info


def test_gymnasium_env_checker_passes(env):
    check_env(env, skip_render_check=True)


def test_episode_is_one_shot_and_deterministic_per_seed(env):
    a, ret_a, info_a = _teacher_episode(env, 11)
    b, ret_b, info_b = _teacher_episode(env, 11)
    assert a.shape[1:] == (8, 8) and a.dtype == np.float32 and len(a) > 50
    np.testing.assert_array_equal(a, b)
    assert ret_a == ret_b
    # pi^_PM's labels run through the learned path and the safety layer: the teacher's swing hits.
    assert info_a["hit"] and not info_a["refused"]
    assert info_a["terms"]["hit"] == weights()["hit"]
    c, _, _ = _teacher_episode(env, 12)
    assert len(c) != len(a) or not np.array_equal(c, a)


def test_an_output_out_of_the_envelope_ends_the_episode_with_the_penalty(env):
    obs, info = env.reset(seed=5)
    wild = env.action_space.high * 1.0
    done, steps = False, 0
    while not done:
        obs, reward, done, _, info = env.step(wild if steps % 2 == 0 else -wild)
        steps += 1
    assert info["refused"] and not info["hit"]
    assert info["terms"]["refused"] == -weights()["refused"]
    # The next episode starts cleanly after pi_PM finished the refused flight.
    obs, info = env.reset()
    assert obs.shape == (8, 8)


def test_episodes_are_drawn_by_shot_weight():
    flights = list(tiny_flights())
    shots = {f.shot for f in flights}
    assert "serve" in shots and len(shots) > 1
    other = sorted(shots - {"serve"})[0]
    rng = np.random.default_rng(0)
    only = FlightDraw(flights, {other: 1.0, "serve": 0.0})
    assert {only(rng).shot for _ in range(200)} == {other}
    even = FlightDraw(flights, {other: 1.0, "serve": 1.0})
    share = np.mean([even(rng).shot == "serve" for _ in range(2000)])
    assert 0.45 < share < 0.55
    # No weights: the dataset's own mix, every flight as likely as any other.
    plain = FlightDraw(flights)
    drawn = [plain(rng).name for _ in range(4000)]
    counts = np.array([drawn.count(f.name) for f in flights])
    assert counts.min() > 0.5 * counts.mean()
    with pytest.raises(ValueError, match="no flight of type"):
        FlightDraw([f for f in flights if f.shot == "serve"], {other: 1.0})


def test_a_rollout_worker_samples_the_same_for_its_seed_whatever_the_global_rng():
    """A Ray worker is a fresh process whose global torch RNG nobody seeds: its exploration must
    come from its own seed, or no run repeats."""
    import torch

    from policies.agent import Agent
    from policies.rollout import RolloutWorker

    limits = np.full(5, 10.0)
    agent_options = dict(history=8, hidden=(16, 16, 8), critic_hidden=(16,), velocity_limit=limits, log_std_init=-1.0)
    state = Agent(**agent_options).state_dict()
    env_options = dict(reward_weights=weights())
    actions = []
    for global_seed in (1, 2):
        worker = RolloutWorker(load_config(None), list(tiny_flights()), env_options, agent_options, 1, seed=3)
        torch.manual_seed(global_seed)
        try:
            actions.append(worker.collect(state, 40, teacher_share=0.0)["rollout"]["action"])
        finally:
            worker.close()
    assert np.abs(actions[0]).max() > 0.0
    np.testing.assert_array_equal(actions[0], actions[1])


def _drive_flight():
    from policies.flight_data import Flight

    # all_shots.json's drive-centre-01: flat at chest height, never down through H_b, a band hit.
    return Flight("drive-centre-01", (2.81, 0.13, 1.47), (-28.4, 0.81, 2.24), 0.22, (-3.0, 0.2), "test", 0, shot="drive")


@pytest.mark.parametrize("scope", ["every_hit", "paper_rule"])
def test_the_daemons_policy_scope_decides_where_a_band_hit_episode_ends(scope):
    env = HamletArmEnv(load_config(None), [_drive_flight()], weights(), scope=scope, seed=3)
    try:
        _, _, info = _teacher_episode(env, 7)
    finally:
        env.close()
    assert not info["refused"] and info["terms"]["refused"] == 0.0
    # paper_rule: the daemon hands the drive to pi_PM, so the episode ends with no outcome of the policy's.
    assert info["handed_over"] == (scope == "paper_rule")
    if scope == "paper_rule":
        assert not info["hit"] and info["terms"]["hit"] == 0.0
