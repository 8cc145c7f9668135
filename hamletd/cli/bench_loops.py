"""`hamletd bench loops [--duration S] [--json FILE]`: the daemon's loops on the real clock.

The measurement is ``hamletd.wiring.loops_bench``'s: the other core idle, then busy with a
spinning process. Prints per loop (SPEC): wake lateness and compute time (p50, p99, max), deadline
misses, ticks; also start lateness (wake lateness plus the loops run before it on the same tick);
and the CPU use of the daemon and of its telemetry writer process.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from hamletd.cli.common import add_config_argument, output_file, positive_float

TARGET_P99_US = 100.0
STRETCH_P99_US = 20.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("loops", help="wake lateness, compute time and deadline misses of the daemon's loops")
    add_config_argument(p)
    p.add_argument("--duration", type=positive_float, default=60.0, metavar="S", help="seconds per condition (default 60)")
    p.add_argument("--json", type=output_file, metavar="FILE", help="write the results as JSON")
    p.add_argument("--conditions", choices=("idle", "busy", "both"), default="both",
                   help="other core idle, busy with a spinning process, or both (default)")
    p.set_defaults(handler=run)


def _print_table(result: dict) -> None:
    print(f"\n{result['condition']}: {result['duration_s']:.0f} s, daemon CPU {result['cpu_percent_of_one_core']:.0f}% of one core "
          f"(+ telemetry writer {result['writer_cpu_percent_of_one_core']:.0f}%), "
          f"{result['serves']} serves")
    print(f"{'loop':<12}{'Hz':>6}{'wake p50':>10}{'p99':>8}{'max':>9}{'start p99':>11}{'compute p50':>13}{'p99':>8}{'max':>9}"
          f"{'misses':>8}{'ticks':>8}")
    for s in result["loops"]:
        w, c, st = s["wake_late_us"], s["compute_us"], s["start_late_us"]
        print(f"{s['name']:<12}{s['rate_hz']:>6.0f}{w['p50']:>10.1f}{w['p99']:>8.1f}{w['max']:>9.1f}{st['p99']:>11.1f}"
              f"{c['p50']:>13.1f}{c['p99']:>8.1f}{c['max']:>9.1f}{s['deadline_misses']:>8d}{s['ticks']:>8d}")
    inference = result["policy_inference_us"]
    if inference is not None:
        print(f"learned policy inference in the control loop: {inference['runs']} runs, p50 {inference['p50']:.1f} us, "
              f"p99 {inference['p99']:.1f} us, max {inference['max']:.1f} us")
    rt = [s for s in result["loops"] if s["rate_hz"] >= 100]
    worst = max(s["wake_late_us"]["p99"] for s in rt)
    misses = sum(s["deadline_misses"] for s in rt)
    verdict = "meets" if worst <= TARGET_P99_US and misses == 0 else "MISSES"
    print(f"worst p99 wake lateness {worst:.1f} us (target {TARGET_P99_US:.0f}, stretch {STRETCH_P99_US:.0f}), "
          f"{misses} deadline misses: {verdict} the target")


def run(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.wiring.loops_bench import measure

    config = load_config_from_args(args).with_overrides(drivers={"backend": "sim"})
    conditions = {"idle": [False], "busy": [True], "both": [False, True]}[args.conditions]
    results = []
    for busy in conditions:
        print(f"running the daemon's loops for {args.duration:.0f} s on the real clock "
              f"({'other core busy' if busy else 'other core idle'}) ...", file=sys.stderr, flush=True)
        results.append(measure(config, args.duration, busy))
        _print_table(results[-1])
    doc = {"loops": results[0]["loops"], "conditions": results, "cores": os.cpu_count()}
    if args.json:
        Path(args.json).write_text(json.dumps(doc, indent=2))
    return 0
