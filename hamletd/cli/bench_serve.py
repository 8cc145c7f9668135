"""`hamletd bench serve`: the paper's serving-machine protocol on the simulator.

Every scenario of the file is served ``--trials`` times (the shipped file: 20 scenarios, so the
default 10 trials give the paper's 200 outcomes), each trial an independent serve: the robot starts
from home in the ready pose. The whole daemon runs (perception on the simulated cameras, the
chassis planner, the arm strategy) in lockstep with the simulator, camera and chassis noise on as
configured. Prints per-scenario and overall hit and success rates, a table per shot type (the
scenario files' "shot": attempts, reachable, hit and success rates, success among reachable),
writes the SPEC JSON (--json) and a PNG of the landing points on the court (beside the JSON, or
--plot), unreachable serves marked apart (``sim_backend.reachability``).

``--strategy teacher`` runs pi_PM as the privileged teacher pi^_PM (SPEC): it plans the arm on the
simulator's true future flight (``TruthSource.true_future``), the upper bound the learned policy
imitates. ``--strategy none`` parks the robot off the court: every serve is a miss and its landing is where
the served shuttle first touches the floor (a check of the serves themselves).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hamletd.cli.common import add_config_argument, non_negative_int, output_file, plot_path, positive_int

TARGET_HIT_RATE = 0.91  # the paper's model-based figures (Tab. I)
TARGET_SUCCESS_RATE = 0.775


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="hit and success rates against the simulated serving machine",
        description="Serves every scenario --trials times against the daemon on the simulator (lockstep, "
        "noise on) and reports hit and success rates per scenario and overall.",
    )
    p.add_argument("--strategy", choices=("model", "learned", "teacher", "none"), default="learned",
                   help="learned (default, SPEC): the ONNX policy with pi_PM as fallback; model: pi_PM; teacher: pi_PM on "
                   "the true future flight (privileged); none: robot parked off the court")
    p.add_argument("--trials", type=positive_int, default=10, metavar="N", help="serves per scenario (default 10)")
    p.add_argument("--scenarios", metavar="FILE", help="scenarios JSON (default: [sim] scenarios)")
    p.add_argument("--seed", type=non_negative_int, metavar="N", help="simulator seed (default: [sim] seed)")
    p.add_argument("--preset", choices=("ideal", "hall"), help="the simulated world (default: [sim] preset, hall)")
    p.add_argument("--chassis", metavar="NAME", help="the chassis profile (default: [chassis] profile)")
    p.add_argument("--json", type=output_file, metavar="FILE", help="write the SPEC JSON (and the PNG beside it)")
    p.add_argument("--plot", type=output_file, metavar="FILE.png", help="where the PNG goes (default: beside --json, else ./bench_serve.png)")
    add_config_argument(p)
    p.set_defaults(handler=run)


class _Progress:
    """One line on stderr, rewritten in place on a terminal, every 10% otherwise.

    ``heading`` comes with the first report, once the simulator and the daemon are up: a bad model
    or config fails before it, as its one error line.
    """

    def __init__(self, heading: str) -> None:
        self._heading: str | None = heading
        self._shown = -1
        self._tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int, outcomes: list) -> None:
        if self._heading is not None:
            print(self._heading, file=sys.stderr)
            self._heading = None
        if done == self._shown:
            return
        step = max(1, total // 10)
        if not self._tty and done % step and done != total:
            return
        self._shown = done
        hits = sum(o.hit for o in outcomes)
        successes = sum(o.success for o in outcomes)
        text = f"serve {done}/{total}: {hits} hits, {successes} successes"
        sys.stderr.write(("\r" + text + ("\n" if done == total else "")) if self._tty else text + "\n")
        sys.stderr.flush()


def _table(outcomes: list, strategy: str) -> str:
    from hamletd.wiring.sim_session import rates

    by_scenario: dict[str, list] = {}
    for o in outcomes:
        by_scenario.setdefault(o.scenario, []).append(o)
    width = max([len(f"overall ({strategy})"), *(len(name) for name in by_scenario)]) + 2
    lines = [f"{'scenario':<{width}}{'serves':>7}{'hits':>6}{'hit rate':>10}{'successes':>11}{'success rate':>14}"]
    for name, group in [*by_scenario.items(), (f"overall ({strategy})", outcomes)]:
        r = rates(group)
        lines.append(f"{name:<{width}}{r.serves:>7d}{r.hits:>6d}{r.hit_rate:>10.3f}{r.successes:>11d}{r.success_rate:>14.3f}")
    return "\n".join(lines)


def _shot_table(outcomes: list) -> str:
    from hamletd.wiring.serve_bench import ShotRates, rates_by_shot

    lines = [f"{'shot':<10}{'attempts':>9}{'reachable':>10}{'hit rate':>10}{'success rate':>14}{'success | reachable':>21}"]
    for name, r in [*rates_by_shot(outcomes).items(), ("all", ShotRates.of(outcomes))]:
        lines.append(f"{name:<10}{r.attempts:>9d}{r.reachable:>10d}{r.hit_rate:>10.3f}{r.success_rate:>14.3f}{r.success_rate_reachable:>21.3f}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.wiring.serve_bench import ShotRates, inference_alone, percentiles_us, plot_landings, run_serves, upper_bound_teacher
    from sim_backend.scenarios import load_scenarios

    config = load_config_from_args(args).with_overrides(drivers={"backend": "sim"})
    if args.preset is not None:
        config = config.with_overrides(sim={"preset": args.preset})
    if args.chassis is not None:
        config = config.with_overrides(chassis={"profile": args.chassis})
    if args.seed is not None:
        config = config.with_overrides(sim={"seed": args.seed})
    # --strategy decides, whatever the config's [arm] strategy: model, teacher and none run pi_PM's arm.
    config = config.with_overrides(arm={"strategy": "learned" if args.strategy == "learned" else "model"})
    scenarios_path = Path(args.scenarios) if args.scenarios else config.resolve_path(config.sim.scenarios)
    scenarios = load_scenarios(scenarios_path)
    heading = f"bench serve: strategy {args.strategy}, {args.trials} trials of every scenario in {scenarios_path}"
    teacher = None
    if args.strategy == "teacher":
        config, teacher = upper_bound_teacher(config)
    result = run_serves(config, scenarios, args.trials, park=args.strategy == "none", progress=_Progress(heading),
                        teacher_factory=teacher)
    outcomes = result.outcomes
    overall = ShotRates.of(outcomes)
    hit_rate, success_rate = overall.hit_rate, overall.success_rate
    print(_table(outcomes, args.strategy))
    print(_shot_table(outcomes))
    print(f"simulated {result.sim_seconds:.1f} s in {result.wall_seconds:.1f} s of wall time "
          f"({result.sim_seconds / max(result.wall_seconds, 1e-9):.1f}x real time)")
    if args.strategy == "model":
        verdict = "meets" if hit_rate >= TARGET_HIT_RATE and success_rate >= TARGET_SUCCESS_RATE else "MISSES"
        print(f"target hit >= {TARGET_HIT_RATE}, success >= {TARGET_SUCCESS_RATE} (the paper's model-based figures): {verdict}")
    if args.strategy == "learned":
        in_daemon = percentiles_us(result.policy_latencies_ns)
        alone = percentiles_us(inference_alone(config))
        print(f"policy inference in the daemon: {len(result.policy_latencies_ns)} runs, p50 {in_daemon[0]:.1f} us, "
              f"p99 {in_daemon[1]:.1f} us; alone: p50 {alone[0]:.1f} us, p99 {alone[1]:.1f} us; "
              f"{result.fallbacks} of {result.swings} swings handed to pi_PM ({result.off_rule_handovers} of them "
              f"because the hit left the paper's rule, [policy] scope = {config.policy.scope!r}; "
              f"{result.moving_base_handovers} of those with the chassis faster than {config.policy.max_base_speed_mps} m/s at the hit)")
    doc = {
        "strategy": args.strategy,
        "trials": args.trials,
        "preset": config.sim.preset,
        "chassis": config.chassis.profile,
        "hit_rate": hit_rate,
        "success_rate": success_rate,
        "reachable_rate": overall.reachable_rate,
        "hit_rate_reachable": overall.hit_rate_reachable,
        "success_rate_reachable": overall.success_rate_reachable,
        "sim_seconds": result.sim_seconds,
        "wall_seconds": result.wall_seconds,
        "outcomes": [o.to_json() for o in outcomes],
    }
    if args.strategy == "learned":
        doc["fallback_rate"] = result.fallback_rate
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2))
    plot = plot_path(args, "bench_serve.png")
    plot_landings(outcomes, args.strategy, plot)
    print(f"landing points: {plot}")
    return 0
