"""`hamletd bench rally`: rallies against a simulated opponent (the paper's human-robot sets).

The rallies themselves are ``hamletd.wiring.rally_bench``'s, the opponent ``sim_backend.opponent``'s.
Reported per set and overall (SPEC): the return success rate (successful returns of the opponent's
shots that would land in the robot's singles court over those shots), the longest and the mean rally
(successful returns in a rally) and the rate per shot type. Table, JSON (--json) and a PNG of the
rallies and the shot types (beside the JSON, or --plot).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hamletd.cli.common import add_config_argument, non_negative_int, output_file, plot_path, positive_int

DEFAULT_MIX_TEXT = "clear=0.3,drop=0.2,lift=0.15,drive=0.15,net=0.1,smash=0.1"  # SPEC


def _mix(text: str):
    from sim_backend.opponent import OpponentMix

    try:
        return OpponentMix.parse(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "rally",
        help="return success rate and rally lengths against a simulated opponent",
        description="Sets of rallies against a simulated human opponent that plays a mix of shot types toward open "
        "court; a rally runs until an error. Reports the return success rate, the longest and mean rally, per set, "
        "per shot type and overall.",
    )
    p.add_argument("--sets", type=positive_int, default=3, metavar="N", help="sets (default 3, as the paper)")
    p.add_argument("--rounds", type=positive_int, default=100, metavar="N", help="rallies per set (default 100, as the paper)")
    p.add_argument("--seed", type=non_negative_int, metavar="N", help="seed of the simulator and the opponent (default: [sim] seed)")
    p.add_argument("--strategy", choices=("model", "learned"), default="learned",
                   help="the arm strategy: learned (the ONNX policy, pi_PM as its safety net; default) or model (pi_PM)")
    p.add_argument("--preset", choices=("ideal", "hall"), help="the simulated world (default: [sim] preset, hall)")
    p.add_argument("--chassis", metavar="NAME", help="the chassis profile (default: [chassis] profile)")
    p.add_argument("--opponent-mix", type=_mix, default=DEFAULT_MIX_TEXT, metavar="clear=W,drop=W,drive=W,smash=W,lift=W,net=W",
                   help=f"the opponent's shot types and their weights, normalised; types left out are not played; rallies open with a lift or net serve as the mix weighs them, else with one of its types (default {DEFAULT_MIX_TEXT})")
    p.add_argument("--json", type=output_file, metavar="FILE", help="write the SPEC JSON (and the PNG beside it)")
    p.add_argument("--plot", type=output_file, metavar="FILE.png", help="where the PNG goes (default: beside --json, else ./bench_rally.png)")
    add_config_argument(p)
    p.set_defaults(handler=run)


def _progress(bench) -> None:
    done = sum(len(r) for r in bench.results)
    total = bench.sets * bench.rounds
    if done % max(1, total // 20) == 0 or done == total:
        returns = sum(r.length for rallies in bench.results for r in rallies)
        print(f"rally {done}/{total}: {returns} successful returns", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.wiring.rally_bench import RallyBench, plot_rallies, reachable_by_shot, run_rallies, summary

    config = load_config_from_args(args).with_overrides(drivers={"backend": "sim"}, arm={"strategy": args.strategy})
    if args.preset is not None:
        config = config.with_overrides(sim={"preset": args.preset})
    if args.chassis is not None:
        config = config.with_overrides(chassis={"profile": args.chassis})
    seed = config.sim.seed if args.seed is None else args.seed
    config = config.with_overrides(sim={"seed": seed})
    bench = RallyBench(config, args.sets, args.rounds, seed, args.opponent_mix, progress=_progress)
    print(f"bench rally: strategy {args.strategy}, {args.sets} sets of {args.rounds} rallies against the simulated opponent",
          file=sys.stderr)
    try:
        result = run_rallies(config, bench)
    except RuntimeError as e:
        print(f"bench rally: {e}", file=sys.stderr)
        return 1
    doc = summary(bench.results)
    print(f"{'set':<9}{'rallies':>8}{'return success rate':>21}{'max rally':>11}")
    for i, (s, rallies) in enumerate(zip(doc["sets"], bench.results)):
        print(f"{i + 1:<9}{len(rallies):>8}{s['return_success_rate']:>21.3f}{s['max_rally']:>11d}")
    print(f"{'overall':<9}{sum(len(r) for r in bench.results):>8}{doc['return_success_rate']:>21.3f}{doc['max_rally']:>11d}")
    print(f"mean rally {doc['mean_rally']:.2f}")
    reach = reachable_by_shot(bench.results)
    print(f"{'shot':<9}{'attempts':>9}{'successes':>11}{'return success rate':>21}{'reachable':>11}{'success | reachable':>21}")
    for kind, r in reach.items():
        if kind == "all":
            successes, rate = sum(s["successes"] for s in doc["by_shot"].values()), doc["return_success_rate"]
        else:
            successes, rate = doc["by_shot"][kind]["successes"], doc["by_shot"][kind]["success_rate"]
        among = f"{r['successes_reachable'] / r['reachable']:.3f}" if r["reachable"] else "-"
        print(f"{kind:<9}{r['attempts']:>9}{successes:>11}{rate:>21.3f}{r['reachable']:>11}{among:>21}")
    sim_s = result.world.sim_seconds
    print(f"simulated {sim_s:.1f} s in {result.wall_seconds:.1f} s of wall time ({sim_s / max(result.wall_seconds, 1e-9):.1f}x real time)")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2))
    plot = plot_path(args, "bench_rally.png")
    plot_rallies(bench.results, plot)
    print(f"rallies: {plot}")
    return 0
