"""Rollout workers: each owns a Gymnasium vector of ``HamletArmEnv`` (one pybullet world each) and
a copy of the actor, and returns fixed-length rollouts plus the episodes that ended in them.

``RolloutWorker`` runs in-process or as a Ray actor (``remote_workers``): a local cluster by
default, an existing one with an address. Episodes run whole across rollouts (the vector env
keeps its state), so a rollout's last step is "truncated" only where it cut an episode.
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from hamletd.config import HamletConfig
from policies.agent import Agent
from policies.arm_env import HamletArmEnv
from policies.flight_data import Flight
from policies.rewards import SUB_TERMS


def correlated_noise(previous: np.ndarray, rho: float, rng: np.random.Generator) -> np.ndarray:
    """One step of unit-variance AR(1) noise, e_t = rho e_(t-1) + sqrt(1 - rho^2) w_t.

    White exploration noise at the 200 Hz control rate is mostly jerk: every tick's command jumps
    by the whole spread, and the acceleration and jerk penalties (which score the command) then
    outweigh the sparse hit and success rewards by 20-50x (run 2026-12-17's RL phase). Noise
    correlated over a swing's length explores where and when to swing instead, the argument of
    gSDE (Raffin et al., "Smooth exploration for robotic reinforcement learning", CoRL 2021). Each
    step's marginal is still N(0, 1), so the actor's Gaussian log-likelihood (PPO's ratio) is that
    of the action taken, as with gSDE's and colored-noise exploration.
    """
    return rho * previous + math.sqrt(1.0 - rho * rho) * rng.standard_normal(previous.shape)


class _TeacherShareEnv(HamletArmEnv):
    """DAgger's mixture per episode: pi^_PM drives with probability ``teacher_share``."""

    teacher_share = 0.0

    def reset(self, *, seed=None, options=None):
        options = dict(options or {})
        options.setdefault("teacher_drives", bool(self._rng.random() < self.teacher_share))
        return super().reset(seed=seed, options=options)


class RolloutWorker:
    def __init__(self, config: HamletConfig, flights: list[Flight], env_options: dict, agent_options: dict, envs: int, seed: int) -> None:
        torch.set_num_threads(1)
        self.seed = seed

        def make(i: int):
            return lambda: _TeacherShareEnv(config, flights, seed=seed * 100 + i, **env_options)

        self.vec = gym.vector.SyncVectorEnv([make(i) for i in range(envs)], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
        self.agent = Agent(**agent_options)
        self._obs: np.ndarray | None = None
        self._info: dict | None = None
        self._returns = np.zeros(envs)
        self._steps = np.zeros(envs, dtype=int)
        self._terms = np.zeros((envs, len(SUB_TERMS)))
        self._noise_rng = np.random.default_rng(seed)
        # The actor's samples from a generator of this worker's own: a Ray worker is a process of
        # its own whose global torch RNG nobody seeds, and a run must repeat for its seed.
        self._sample_gen = torch.Generator().manual_seed(seed)
        self._noise = self._noise_rng.standard_normal((envs, 5))

    def collect(self, state: dict[str, torch.Tensor], steps_per_env: int, teacher_share: float, deterministic: bool = False,
                noise_correlation: float = 0.0) -> dict[str, Any]:
        """``steps_per_env`` steps of every env under ``state``'s actor; the rollout and its episodes.
        ``noise_correlation`` > 0 samples the actor's Gaussian through AR(1) noise (``correlated_noise``)."""
        self.agent.load_state_dict(state)
        self.vec.set_attr("teacher_share", teacher_share)
        if self._obs is None:
            self._obs, self._info = self.vec.reset(seed=[self.seed * 100 + i for i in range(self.vec.num_envs)])
        n, t = self.vec.num_envs, steps_per_env
        out = {
            "obs": np.zeros((n, t, *self._obs.shape[1:]), np.float32),
            "next_obs": np.zeros((n, t, *self._obs.shape[1:]), np.float32),
            "action": np.zeros((n, t, 5), np.float32),
            "log_prob": np.zeros((n, t), np.float32),
            "reward": np.zeros((n, t), np.float32),
            "terminated": np.zeros((n, t), bool),
            "truncated": np.zeros((n, t), bool),
            "teacher_action": np.zeros((n, t, 5), np.float32),
            "label_valid": np.zeros((n, t), bool),
            "teacher_drove": np.zeros((n, t), bool),
        }
        episodes: list[dict] = []
        limit = self.agent.net.velocity_limit.numpy()
        for k in range(t):
            obs, info = self._obs, self._info
            assert info is not None
            with torch.no_grad():
                dist = self.agent.distribution(torch.as_tensor(obs))
                if deterministic:
                    sample = dist.mean
                elif noise_correlation > 0.0:
                    self._noise = correlated_noise(self._noise, noise_correlation, self._noise_rng)
                    sample = dist.mean + dist.stddev * torch.as_tensor(self._noise, dtype=torch.float32)
                else:
                    sample = dist.mean + dist.stddev * torch.randn(dist.mean.shape, generator=self._sample_gen)
                log_prob = dist.log_prob(sample)
            drives = np.asarray(info["teacher_drives"], bool)
            label = np.asarray(info["teacher_action"], np.float32)
            # Where pi^_PM drives, the step's action is its own (its log-likelihood, for PPO's ratio).
            action = np.where(drives[:, None], label, sample.numpy()).astype(np.float32)
            if drives.any():
                with torch.no_grad():
                    log_prob = dist.log_prob(torch.as_tensor(action))
            next_obs, reward, terminated, truncated, next_info = self.vec.step(np.clip(action, -limit, limit))
            out["obs"][:, k], out["action"][:, k], out["log_prob"][:, k] = obs, action, log_prob.numpy()
            out["reward"][:, k], out["terminated"][:, k] = reward, terminated
            out["teacher_action"][:, k], out["label_valid"][:, k] = label, np.asarray(info["label_valid"], bool)
            out["next_obs"][:, k], out["teacher_drove"][:, k] = next_obs, drives
            self._returns += reward
            self._steps += 1
            for j in range(n):
                terms = next_info["final_info"]["terms"] if terminated[j] else next_info["terms"]
                self._terms[j] += [terms[name][j] for name in SUB_TERMS]
                if terminated[j]:
                    final = {key: value[j] for key, value in next_info["final_info"].items() if not key.startswith("_") and key != "terms"}
                    out["next_obs"][j, k] = next_info["final_obs"][j]
                    episodes.append({
                        "return": float(self._returns[j]),
                        "steps": int(self._steps[j]),
                        "hit": bool(final["hit"]),
                        "success": bool(final["success"]),
                        "refused": bool(final.get("refused", False)),
                        "handed_over": bool(final.get("handed_over", False)),
                        "teacher_drove": bool(drives[j]),
                        "launch": str(final.get("launch", "")),
                        "terms": dict(zip(SUB_TERMS, self._terms[j].tolist())),
                    })
                    self._returns[j], self._steps[j], self._terms[j] = 0.0, 0, 0.0
                    self._noise[j] = self._noise_rng.standard_normal(5)
            self._obs, self._info = next_obs, next_info
        out["truncated"][:, -1] = ~out["terminated"][:, -1]
        return {"rollout": out, "episodes": episodes}

    def close(self) -> None:
        self.vec.close()


def remote_workers(count: int, address: str | None, args: tuple) -> list:
    """``count`` Ray actors of RolloutWorker, each on one CPU with its own pybullet worlds."""
    import ray

    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=count, include_dashboard=False, log_to_driver=False, configure_logging=False)
    actor = ray.remote(num_cpus=1)(_NicedRolloutWorker)
    config, flights, env_options, agent_options, envs, seed = args
    niceness = os.getpriority(os.PRIO_PROCESS, 0)
    return [actor.remote(niceness, config, flights, env_options, agent_options, envs, seed + i) for i in range(count)]


class _NicedRolloutWorker(RolloutWorker):
    """A Ray actor at the driver's niceness: Ray lowers its workers' priority (nice 19 here), where any other
    process on the machine (a bench, a build) would take their cores and stall the training."""

    def __init__(self, niceness: int, *args) -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, niceness)
        except OSError:  # raising the priority back needs CAP_SYS_NICE: keep Ray's
            pass
        super().__init__(*args)
