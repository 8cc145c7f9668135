"""Why a serve went the way it did: `python -m hamletd.wiring.serve_trace NAME [--scenarios FILE]
[--trials N] [--strategy model|teacher|learned] [--preset ideal|hall] [--config PATH] [--out FILE.csv]`.

Serves the scenario NAME of the file (default: the shipped all_shots.json) ``--trials`` times, as
``bench serve`` does (each trial from home, the same draws per scenario and trial), and writes one
CSV row per control tick while a shuttle is in the air: the simulator's truth (shuttle, chassis,
racket face), what the daemon believed and planned (its F^_o hit point, the chassis plan, the hit
target and its rule, the arm's swing goal and how far its IK left the face from it), the
chassis plant's measured acceleration and the arm command with who made it (``learned`` runs the
config's ONNX policy with pi_PM as its fallback, as the daemon deploys it). The outcomes are printed. A trial traced alone starts with
a fresh robot (the chassis controller's plant estimate included), so a serve that fails only
inside a longer run is traced by tracing that run's scenarios (NAME ``all``).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

from hamletd.config import HamletConfig, load_config
from hamletd.control.stage import ControlStage
from hamletd.core.clock import NS_PER_S
from hamletd.core.errors import InputError
from hamletd.wiring.serve_bench import run_serves, upper_bound_teacher
from sim_backend.scenarios import load_scenarios
from sim_backend.world import SimWorld

DEFAULT_SCENARIOS = "sim_backend/scenarios/all_shots.json"
COLUMNS = (
    "t_s", "shuttle_x", "shuttle_y", "shuttle_z", "chassis_x", "chassis_y", "chassis_vx", "chassis_vy",
    "face_x", "face_y", "face_z", "racket_distance_m",
    "predicted_hit_t_s", "predicted_hit_x", "predicted_hit_y", "predicted_hit_z", "aero_length_m",
    "p_hat_tar_x", "p_hat_tar_y", "p_base_x", "p_base_y", "t_avail_s", "frozen",
    "hit_x", "hit_y", "hit_z", "hit_in_band", "hit_side_rad",
    "goal_t_h_s", "goal_ik_error_m", "plant_accel_mps2",
    "arm_source", "qd_0", "qd_1", "qd_2", "qd_3", "qd_4",
)


def _row(t_ns: int, world: SimWorld, control: ControlStage) -> list | None:
    truth = world.truth.shuttle_truth()
    if truth is None:
        return None
    robot = world.physics.robot
    chassis = robot.true_chassis_state()
    face = robot.face_pose().centre
    shuttle = [float(v) for v in truth.state[:3]]
    board, nan = control.board, math.nan
    prediction = board.prediction
    hit_p = prediction.hit if prediction is not None else None
    plan, state, goal = board.plan, control.planner.state, control.model.goal
    command = board.arm_command
    return [
        t_ns / NS_PER_S, *shuttle, chassis.x, chassis.y, chassis.vx, chassis.vy, *face, math.dist(shuttle, face),
        *((hit_p.t_ns / NS_PER_S, *map(float, hit_p.p)) if hit_p is not None else (nan,) * 4),
        prediction.aero_length_m if prediction is not None else nan,
        *((*map(float, plan.p_hat_tar), *map(float, plan.p_base), plan.t_avail, int(plan.frozen)) if plan is not None else (nan,) * 6),
        *((*map(float, state.hit.p), int(state.hit.in_band), state.hit.side) if state is not None else (nan,) * 5),
        *((goal.t_h_ns / NS_PER_S, goal.position_error_m) if goal is not None else (nan, nan)),
        board.chassis_plant_accel_mps2 if board.chassis_plant_accel_mps2 is not None else nan,
        *((command.source, *map(float, command.qd)) if command is not None else ("", *(nan,) * 5)),
    ]


def trace(config: HamletConfig, scenarios: list, trials: int, strategy: str, out: Path) -> list:
    """Serve as bench serve does (on the simulator; pi_PM's arm unless ``learned``) and trace; the outcomes."""
    arm = "learned" if strategy == "learned" else "model"
    config = config.with_overrides(drivers={"backend": "sim"}, arm={"strategy": arm})
    teacher_factory = None
    if strategy == "teacher":
        config, teacher_factory = upper_bound_teacher(config)
    with open(out, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)

        def observe(t_ns: int, world: SimWorld, control: ControlStage) -> None:
            row = _row(t_ns, world, control)
            if row is not None:
                writer.writerow([f"{v:.4f}" if isinstance(v, float) else v for v in row])

        run = run_serves(config, scenarios, trials, park=False, progress=lambda done, total, outcomes: None,
                         teacher_factory=teacher_factory, observe=observe)
    return run.outcomes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hamletd.wiring.serve_trace", description=__doc__.split("\n\n")[0])
    parser.add_argument("name", help="the scenario's name in the file, or all")
    parser.add_argument("--scenarios", default=DEFAULT_SCENARIOS, metavar="FILE")
    parser.add_argument("--trials", type=int, default=1, metavar="N")
    parser.add_argument("--strategy", choices=("model", "teacher", "learned"), default="model")
    parser.add_argument("--preset", choices=("ideal", "hall"))
    parser.add_argument("--config", metavar="PATH")
    parser.add_argument("--out", default="serve_trace.csv", metavar="FILE.csv")
    args = parser.parse_args(argv)
    try:
        config = load_config(args.config)
        if args.preset is not None:
            config = config.with_overrides(sim={"preset": args.preset})
        scenarios = load_scenarios(config.resolve_path(args.scenarios))
        chosen = scenarios if args.name == "all" else [s for s in scenarios if s.name == args.name]
        if not chosen:
            raise InputError(f"{args.scenarios}: no scenario named {args.name!r}")
        if args.trials < 1:
            raise InputError("--trials: must be >= 1")
        outcomes = trace(config, chosen, args.trials, args.strategy, Path(args.out))
    except InputError as exc:
        print(f"serve_trace: {exc}", file=sys.stderr)
        return 2
    for o in outcomes:
        closest = "-" if o.closest_approach_m is None else f"{o.closest_approach_m:.3f} m"
        print(f"{o.scenario} trial {o.trial}: hit {o.hit}, success {o.success}, reachable {o.reachable}, closest approach {closest}")
    print(f"trace: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
