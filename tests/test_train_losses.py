"""The recipe's loss terms on known tensors: J_SUP, L_BL, PPO's clipped term (torchrl), the advantage
estimate, the lambda schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from policies.agent import OBS, Agent, advantage_module, baseline_loss, j_sup, lambda_at, ppo_loss
from torchrl.modules import IndependentNormal


def _agent() -> Agent:
    torch.manual_seed(0)
    return Agent(8, (16, 16, 8), (16,), np.full(5, 10.0), log_std_init=-1.0)


def test_j_sup_is_the_gaussian_log_likelihood_of_the_labelled_samples():
    loc = torch.tensor([[0.0, 1.0, 0.0, 0.0, 0.0], [5.0, 5.0, 5.0, 5.0, 5.0]])
    scale = torch.full((2, 5), 0.5)
    target = torch.tensor([[1.0, 1.0, 0.0, 0.0, 0.0], [0.0] * 5])
    valid = torch.tensor([True, False])
    # One labelled sample: 5 joints, one of them 2 sigma off.
    expected = 5 * (-math.log(0.5) - 0.5 * math.log(2 * math.pi)) - 0.5 * 2.0**2
    assert j_sup(IndependentNormal(loc, scale), target, valid).item() == pytest.approx(expected, rel=1e-6)
    assert j_sup(IndependentNormal(loc, scale), target, torch.tensor([False, False])).item() == 0.0


def test_j_sup_gradient_pulls_the_mean_toward_the_teacher():
    agent = _agent()
    obs = torch.randn(32, 8, 8)
    teacher = torch.full((32, 5), 3.0)
    before = (agent.net(obs) - teacher).abs().mean().item()
    opt = torch.optim.Adam(agent.parameters(), lr=1e-2)
    for _ in range(100):
        loss = -j_sup(agent.distribution(obs), teacher, torch.ones(32, dtype=torch.bool))
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert (agent.net(obs) - teacher).abs().mean().item() < 0.2 * before


def test_baseline_loss_is_the_mean_squared_error():
    assert baseline_loss(torch.tensor([[1.0], [2.0], [4.0]]), torch.tensor([1.0, 0.0, 1.0])).item() == pytest.approx((0 + 4 + 9) / 3)


def test_advantage_with_lambda_one_is_the_discounted_return_minus_v():
    agent = _agent()
    gamma, steps = 0.9, 4
    obs = torch.randn(1, steps + 1, 8, 8)
    rewards = torch.tensor([[1.0, 0.0, 2.0, 3.0]])
    td = TensorDict({
        OBS: obs[:, :-1],
        "next": {OBS: obs[:, 1:], "reward": rewards.unsqueeze(-1),
                 "terminated": torch.tensor([[False, False, False, True]]).unsqueeze(-1),
                 "truncated": torch.zeros(1, steps, 1, dtype=torch.bool),
                 "done": torch.tensor([[False, False, False, True]]).unsqueeze(-1)},
    }, batch_size=[1, steps])
    with torch.no_grad():
        advantage_module(agent, gamma, 1.0)(td)
        values = agent.value_net(obs[0, :-1]).squeeze(-1)
    returns = torch.tensor([1 + 0.9 * 0 + 0.81 * 2 + 0.729 * 3, 0 + 0.9 * 2 + 0.81 * 3, 2 + 0.9 * 3, 3.0])
    torch.testing.assert_close(td["value_target"][0].squeeze(-1), returns)
    torch.testing.assert_close(td["advantage"][0].squeeze(-1), returns - values)


def test_ppo_clipped_objective_from_the_library():
    agent = _agent()
    loss = ppo_loss(agent, clip_epsilon=0.2, entropy_coeff=0.0, critic_coeff=0.5)
    loss.normalize_advantage = False  # the known-tensor check reads the raw surrogate
    obs = torch.randn(2, 8, 8)
    with torch.no_grad():
        dist = agent.distribution(obs)
        action = dist.mean
        logp_now = dist.log_prob(action)
    # The old policy made these actions e^{-1} as likely: ratio e > 1 + eps for both samples.
    td = TensorDict({OBS: obs, "action": action, "action_log_prob": logp_now - 1.0,
                     "advantage": torch.tensor([[1.0], [-1.0]]), "value_target": torch.zeros(2, 1)}, batch_size=[2])
    out = loss(td)
    # min(r A, clip(r) A): A = +1 takes 1.2, A = -1 takes -e; the loss is minus their mean.
    assert out["loss_objective"].item() == pytest.approx(-(1.2 - math.e) / 2, rel=1e-4)
    assert out["clip_fraction"].item() == pytest.approx(1.0)


@pytest.mark.parametrize("schedule, at_half", [("constant", 1.0), ("linear", 0.55), ("exponential", math.sqrt(0.1))])
def test_lambda_schedule(schedule, at_half):
    assert lambda_at(0.0, 1.0, 0.1, schedule) == pytest.approx(1.0 if schedule != "constant" else 1.0)
    assert lambda_at(0.5, 1.0, 0.1, schedule) == pytest.approx(at_half)
    assert lambda_at(1.0, 1.0, 0.1, schedule) == pytest.approx(1.0 if schedule == "constant" else 0.1)
    assert lambda_at(7.0, 1.0, 0.1, schedule) == lambda_at(1.0, 1.0, 0.1, schedule)


def test_correlated_exploration_noise_keeps_unit_variance_at_the_set_correlation():
    from policies.rollout import correlated_noise

    rng = np.random.default_rng(0)
    for rho in (0.0, 0.9, 0.98):
        e = rng.standard_normal((400, 5))
        series = []
        for _ in range(2000):
            e = correlated_noise(e, rho, rng)
            series.append(e)
        x = np.stack(series)  # (time, chains, joints)
        assert abs(x.var() - 1.0) < 0.05
        lag1 = float((x[1:] * x[:-1]).mean() / x.var())
        assert abs(lag1 - rho) < 0.02
        # The tick-to-tick jump, what the acceleration penalty scores, shrinks as sqrt(2 (1 - rho)).
        jump = float(np.diff(x, axis=0).std())
        assert abs(jump - np.sqrt(2.0 * (1.0 - rho))) < 0.03
