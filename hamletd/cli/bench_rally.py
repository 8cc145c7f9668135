"""`hamletd bench rally`: rallies against a simulated opponent (the paper's human-robot sets).

The opponent is the serving machine moved to wherever the robot's return came down: once a
return lands in the designated area, the opponent plays it back from there (``_REPLY_DELAY_S``
later, from ``_REPLY_HEIGHT_M``) to a random point of the robot's singles court, at a random
elevation, the speed found by shooting through the drag model. A miss, a net or an out ends the
rally; the next one starts with a serve from the opponent's back court. Every opponent shot is one
round; a set is ``--rounds`` rounds. Reported per set and overall (SPEC): the return success rate
(successful returns / rounds) and the longest rally (consecutive successful returns). Table, JSON
(--json) and a PNG of the rallies (beside the JSON, or --plot).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hamletd.cli.common import add_config_argument, non_negative_int, output_file, positive_int

_REPLY_DELAY_S = 0.4  # the opponent's reaction after the return came down
_REPLY_HEIGHT_M = 1.0
_SERVE_LEAD_IN_S = 1.5  # a new rally: time for the robot to get back home first
_SERVE_FROM = (5.6, 2.4)  # x, z of the opponent's serve (its back court)
_TARGET_X = (-6.2, -1.8)  # where the opponent aims on the robot's half
_TARGET_Y = 2.4
_ELEVATION_DEG = (18.0, 55.0)
_MAX_SIM_S_PER_ROUND = 15.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "rally",
        help="return success rate and longest rally against a simulated opponent",
        description="Sets of rallies against an opponent that plays every return back from where it landed; "
        "reports the return success rate and the longest rally per set and overall.",
    )
    p.add_argument("--sets", type=positive_int, default=3, metavar="N", help="sets (default 3, as the paper)")
    p.add_argument("--rounds", type=positive_int, default=100, metavar="N", help="opponent shots per set (default 100)")
    p.add_argument("--seed", type=non_negative_int, metavar="N", help="seed of the simulator and the opponent (default: [sim] seed)")
    p.add_argument("--json", type=output_file, metavar="FILE", help="write the SPEC JSON (and the PNG beside it)")
    p.add_argument("--plot", type=output_file, metavar="FILE.png", help="where the PNG goes (default: beside --json, else ./bench_rally.png)")
    add_config_argument(p)
    p.set_defaults(handler=run)


class _Opponent:
    """Chooses the opponent's shots and keeps the score of the sets."""

    def __init__(self, config, sets: int, rounds: int, seed: int) -> None:
        import numpy as np

        self._config = config
        self._rng = np.random.default_rng(seed)
        self.sets, self.rounds = sets, rounds
        self.results: list[list[bool]] = [[] for _ in range(sets)]  # per set, per round: returned?
        self._seen = 0

    @property
    def done(self) -> bool:
        return len(self.results[-1]) >= self.rounds

    def _shot(self, origin: tuple[float, float, float], set_index: int, round_index: int, lead_in_s: float, world) -> None:
        from hamletd.control.return_shot import plan_return
        from sim_backend.scenarios import ServeRequest

        rng = self._rng
        target = (float(rng.uniform(*_TARGET_X)), float(rng.uniform(-_TARGET_Y, _TARGET_Y)))
        elevation = float(rng.uniform(*_ELEVATION_DEG))
        shot = plan_return(origin, self._config.sim.aero_length_m, target, 0.0, elevation)
        request = ServeRequest(f"set{set_index}", round_index, origin, tuple(float(v) for v in shot.velocity), None, True)
        world.queue_serves([request], lead_in_s=lead_in_s)

    def start(self, world) -> None:
        self._serve(world, 0, 0)

    def _serve(self, world, set_index: int, round_index: int) -> None:
        y = float(self._rng.uniform(-1.8, 1.8))
        self._shot((_SERVE_FROM[0], y, _SERVE_FROM[1]), set_index, round_index, _SERVE_LEAD_IN_S, world)

    def tick(self, world) -> bool:
        """After each resolved shot: score it and play the next one. True when every set is done."""
        outcomes = world.outcomes
        if len(outcomes) == self._seen or not world.all_serves_done:
            return self.done
        self._seen = len(outcomes)
        last = outcomes[-1]
        current = next(i for i, r in enumerate(self.results) if len(r) < self.rounds)
        self.results[current].append(bool(last.success))
        _progress(self)
        if self.done:
            return True
        current = next(i for i, r in enumerate(self.results) if len(r) < self.rounds)
        round_index = len(self.results[current])
        if last.success and last.landing is not None and round_index > 0:
            x, y = last.landing
            self._shot((x, y, _REPLY_HEIGHT_M), current, round_index, _REPLY_DELAY_S, world)
        else:
            self._serve(world, current, round_index)
        return False


def longest_rally(returned: list[bool]) -> int:
    best = run = 0
    for ok in returned:
        run = run + 1 if ok else 0
        best = max(best, run)
    return best


def _progress(opponent: _Opponent) -> None:
    done = sum(len(r) for r in opponent.results)
    total = opponent.sets * opponent.rounds
    if done % max(1, total // 20) == 0 or done == total:
        ok = sum(sum(r) for r in opponent.results)
        print(f"round {done}/{total}: {ok} successful returns", file=sys.stderr, flush=True)


def _plot(results: list[list[bool]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(10, 1.6 + 1.2 * len(results)), squeeze=False)
    for ax, returned, i in zip(axes[:, 0], results, range(len(results))):
        streak, heights = 0, []
        for ok in returned:
            streak = streak + 1 if ok else 0
            heights.append(streak)
        ax.bar(range(1, len(returned) + 1), heights, color="tab:green", width=0.9)
        # A failed return ends the rally at 0: a bar of its height would not show.
        failed = [k + 1 for k, ok in enumerate(returned) if not ok]
        ax.plot(failed, [0] * len(failed), "v", color="tab:red", markersize=6, clip_on=False)
        rate = sum(returned) / max(len(returned), 1)
        ax.set_title(f"set {i + 1}: return success rate {rate:.3f}, longest rally {longest_rally(returned)}", fontsize=9)
        ax.set_ylabel("rally")
    axes[-1, 0].set_xlabel("round (opponent shot); red marker: the return failed")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    from hamletd.cli.bench_serve import run_on_simulator
    from hamletd.cli.common import load_config_from_args

    config = load_config_from_args(args).with_overrides(drivers={"backend": "sim"})
    seed = config.sim.seed if args.seed is None else args.seed
    config = config.with_overrides(sim={"seed": seed})
    opponent = _Opponent(config, args.sets, args.rounds, seed)
    print(f"bench rally: {args.sets} sets of {args.rounds} rounds against the simulated opponent", file=sys.stderr)
    result = run_on_simulator(config, opponent.start, opponent.tick, _MAX_SIM_S_PER_ROUND * args.sets * args.rounds)
    sets = [{"return_success_rate": sum(r) / max(len(r), 1), "max_rally": longest_rally(r)} for r in opponent.results]
    rounds = sum(len(r) for r in opponent.results)
    doc = {
        "return_success_rate": sum(sum(r) for r in opponent.results) / max(rounds, 1),
        "max_rally": max(s["max_rally"] for s in sets),
        "sets": sets,
    }
    print(f"{'set':<8}{'rounds':>8}{'return success rate':>21}{'max rally':>11}")
    for i, (s, r) in enumerate(zip(sets, opponent.results)):
        print(f"{i + 1:<8}{len(r):>8}{s['return_success_rate']:>21.3f}{s['max_rally']:>11d}")
    print(f"{'overall':<8}{rounds:>8}{doc['return_success_rate']:>21.3f}{doc['max_rally']:>11d}")
    sim_s = result.world.sim_seconds
    print(f"simulated {sim_s:.1f} s in {result.wall_seconds:.1f} s of wall time ({sim_s / max(result.wall_seconds, 1e-9):.1f}x real time)")
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2))
    plot = Path(args.plot) if args.plot else (Path(args.json).with_suffix(".png") if args.json else Path("bench_rally.png"))
    _plot(opponent.results, plot)
    print(f"rallies: {plot}")
    return 0
