"""The paper's serving-machine protocol on the simulator (`hamletd bench serve`, training rounds).

Every scenario is served ``trials`` times, each trial an independent serve from home in the ready
pose, against the whole daemon (perception on the simulated cameras, the chassis planner, the arm
strategy) in lockstep with the simulator. Also the rates (overall, among reachable serves, per
shot type), the policy's inference time alone and the PNG of landing points that the bench prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from hamletd.config import HamletConfig
from hamletd.control.policy_runtime import ArmPolicyRuntime
from hamletd.control.stage import ControlStage
from hamletd.control.teacher import PrivilegedTeacher
from hamletd.core.court import (
    DOUBLES_LONG_SERVICE_INSET,
    HALF_LENGTH,
    HALF_WIDTH_DOUBLES,
    HALF_WIDTH_SINGLES,
    SHORT_SERVICE_LINE,
)
from hamletd.core.truth import TruthSource
from hamletd.wiring.sim_harness import run_on_simulator
from sim_backend.scenarios import SHOT_TYPES, plan_serves
from sim_backend.world import SimWorld

# A serve is resolved well within this (flight, stroke and return); a bound on a stuck run.
MAX_SIM_S_PER_SERVE = 20.0


@dataclass(frozen=True)
class ServeRun:
    outcomes: list  # sim_backend.outcomes.ServeOutcome, in the order they were resolved
    sim_seconds: float
    wall_seconds: float
    fallbacks: int  # learned swings handed to pi_PM
    off_rule_handovers: int  # of which because the hit left the paper's rule ([policy] scope)
    moving_base_handovers: int  # of those, an H_b hit with the chassis still running ([policy] max_base_speed_mps)
    swings: int  # swings started (flights the arm was planned into)
    policy_latencies_ns: list[int]

    @property
    def fallback_rate(self) -> float:
        return self.fallbacks / self.swings if self.swings else 0.0


@dataclass(frozen=True)
class ShotRates:
    """Counts of a group of outcomes, and SPEC's rates (the *_reachable ones over reachable outcomes)."""

    attempts: int
    reachable: int
    hits: int
    successes: int
    hits_reachable: int
    successes_reachable: int

    @classmethod
    def of(cls, outcomes: list) -> "ShotRates":
        reach = [o for o in outcomes if o.reachable]
        return cls(
            len(outcomes), len(reach), sum(o.hit for o in outcomes), sum(o.success for o in outcomes),
            sum(o.hit for o in reach), sum(o.success for o in reach),
        )

    @staticmethod
    def _share(part: int, whole: int) -> float:
        return part / whole if whole else 0.0

    @property
    def reachable_rate(self) -> float:
        return self._share(self.reachable, self.attempts)

    @property
    def hit_rate(self) -> float:
        return self._share(self.hits, self.attempts)

    @property
    def success_rate(self) -> float:
        return self._share(self.successes, self.attempts)

    @property
    def hit_rate_reachable(self) -> float:
        return self._share(self.hits_reachable, self.reachable)

    @property
    def success_rate_reachable(self) -> float:
        return self._share(self.successes_reachable, self.reachable)


def rates_by_shot(outcomes: list) -> dict[str, ShotRates]:
    """ShotRates per shot type present, in SPEC's order of shot types."""
    return {shot: ShotRates.of(group) for shot in SHOT_TYPES if (group := [o for o in outcomes if o.shot_type == shot])}


def upper_bound_teacher(config: HamletConfig) -> tuple[HamletConfig, Callable[[TruthSource], PrivilegedTeacher]]:
    """pi^_PM as `--strategy teacher` runs it: the chassis too on the true flight and pose, and
    planned on the chassis plant's true acceleration limit (the robot's planner assumes the
    profile's, which the hall plant falls short of): the config to run it with and its factory."""
    profile = config.chassis.active
    plant_accel = profile.plant_max_accel_mps2 * config.sim.chassis_plant_accel_factor
    profiles = dict(config.chassis.profiles)
    profiles[config.chassis.profile] = profile.model_copy(update={"planner_max_accel_mps2": min(plant_accel, profile.planner_max_accel_mps2)})
    privileged = config.with_overrides(chassis={"profiles": profiles})
    return privileged, lambda truth: PrivilegedTeacher(truth, privileged.planner.H_b, plans_chassis=True)


def run_serves(
    config: HamletConfig,
    scenarios: list,
    trials: int,
    park: bool,
    progress: Callable[[int, int, list], None],
    teacher_factory: Callable[[TruthSource], PrivilegedTeacher] | None = None,
    observe: Callable[[int, SimWorld, ControlStage], None] | None = None,
) -> ServeRun:
    """Serve every scenario ``trials`` times against the daemon, each serve an independent trial
    (``observe``: ``run_on_simulator``'s, a trace of the run)."""
    requests = plan_serves(scenarios, trials)

    def prepare(world) -> None:
        if park:
            world.physics.park_robot_off_court()
        world.referee.queue_serves(requests, home_before_each=True)

    def on_tick(world) -> bool:
        outcomes = world.referee.outcomes
        progress(len(outcomes), len(requests), outcomes)
        return world.referee.all_serves_done

    run = run_on_simulator(config, prepare, on_tick, MAX_SIM_S_PER_SERVE * len(requests), teacher_factory, observe)
    control = run.control
    latencies = list(control.policy.latencies_ns) if control.policy is not None else []
    return ServeRun(run.world.referee.outcomes, run.world.sim_seconds, run.wall_seconds, control.fallbacks,
                    control.off_rule_handovers, control.moving_base_handovers, control.swings, latencies)


def percentiles_us(latencies_ns: list[int]) -> tuple[float, float]:
    """p50 and p99 in microseconds (NaN without samples)."""
    if not len(latencies_ns):
        return float("nan"), float("nan")
    us = np.asarray(latencies_ns, dtype=float) / 1e3
    return float(np.percentile(us, 50)), float(np.percentile(us, 99))


def inference_alone(config: HamletConfig, runs: int = 5000) -> list[int]:
    """The policy's inference time on its own (warm caches, nothing else running in between)."""
    pc = config.policy
    runtime = ArmPolicyRuntime(config.resolve_path(pc.model), pc.history, pc.intra_op_threads, pc.warmup_runs)
    obs = np.zeros((pc.history, 8), dtype=np.float32)
    obs[:, :5] = config.arm.ready_pose
    for _ in range(runs):
        runtime.infer(obs)
    return list(runtime.latencies_ns)


def plot_landings(outcomes: list, strategy: str, path: Path) -> None:
    """The court with every return's landing point (green in, red out) and every miss's serve
    landing, the unreachable serves' marked apart."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 5))
    L, W, S = HALF_LENGTH, HALF_WIDTH_DOUBLES, HALF_WIDTH_SINGLES
    line = {"color": "0.35", "lw": 1.0}
    ax.plot([-L, L, L, -L, -L], [-W, -W, W, W, -W], **line)
    for y in (-S, S):
        ax.plot([-L, L], [y, y], **line)
    for x in (-SHORT_SERVICE_LINE, SHORT_SERVICE_LINE, -(L - DOUBLES_LONG_SERVICE_INSET), L - DOUBLES_LONG_SERVICE_INSET):
        ax.plot([x, x], [-W, W], **line)
    ax.plot([-L, -SHORT_SERVICE_LINE], [0, 0], **line)
    ax.plot([SHORT_SERVICE_LINE, L], [0, 0], **line)
    ax.plot([0, 0], [-W, W], color="k", lw=2.5)
    ax.fill_between([0, L], -S, S, color="tab:green", alpha=0.07, label="designated area")
    groups = {
        "success": ([o for o in outcomes if o.success], "o", "tab:green"),
        "hit, not in": ([o for o in outcomes if o.hit and not o.success], "o", "tab:red"),
        "miss, reachable (serve landing)": ([o for o in outcomes if not o.hit and o.reachable], "x", "0.4"),
        "unreachable (serve landing)": ([o for o in outcomes if not o.hit and not o.reachable], "s", "tab:orange"),
    }
    for label, (group, marker, color) in groups.items():
        pts = [o.landing for o in group if o.landing is not None]
        if pts:
            xs, ys = zip(*pts)
            ax.scatter(xs, ys, marker=marker, s=22, color=color, alpha=0.8, label=f"{label} ({len(group)})")
    r = ShotRates.of(outcomes)
    ax.set_title(
        f"bench serve, strategy {strategy}: {r.attempts} serves ({r.reachable} reachable), hit rate {r.hit_rate:.3f}, "
        f"success rate {r.success_rate:.3f}, among reachable {r.success_rate_reachable:.3f}",
        fontsize=9,
    )
    ax.set_xlabel("x (m): robot's half < 0 < opponent's half")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.set_xlim(-L - 0.8, L + 0.8)
    ax.set_ylim(-W - 0.6, W + 0.6)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
