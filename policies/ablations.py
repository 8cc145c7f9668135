"""The paper's ablation study (its figure): the recipe with its components stripped, one budget each.

    python -m policies.ablations --budget-min 15 --out DIR [--train-config FILE] [--config FILE]
                                 [--workers N] [--seed N] [--steps N] [--only NAME ...]

Variants (as the paper's caption): IL (the IL phase alone), Ours (IL then RL with the critic
warm-up and lambda J_SUP), PPO only (from scratch, no J_SUP), Ours w/o critic (the critic not
trained during IL), Ours w/o PM (no J_SUP in RL), Ours w/o critic & PM. Each variant trains into
DIR/<name>/ for at most --budget-min minutes of wall time (each phase its share; --steps caps its
steps too). DIR/ablations.png plots mean return and success rate against environment steps,
DIR/ablations.json is the table (per variant: steps, final and best return and success).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hamletd.config import load_config
from hamletd.core.errors import InputError
from policies.train import train
from policies.train_config import TrainConfig, load_train_config


def variants(tc: TrainConfig) -> dict[str, TrainConfig]:
    """Each ablation's training config, derived from the full recipe's."""
    total = tc.il.steps + tc.rl.steps
    no_pm = {"lambda_start": 0.0, "lambda_end": 0.0, "lambda_schedule": "constant"}

    def change(il: dict | None = None, rl: dict | None = None) -> TrainConfig:
        return tc.model_copy(update={
            "il": tc.il.model_copy(update=il or {}),
            "rl": tc.rl.model_copy(update=rl or {}),
        })

    return {
        "IL": change(il={"steps": total}, rl={"steps": 0}),
        "Ours": tc,
        "PPO only": change(il={"steps": 0}, rl={"steps": total, **no_pm}),
        "Ours w/o critic": change(il={"train_critic": False}),
        "Ours w/o PM": change(rl=no_pm),
        "Ours w/o critic & PM": change(il={"train_critic": False}, rl=no_pm),
    }


def _folder(name: str) -> str:
    return name.lower().replace(" w/o ", "_without_").replace(" & ", "_and_").replace(" ", "_")


def plot(curves: dict[str, list[dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for name, metrics in curves.items():
        for ax, key in zip(axes, ("mean_return", "success_rate")):
            pts = [(m["env_steps"], m[key]) for m in metrics if m.get("episodes", 1) > 0]  # none ended: nothing to plot
            if pts:
                xs, ys = zip(*pts)
                ax.plot(xs, ys, "-", marker="o", ms=2, label=name)
    for ax, title in zip(axes, ("mean return", "success rate")):
        ax.set_xlabel("environment steps")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("ablations of the IL+RL recipe")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m policies.ablations", description=__doc__.split("\n\n")[0])
    parser.add_argument("--budget-min", type=float, required=True, help="wall-time budget of each variant (minutes)")
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--train-config", metavar="FILE")
    parser.add_argument("--config", metavar="FILE", help="hamletd config (the world)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int)
    parser.add_argument("--steps", type=int, help="also cap each variant's environment steps")
    parser.add_argument("--only", nargs="*", help="run these variants only")
    args = parser.parse_args(argv)
    try:
        if not args.budget_min > 0:
            raise InputError(f"--budget-min: must be > 0 (got {args.budget_min})")
        config = load_config(args.config)
        runs = variants(load_train_config(args.train_config))
        unknown = sorted(set(args.only or ()) - set(runs))
        if unknown:
            raise InputError(f"--only: unknown variant {unknown[0]!r} (variants: {', '.join(runs)})")
    except InputError as exc:
        print(f"ablations: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    curves: dict[str, list[dict]] = {}
    table: dict[str, dict] = {}
    for name, tc in runs.items():
        if args.only and name not in args.only:
            continue
        print(f"ablation {name}", file=sys.stderr, flush=True)
        folder = out / _folder(name)
        manifest = train(config, tc, folder, steps=args.steps, workers=args.workers, seed=args.seed, max_wall_s=60.0 * args.budget_min)
        metrics = [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines() if line.strip()]
        curves[name] = metrics
        ended = [m for m in metrics if m.get("episodes", 1) > 0]
        table[name] = {
            "folder": folder.name,
            "env_steps": manifest["env_steps"],
            "wall_s": manifest["wall_s"],
            "final_return": ended[-1]["mean_return"] if ended else None,
            "final_success_rate": ended[-1]["success_rate"] if ended else None,
            "best_success_rate": max((m["success_rate"] for m in ended), default=None),
            "test_evaluation": manifest["test_evaluation"],
        }
    out.mkdir(parents=True, exist_ok=True)
    plot(curves, out / "ablations.png")
    (out / "ablations.json").write_text(json.dumps(table, indent=1))
    print(f"wrote {out / 'ablations.png'} and {out / 'ablations.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
