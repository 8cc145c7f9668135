"""The training config (TOML): the recipe's hyperparameters, budgets and reward weights.

Every section and key is checked (unknown keys refused); a defect is one ``InputError`` line naming
the file and the field. ``policies/train.toml`` is the shipped one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from hamletd.config.sim_presets import KNOBS
from hamletd.core.errors import InputError
from hamletd.core.input_files import read_toml, require_file
from policies.flight_data import SHOTS
from policies.rewards import PENALTIES, SCALES, SUB_TERMS

DEFAULT_PATH = Path(__file__).with_name("train.toml")
CHECKPOINT = "checkpoint.pt"


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DataSection(_Section):
    flights: str = Field("data/flights.jsonl", description="flight dataset (JSON lines), relative to this file")


class EnvSection(_Section):
    envs_per_worker: int = Field(2, ge=1, le=64)
    episodes_per_world: int = Field(20, ge=1, description="a new randomised world after this many episodes")
    randomisation: dict[str, tuple[float, float]] = Field(default_factory=dict, description="[sim] knob -> (low, high) factor on the preset's value")
    chassis_profiles: list[str] = Field(default_factory=list, description="[chassis] profiles drawn per world (empty: the config's)")
    shot_weights: dict[str, float] = Field(default_factory=dict, description="shot type -> weight of its episodes (empty: every flight equally likely)")
    scope: Literal["every_hit", "paper_rule"] = Field(
        "every_hit",
        description="the daemon's [policy] scope in the episodes: every_hit, the policy swings at every hit (runs up to "
        "2026-12-17-l); paper_rule, an episode ends without an outcome where the daemon hands the flight to pi_PM",
    )

    @model_validator(mode="after")
    def _knobs(self) -> "EnvSection":
        for name, (lo, hi) in self.randomisation.items():
            if name not in KNOBS:
                raise ValueError(f"randomisation.{name}: not a [sim] knob (knobs: {', '.join(sorted(KNOBS))})")
            if not 0.0 <= lo <= hi:
                raise ValueError(f"randomisation.{name}: expected 0 <= low <= high (got [{lo}, {hi}])")
        for shot, weight in self.shot_weights.items():
            if shot not in SHOTS:
                raise ValueError(f"shot_weights.{shot}: not a shot type (types: {', '.join(SHOTS)})")
            if not (math.isfinite(weight) and weight >= 0.0):
                raise ValueError(f"shot_weights.{shot}: expected a finite weight >= 0 (got {weight})")
        if self.shot_weights and sum(self.shot_weights.values()) <= 0.0:
            raise ValueError("shot_weights: at least one weight must be > 0")
        return self


class NetworkSection(_Section):
    hidden: tuple[int, int, int] = (128, 128, 64)  # with the output layer: the paper's four layers
    critic_hidden: tuple[int, ...] = (128, 128)
    log_std_init: float = Field(-3.0, ge=-7.0, le=1.0, description="initial log spread, in units of each joint's velocity limit")


class ILSection(_Section):
    steps: int = Field(300_000, ge=0, description="environment steps of the IL phase (0: none)")
    steps_per_iteration: int = Field(20_000, ge=16)
    beta_start: float = Field(1.0, ge=0.0, le=1.0, description="share of episodes pi^_PM drives in the first round")
    beta_decay: float = Field(0.5, ge=0.0, le=1.0, description="that share's factor per round (DAgger)")
    epochs: int = Field(8, ge=1)
    minibatch: int = Field(512, ge=8)
    lr: float = Field(1e-3, gt=0.0)
    train_critic: bool = Field(True, description="warm V_phi up by L_BL during IL (the paper); off: the critic ablations")
    buffer_max: int = Field(300_000, ge=1000, description="DAgger's aggregated samples kept (the oldest dropped)")
    student_mean_action: bool = Field(True, description="the student's DAgger episodes run its mean action, as deployed "
                                      "(off: sampled, so the learned spread's noise shapes the states visited)")


class RLSection(_Section):
    steps: int = Field(1_000_000, ge=0)
    steps_per_iteration: int = Field(16_000, ge=16)
    epochs: int = Field(4, ge=1)
    minibatch: int = Field(1024, ge=8)
    lr: float = Field(3e-4, gt=0.0)
    gamma: float = Field(0.995, gt=0.0, le=1.0)
    gae_lambda: float = Field(1.0, ge=0.0, le=1.0, description="1: the paper's return minus V_phi; lower: GAE")
    clip_epsilon: float = Field(0.2, gt=0.0, lt=1.0)
    entropy_coeff: float = Field(0.0, ge=0.0)
    critic_coeff: float = Field(0.5, ge=0.0)
    max_grad_norm: float = Field(1.0, gt=0.0)
    lambda_start: float = Field(1.0, ge=0.0, description="weight of J_SUP at the start of RL")
    lambda_end: float = Field(0.1, ge=0.0)
    lambda_schedule: Literal["constant", "linear", "exponential"] = "exponential"
    log_std_start: float | None = Field(None, ge=-7.0, le=1.0, description="exploration spread at the start of RL, in units "
                                        "of each joint's velocity limit (none: the spread J_SUP learned)")
    target_kl: float | None = Field(None, gt=0.0, description="an iteration's epochs stop once a minibatch's approximate KL "
                                    "exceeds 1.5 x this (stable-baselines3's rule; none: all epochs)")
    noise_correlation: float = Field(0.0, ge=0.0, lt=1.0, description="lag-one correlation of the exploration noise per "
                                     "control tick (AR(1), policies/rollout.py correlated_noise; 0: white, as the shipped run)")
    sup_spread: bool = Field(False, description="J_SUP's gradient reaches the spread too, not only the mean (on: it pulls "
                             "the exploration spread toward the imitation error, as in the shipped run 2026-12-17)")

    @model_validator(mode="after")
    def _schedule(self) -> "RLSection":
        if self.lambda_schedule == "exponential" and self.lambda_start != self.lambda_end and min(self.lambda_start, self.lambda_end) <= 0.0:
            raise ValueError("lambda_schedule exponential needs lambda_start and lambda_end > 0 (or use linear)")
        return self


class EvalSection(_Section):
    episodes: int = Field(100, ge=0, description="test-split episodes of the final policy (its mean action)")


def _reward_defaults() -> dict[str, float]:
    weights = {name: 1.0 for name in SUB_TERMS}
    weights.update(hit=1.0, success=2.0, angle=0.5, velocity=0.5, acceleration=0.005, jerk=0.001,
                   base_back=0.05, self_collision=0.2, collision=1.0, racket_low=0.1, refused=2.0,
                   ball_distance=1.0, net_crossing=0.5, net_height=0.5, landing=1.0)
    weights.update(ball_distance_scale_m=0.3, net_height_target_m=0.6, net_height_scale_m=0.5, landing_scale_m=1.5)
    return weights


class TrainConfig(_Section):
    seed: int = Field(0, ge=0)
    data: DataSection = DataSection()
    env: EnvSection = EnvSection()
    network: NetworkSection = NetworkSection()
    il: ILSection = ILSection()
    rl: RLSection = RLSection()
    eval: EvalSection = EvalSection()
    reward: dict[str, float] = Field(default_factory=_reward_defaults)
    source: str = Field("", exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _complete_rewards(cls, data):
        if isinstance(data, dict) and isinstance(data.get("reward"), dict):
            data = {**data, "reward": {**_reward_defaults(), **data["reward"]}}
        return data

    @model_validator(mode="after")
    def _rewards(self) -> "TrainConfig":
        for name, value in self.reward.items():
            if name not in SUB_TERMS and name not in SCALES:
                raise ValueError(f"reward.{name}: unknown term (terms: {', '.join(SUB_TERMS + SCALES)})")
            if value < 0.0 or (name in SCALES and name != "net_height_target_m" and value <= 0.0):
                raise ValueError(f"reward.{name}: must be {'> 0' if name in SCALES else '>= 0'} (got {value})"
                                 + (" (a penalty's weight is its size)" if name in PENALTIES else ""))
        if self.il.steps + self.rl.steps == 0:
            raise ValueError("il.steps and rl.steps: at least one phase needs steps")
        return self

    def flights_path(self) -> Path:
        p = Path(self.data.flights)
        return p if p.is_absolute() or not self.source else Path(self.source).parent / p


def load_train_config(path: str | Path | None = None) -> TrainConfig:
    path = Path(path) if path is not None else DEFAULT_PATH
    data = read_toml(path, "training config")
    try:
        return TrainConfig.model_validate({**data, "source": str(path)})
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("function-after",)) or "config"
        msg = first.get("msg", "").removeprefix("Value error, ")
        raise InputError(f"{path}: {where}: {msg}") from None


def check_run(tc: TrainConfig, config, out: str | Path, resume: bool) -> None:
    """What would fail later, refused now in one line (before torch and the workers start)."""
    for profile in tc.env.chassis_profiles:
        config.with_overrides(chassis={"profile": profile})
    require_file(tc.flights_path(), "flight dataset")
    if resume and not (Path(out) / CHECKPOINT).is_file():
        raise InputError(f"{out}: --resume: no {CHECKPOINT} here (not a training output folder)")
