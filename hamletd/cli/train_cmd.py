"""`hamletd train`: the paper's IL+RL recipe for the arm policy (policies/train.py), in the world
that --config describes. This module only parses and prints: torch lives in ``policies``.

Exit 0: trained, DIR holds policy.onnx, metrics.jsonl, curves.png, manifest.json; 2: bad input (a
bad training config, --resume without a checkpoint in DIR).
"""

from __future__ import annotations

import argparse

from hamletd.cli.common import add_config_argument, load_config_from_args, non_negative_int, positive_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train the learned arm policy: DAgger of pi^_PM with a critic warm-up, then PPO + lambda J_SUP")
    add_config_argument(p)
    p.add_argument("--train-config", metavar="FILE", help="training hyperparameters, TOML (default: the shipped policies/train.toml)")
    p.add_argument("--out", metavar="DIR", default="train_out", help="output folder (default: train_out)")
    p.add_argument("--steps", type=positive_int, metavar="N", help="cap on the total environment steps (both phases, in proportion)")
    p.add_argument("--workers", type=non_negative_int, default=2, metavar="N",
                   help="Ray rollout workers, one pybullet world per env each (default 2; 0: one worker in this process, no Ray)")
    p.add_argument("--ray-address", metavar="ADDR", help="join this Ray cluster instead of starting a local one")
    p.add_argument("--resume", action="store_true", help="continue the run whose checkpoint is in DIR")
    p.add_argument("--seed", type=non_negative_int, metavar="N", help="random seed (default: the training config's)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from policies.train_config import check_run, load_train_config

    config = load_config_from_args(args)
    train_config = load_train_config(args.train_config)
    check_run(train_config, config, args.out, args.resume)  # bad input refused before torch loads

    from policies.train import train

    manifest = train(config, train_config, args.out, steps=args.steps, workers=args.workers, ray_address=args.ray_address,
                     resume=args.resume, seed=args.seed)
    final = manifest["final_metrics"] or {}
    print(f"{args.out}: policy.onnx after {manifest['env_steps']} environment steps in {manifest['wall_s']:.0f} s; "
          f"last iteration ({final.get('phase')}): return {final.get('mean_return', float('nan')):.3f}, "
          f"hit {final.get('hit_rate', float('nan')):.3f}, success {final.get('success_rate', float('nan')):.3f}")
    evaluation = manifest["test_evaluation"]
    if evaluation:
        print(f"test split, {evaluation['episodes']} episodes: hit {evaluation['hit_rate']:.3f}, success {evaluation['success_rate']:.3f}, "
              f"handed to pi_PM {evaluation['handed_over_rate']:.3f}")
    return 0
