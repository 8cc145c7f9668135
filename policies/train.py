"""The paper's physics-informed IL+RL recipe (Algorithm 1), run by `hamletd train`.

Phase 1, IL (M rounds): the student pi_theta collects episodes, pi^_PM driving a share beta of
them (DAgger's mixture, beta decaying per round); every tick is labelled with pi^_PM's action at
the state reached; the aggregated labels train pi_theta by maximising J_SUP and, on the same
rollouts, V_phi by L_BL on the discounted returns (the critic warm-up).
Phase 2, RL (Q iterations): PPO (torchrl's ClipPPOLoss) with advantages = discounted return minus
V_phi, maximising J_RL = J_PPO + lambda J_SUP (lambda on its schedule), V_phi kept on L_BL.

DIR receives policy.onnx (the mean action; checked against torch within 1e-5 (relative above 1 rad/s) and loaded by the
runtime's ArmPolicyRuntime), metrics.jsonl (one object per iteration), TensorBoard scalars (tb/),
curves.png, manifest.json and checkpoint.pt (every iteration; --resume continues from it).
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torchrl.modules import IndependentNormal

from hamletd.config import HamletConfig
from hamletd.control.kinematics import ArmKinematics
from hamletd.core.errors import InputError
from policies.agent import OBS, Agent, advantage_module, baseline_loss, j_sup, lambda_at, ppo_loss, rollout_tensordict
from policies.arm_env import FlightDraw
from policies.flight_data import Flight, load as load_flights
from policies.rewards import SUB_TERMS
from policies.rollout import RolloutWorker, remote_workers
from policies.train_config import CHECKPOINT, TrainConfig, check_run

ONNX_TOLERANCE = 1e-5


@dataclass
class Budget:
    il_steps: int
    rl_steps: int
    max_wall_s: float | None = None  # ablations: each phase stops past its share of this

    @staticmethod
    def of(tc: TrainConfig, cap: int | None, max_wall_s: float | None = None) -> "Budget":
        il, rl = tc.il.steps, tc.rl.steps
        if cap is not None and cap < il + rl:
            il = int(round(cap * il / (il + rl)))
            rl = cap - il
        return Budget(il, rl, max_wall_s)


@dataclass
class _State:
    phase: str = "il"
    iteration: int = 0
    env_steps: int = 0
    phase_steps: int = 0
    wall_s: float = 0.0
    launches: set[str] = field(default_factory=set)
    buffer_obs: np.ndarray | None = None
    buffer_act: np.ndarray | None = None
    normalised: bool = False


class _Workers:
    """The rollout workers: Ray actors (``count`` >= 1) or one in-process worker (``count`` 0)."""

    def __init__(self, count: int, address: str | None, args: tuple) -> None:
        self._ray = count >= 1
        self._workers = remote_workers(count, address, args) if self._ray else [RolloutWorker(*args)]
        self.count = max(count, 1)
        self.envs = args[4]

    def collect(self, state: dict, steps_per_env: int, teacher_share: float, deterministic: bool = False,
                noise_correlation: float = 0.0) -> list[dict]:
        state = {k: v.detach().clone() for k, v in state.items()}
        if not self._ray:
            return [w.collect(state, steps_per_env, teacher_share, deterministic, noise_correlation) for w in self._workers]
        import ray

        return ray.get([w.collect.remote(state, steps_per_env, teacher_share, deterministic, noise_correlation) for w in self._workers])

    def close(self) -> None:
        if not self._ray:
            for w in self._workers:
                w.close()
            return
        import ray

        ray.get([w.close.remote() for w in self._workers])
        for w in self._workers:
            ray.kill(w)


def _code_revision() -> str | None:
    try:
        done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def _episode_metrics(episodes: list[dict]) -> dict[str, float]:
    """The iteration's figures over the student's episodes (all of them when pi^_PM drove every one)."""
    own = [e for e in episodes if not e["teacher_drove"]] or episodes
    n = len(own)
    if n == 0:
        # No episode ended in this iteration (a smoke run's short rollouts): zeros, which
        # "episodes": 0 qualifies; NaN would make metrics.jsonl invalid JSON for strict readers.
        return {"episodes": 0, "mean_return": 0.0, "hit_rate": 0.0, "success_rate": 0.0, "refused_rate": 0.0, "handed_over_rate": 0.0}
    out = {
        "episodes": n,
        "mean_return": float(np.mean([e["return"] for e in own])),
        "hit_rate": sum(e["hit"] for e in own) / n,
        "success_rate": sum(e["success"] for e in own) / n,
        "refused_rate": sum(e["refused"] for e in own) / n,
        "handed_over_rate": sum(e["handed_over"] for e in own) / n,  # [env] scope = "paper_rule": flights pi_PM took
        "mean_episode_steps": float(np.mean([e["steps"] for e in own])),
    }
    for name in SUB_TERMS:
        out[f"reward/{name}"] = float(np.mean([e["terms"][name] for e in own]))
    return out


class Trainer:
    def __init__(self, config: HamletConfig, tc: TrainConfig, out: Path, budget: Budget, *, workers: int = 2,
                 ray_address: str | None = None, seed: int | None = None, progress: bool = True,
                 log: Callable[[str], None] = lambda s: print(s, file=sys.stderr, flush=True)) -> None:
        self.config, self.tc, self.out, self.budget = config, tc, out, budget
        self.seed = tc.seed if seed is None else seed
        self.workers_n, self.ray_address, self.progress, self.log = workers, ray_address, progress, log
        self.flights_path = tc.flights_path()
        self.train_flights = load_flights(self.flights_path, "train")
        self.test_flights = load_flights(self.flights_path, "test")
        try:
            FlightDraw(self.train_flights, tc.env.shot_weights)  # the workers' draw, refused here in one line
        except ValueError as exc:
            raise InputError(f"{tc.source or 'train config'}: env.{exc} in the training split of {self.flights_path}") from None
        limits = ArmKinematics(config.resolve_path(config.arm.urdf)).limits.velocity
        net = tc.network
        self.agent_options = dict(history=config.policy.history, hidden=tuple(net.hidden), critic_hidden=tuple(net.critic_hidden),
                                  velocity_limit=limits.copy(), log_std_init=net.log_std_init)
        self.env_options = dict(reward_weights=dict(tc.reward), randomisation={k: tuple(v) for k, v in tc.env.randomisation.items()},
                                episodes_per_world=tc.env.episodes_per_world, chassis_profiles=list(tc.env.chassis_profiles),
                                scope=tc.env.scope)
        # The test split is evaluated on its own mix (uniform over its launches), comparable across runs.
        self.train_env_options = dict(self.env_options, shot_weights=dict(tc.env.shot_weights))
        torch.manual_seed(self.seed)
        self.agent = Agent(**self.agent_options)
        self.il_opt = torch.optim.Adam(self.agent.parameters(), lr=tc.il.lr)
        self.ppo = ppo_loss(self.agent, tc.rl.clip_epsilon, tc.rl.entropy_coeff, tc.rl.critic_coeff)
        self.rl_opt = torch.optim.Adam(self.agent.parameters(), lr=tc.rl.lr)
        self.gae = advantage_module(self.agent, tc.rl.gamma, tc.rl.gae_lambda)
        self.returns = advantage_module(self.agent, tc.rl.gamma, 1.0)  # L_BL's targets: the discounted returns
        self.state = _State()
        self.gen = torch.Generator().manual_seed(self.seed)

    # ------------------------------------------------------------------ checkpoints
    def _save(self) -> None:
        s = self.state
        blob = {
            "agent": self.agent.state_dict(), "il_opt": self.il_opt.state_dict(), "rl_opt": self.rl_opt.state_dict(),
            "state": {k: v for k, v in s.__dict__.items()}, "gen": self.gen.get_state(), "torch_rng": torch.get_rng_state(),
        }
        tmp = self.out / (CHECKPOINT + ".tmp")
        torch.save(blob, tmp)
        tmp.replace(self.out / CHECKPOINT)

    def resume(self) -> None:
        path = self.out / CHECKPOINT
        if not path.is_file():
            raise InputError(f"{self.out}: --resume: no {CHECKPOINT} here (not a training output folder)")
        blob = torch.load(path, weights_only=False)
        self.agent.load_state_dict(blob["agent"])
        self.il_opt.load_state_dict(blob["il_opt"])
        self.rl_opt.load_state_dict(blob["rl_opt"])
        self.state = _State(**blob["state"])
        self.gen.set_state(blob["gen"])
        torch.set_rng_state(blob["torch_rng"])

    # ------------------------------------------------------------------ the run
    def run(self, resume: bool = False) -> dict[str, Any]:
        from torch.utils.tensorboard import SummaryWriter
        from tqdm import tqdm

        self.out.mkdir(parents=True, exist_ok=True)
        if resume:
            self.resume()
        elif (self.out / "metrics.jsonl").exists():
            (self.out / "metrics.jsonl").unlink()
        total = self.budget.il_steps + self.budget.rl_steps
        bar = tqdm(total=total, initial=min(self.state.env_steps, total), unit="step", desc="train", disable=not self.progress, file=sys.stderr, dynamic_ncols=True)
        tb = SummaryWriter(str(self.out / "tb"))
        args = (self.config, self.train_flights, self.train_env_options, self.agent_options, self.tc.env.envs_per_worker, self.seed * 1000)
        pool = _Workers(self.workers_n, self.ray_address, args)
        started = time.monotonic() - self.state.wall_s
        try:
            for phase, budget, step in (("il", self.budget.il_steps, self._il_iteration), ("rl", self.budget.rl_steps, self._rl_iteration)):
                if phase == "il" and self.state.phase == "rl":
                    continue
                if phase == "rl" and self.state.phase == "il":
                    self._enter_rl()
                wall_share = None if self.budget.max_wall_s is None else self.budget.max_wall_s * budget / max(total, 1)
                phase_started = time.monotonic()
                while self.state.phase_steps < budget:
                    if wall_share is not None and time.monotonic() - phase_started > wall_share:
                        break
                    n = min(self.tc.il.steps_per_iteration if phase == "il" else self.tc.rl.steps_per_iteration, budget - self.state.phase_steps)
                    per_env = max(1, math.ceil(n / (pool.count * pool.envs)))
                    metrics = step(pool, per_env)
                    self.state.wall_s = time.monotonic() - started
                    metrics.update(phase=phase, iteration=self.state.iteration, env_steps=self.state.env_steps, wall_s=round(self.state.wall_s, 2))
                    self._record(metrics, tb)
                    self.state.iteration += 1
                    self._save()
                    bar.update(min(self.state.env_steps, total) - bar.n)
                    bar.set_postfix(phase=phase, ret=f"{metrics['mean_return']:.2f}", hit=f"{metrics['hit_rate']:.2f}", succ=f"{metrics['success_rate']:.2f}")
            evaluation = self._evaluate()
        finally:
            bar.close()
            tb.close()
            pool.close()
        return self._finish(evaluation)

    def _collect(self, pool: _Workers, per_env: int, teacher_share: float, deterministic: bool = False,
                 noise_correlation: float = 0.0) -> tuple[list[dict], list[dict]]:
        results = pool.collect(self.agent.state_dict(), per_env, teacher_share, deterministic, noise_correlation)
        rollouts = [r["rollout"] for r in results]
        episodes = [e for r in results for e in r["episodes"]]
        for r in rollouts:
            for key in ("obs", "next_obs", "reward", "teacher_action", "log_prob"):
                if not np.isfinite(r[key]).all():
                    raise RuntimeError(f"rollout {key} not finite at iteration {self.state.iteration}")
        steps = sum(r["reward"].size for r in rollouts)
        self.state.env_steps += steps
        self.state.phase_steps += steps
        self.state.launches.update(e["launch"] for e in episodes)
        if not self.state.normalised:
            self.agent.set_normalisation(np.concatenate([r["obs"].reshape(-1, *r["obs"].shape[2:]) for r in rollouts]))
            self.state.normalised = True
        return rollouts, episodes

    def _targets(self, rollouts: list[dict], module) -> Any:
        td = torch.cat([rollout_tensordict(r) for r in rollouts], dim=0)
        with torch.no_grad():
            module(td)
        return td.reshape(-1)

    def _minibatches(self, n: int, size: int, epochs: int):
        for _ in range(epochs):
            order = torch.randperm(n, generator=self.gen)
            for start in range(0, n, size):
                yield order[start : start + size]

    def _il_iteration(self, pool: _Workers, per_env: int) -> dict[str, Any]:
        il = self.tc.il
        beta = il.beta_start * il.beta_decay ** self.state.iteration
        # DAgger wants the states the deployed student reaches: its mean action, not the learned spread's
        # samples (that spread grows to the imitation error and would mostly add jerk).
        rollouts, episodes = self._collect(pool, per_env, beta, deterministic=il.student_mean_action)
        obs = np.concatenate([r["obs"][r["label_valid"]] for r in rollouts])
        act = np.concatenate([r["teacher_action"][r["label_valid"]] for r in rollouts])
        s = self.state
        s.buffer_obs = obs if s.buffer_obs is None else np.concatenate((s.buffer_obs, obs))[-il.buffer_max :]
        s.buffer_act = act if s.buffer_act is None else np.concatenate((s.buffer_act, act))[-il.buffer_max :]
        flat = self._targets(rollouts, self.returns)
        buf_obs, buf_act = torch.as_tensor(s.buffer_obs), torch.as_tensor(s.buffer_act)
        ones = torch.ones(len(buf_act), dtype=torch.bool)
        sup_total = bl_total = 0.0
        batches = 0
        # Both losses over the same number of minibatches: J_SUP on DAgger's aggregate, L_BL on this round's rollouts.
        n_bl = flat.shape[0]
        for idx in self._minibatches(len(buf_act), il.minibatch, il.epochs):
            dist = self.agent.distribution(buf_obs[idx])
            sup = j_sup(dist, buf_act[idx], ones[idx])
            loss = -sup
            if il.train_critic:
                bl_idx = torch.randint(n_bl, (min(il.minibatch, n_bl),), generator=self.gen)
                mb = flat[bl_idx]
                bl = baseline_loss(self.agent.value_net(mb[OBS]), mb["value_target"])
                loss = loss + self.tc.rl.critic_coeff * bl
                bl_total += bl.item()
            if not torch.isfinite(loss):
                raise RuntimeError(f"IL loss not finite at iteration {self.state.iteration} (J_SUP {sup.item()})")
            self.il_opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.agent.parameters(), self.tc.rl.max_grad_norm)
            self.il_opt.step()
            sup_total += sup.item()
            batches += 1
        metrics = _episode_metrics(episodes)
        metrics.update(teacher_share=beta, j_sup=sup_total / max(batches, 1), l_bl=bl_total / max(batches, 1) if il.train_critic else None,
                       dagger_samples=len(buf_act), log_std=self.agent.head.log_std.mean().item())
        return metrics

    def _enter_rl(self) -> None:
        self.state.phase = "rl"
        self.state.phase_steps = 0
        if not self.tc.il.train_critic:
            self.agent.reset_critic(self.seed + 1)  # without the warm-up the critic starts from scratch
        if self.tc.rl.log_std_start is not None:
            # The spread J_SUP learned matches the imitation error (a quarter of the speed limit); as
            # PPO's exploration that much white noise per tick buries the sparse rewards in jerk.
            with torch.no_grad():
                self.agent.head.log_std.fill_(self.tc.rl.log_std_start)

    def _rl_iteration(self, pool: _Workers, per_env: int) -> dict[str, Any]:
        rl = self.tc.rl
        progress = self.state.phase_steps / max(self.budget.rl_steps, 1)
        lam = lambda_at(progress, rl.lambda_start, rl.lambda_end, rl.lambda_schedule)
        rollouts, episodes = self._collect(pool, per_env, 0.0, noise_correlation=rl.noise_correlation)
        # An episode pi^_PM drove (begun in the last IL round) is no sample of pi_theta: PPO's ratio
        # of its actions would explode; the advantages still come from whole trajectories.
        flat = self._targets(rollouts, self.gae)
        flat = flat[~flat["teacher_drove"]]
        sums: dict[str, float] = {"loss_objective": 0.0, "loss_critic": 0.0, "j_sup": 0.0, "clip_fraction": 0.0, "kl_approx": 0.0}
        batches = 0
        stopped_early = False
        for idx in self._minibatches(flat.shape[0], rl.minibatch, rl.epochs):
            mb = flat[idx]
            losses = self.ppo(mb)
            if rl.target_kl is not None and losses["kl_approx"].item() > 1.5 * rl.target_kl:
                stopped_early = True
                break
            # In RL, J_SUP pulls the mean toward pi^_PM; unless rl.sup_spread, the spread stays PPO's
            # (J_SUP's gradient on it drives it back to the imitation error, i.e. to jerky exploration).
            loc, scale = self.agent.head(mb[OBS])
            sup = j_sup(IndependentNormal(loc, scale if rl.sup_spread else scale.detach()), mb["teacher_action"], mb["label_valid"])
            loss = losses["loss_objective"] + losses["loss_critic"] - lam * sup
            if "loss_entropy" in losses.keys():
                loss = loss + losses["loss_entropy"]
            self.rl_opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.agent.parameters(), rl.max_grad_norm)
            self.rl_opt.step()
            for key in ("loss_objective", "loss_critic", "clip_fraction", "kl_approx"):
                sums[key] += losses[key].item()
            sums["j_sup"] += sup.item()
            batches += 1
        metrics = _episode_metrics(episodes)
        metrics.update({k: v / max(batches, 1) for k, v in sums.items()})
        metrics.update(teacher_share=0.0, **{"lambda": lam}, log_std=self.agent.head.log_std.mean().item(),
                       ppo_minibatches=batches, kl_stopped=stopped_early)
        return metrics

    def _record(self, metrics: dict[str, Any], tb) -> None:
        with open(self.out / "metrics.jsonl", "a") as f:
            f.write(json.dumps(metrics) + "\n")
        for key, value in metrics.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None and math.isfinite(value):
                tb.add_scalar(key, value, metrics["env_steps"])
        self.log(f"{metrics['phase']} {metrics['iteration']}: {metrics['env_steps']} steps, {metrics['episodes']} episodes, "
                 f"return {metrics['mean_return']:.3f}, hit {metrics['hit_rate']:.3f}, success {metrics['success_rate']:.3f}")

    # ------------------------------------------------------------------ the end
    def _evaluate(self) -> dict[str, Any] | None:
        n = self.tc.eval.episodes
        if n == 0:
            return None
        args = (self.config, self.test_flights, self.env_options, self.agent_options, 1, self.seed * 1000 + 999)
        worker = RolloutWorker(*args)
        episodes: list[dict] = []
        try:
            while len(episodes) < n:
                episodes += worker.collect(self.agent.state_dict(), 400, 0.0, deterministic=True)["episodes"]
        finally:
            worker.close()
        metrics = _episode_metrics(episodes[:n])
        return {k: metrics[k] for k in ("episodes", "mean_return", "hit_rate", "success_rate", "refused_rate", "handed_over_rate")}

    def export(self) -> Path:
        """policy.onnx: the actor's mean, checked against torch and loaded by the daemon's runtime."""
        import onnxruntime as ort

        from hamletd.control.policy_runtime import ArmPolicyRuntime

        net = self.agent.net.eval()
        path = net.export_onnx(self.out / "policy.onnx")
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        obs = self._sample_observations(64)
        with torch.no_grad():
            expected = net(torch.as_tensor(obs)).numpy()
        got = np.stack([session.run(["qd"], {"obs": o})[0] for o in obs])
        # Within 1e-5 absolute below 1 rad/s and relative above: the outputs reach the wrist's
        # 40 rad/s, where float32 sums in another order already differ by a few 1e-5.
        err = float(np.max(np.abs(got - expected) / np.maximum(1.0, np.abs(expected))))
        if not err <= ONNX_TOLERANCE:
            raise RuntimeError(f"{path}: onnxruntime differs from torch by {err:.2e} (> {ONNX_TOLERANCE:g}, relative above 1 rad/s)")
        ArmPolicyRuntime(path, self.config.policy.history, warmup_runs=1)
        self.onnx_error = err
        return path

    def _sample_observations(self, n: int) -> np.ndarray:
        rng = np.random.default_rng(self.seed)
        net = self.agent.net
        mean, std = net.obs_mean.numpy(), net.obs_std.numpy()
        return (mean + std * rng.standard_normal((n, net.history, mean.size))).astype(np.float32)

    def _finish(self, evaluation: dict[str, Any] | None) -> dict[str, Any]:
        path = self.export()
        metrics = [json.loads(line) for line in (self.out / "metrics.jsonl").read_text().splitlines() if line.strip()]
        plot_curves(metrics, self.out / "curves.png")
        data = self.flights_path.read_bytes()
        manifest = {
            "recipe": "IL (DAgger of pi^_PM, J_SUP, critic warm-up by L_BL) then RL (PPO + lambda J_SUP)",
            "train_config": self.tc.model_dump(mode="json"),
            "train_config_file": self.tc.source,
            "hamletd_config": {"source": self.config.source, "preset": self.config.sim.preset, "effective": self.config.model_dump(mode="json")},
            "seed": self.seed,
            "budget": {"il_steps": self.budget.il_steps, "rl_steps": self.budget.rl_steps, "max_wall_s": self.budget.max_wall_s},
            "data": {"flights": str(self.flights_path), "sha256": hashlib.sha256(data).hexdigest(),
                     "train_flights": len(self.train_flights), "test_flights": len(self.test_flights)},
            "code_revision": _code_revision(),
            "env_steps": self.state.env_steps,
            "wall_s": self.state.wall_s,
            "final_metrics": metrics[-1] if metrics else None,
            "test_evaluation": evaluation,
            "onnx": {"path": path.name, "max_error_vs_torch": self.onnx_error, "error_measure": "absolute below 1 rad/s, relative above"},
            "launches": sorted(self.state.launches),
        }
        (self.out / "manifest.json").write_text(json.dumps(manifest, indent=1, default=str))
        return manifest


def plot_curves(metrics: list[dict], path: Path, title: str = "hamletd train") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, key in zip(axes, ("mean_return", "hit_rate", "success_rate")):
        for phase, colour in (("il", "tab:blue"), ("rl", "tab:orange")):
            # An iteration in which no episode ended has nothing to plot (its figures are zeros).
            pts = [(m["env_steps"], m[key]) for m in metrics if m["phase"] == phase and m.get("episodes", 1) > 0]
            if pts:
                xs, ys = zip(*pts)
                ax.plot(xs, ys, "o-", ms=3, color=colour, label=phase.upper())
        ax.set_xlabel("environment steps")
        ax.set_title(key.replace("_", " "))
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def train(config: HamletConfig, tc: TrainConfig, out: str | Path, *, steps: int | None = None, workers: int = 2,
          ray_address: str | None = None, resume: bool = False, seed: int | None = None, progress: bool = True,
          max_wall_s: float | None = None) -> dict[str, Any]:
    """The whole recipe into ``out``; the manifest."""
    out = Path(out)
    check_run(tc, config, out, resume)
    trainer = Trainer(config, tc, out, Budget.of(tc, steps, max_wall_s), workers=workers, ray_address=ray_address, seed=seed, progress=progress)
    return trainer.run(resume=resume)
