"""`hamletd bench soak [--duration S] [--json FILE]`: the daemon on the simulator at real time for a
long time (issue #15: one hour) with the other core under stress-ng (a Python spinner without it)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hamletd.cli.common import add_config_argument, output_file, positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("soak", help="long real-time --sim run under load: deadline misses, memory growth, log size")
    add_config_argument(p)
    p.add_argument("--duration", type=positive_float, default=3600.0, metavar="S", help="seconds (default 3600)")
    p.add_argument("--warmup", type=positive_float, default=30.0, metavar="S",
                   help="memory and log rate are judged from here on (default 30, at most a third of the run)")
    p.add_argument("--json", type=output_file, metavar="FILE", help="write the results as JSON")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.wiring.stress_bench import measure_soak

    config = load_config_from_args(args).with_overrides(drivers={"backend": "sim"})
    print(f"soak: {args.duration:g} s of --sim --realtime ...", file=sys.stderr, flush=True)
    r = measure_soak(config, args.duration, args.warmup)
    print(f"soak {r['duration_s']:g} s, other core: {r['stress']}, {r['serves']} serves")
    print(f"deadline misses {r['deadline_misses']}")
    m = r["machine"]
    if m is not None:
        print(f"the machine alone (a 1 kHz sleeper at {m['policy']} {m['priority']}, above the daemon): {m['stalls_over_5ms']} stalls "
              f"over 5 ms ({m['stalled_s']:.2f} s), wake p99 {m['late_p99_us']:.0f} us, max {m['late_max_us'] / 1e3:.1f} ms")
    print(f"resident memory {r['rss_kb_after_warmup'] / 1024:.1f} MiB after {r['warmup_s']:g} s warm-up -> "
          f"{r['rss_kb_end'] / 1024:.1f} MiB at the end ({r['rss_growth_kb']:+d} KiB, {r['rss_growth_kb_per_hour'] / 1024:+.1f} MiB/h)")
    ratio = "-" if r["log_ratio"] is None else f"{r['log_ratio']:.2f}"
    print(f"log {r['log_bytes'] / 1e6:.1f} MB, expected {r['log_bytes_expected'] / 1e6:.1f} MB from the warm-up rate (ratio {ratio}); "
          f"telemetry dropped {r['telemetry_dropped']}")
    for s in r["loops"]:
        print(f"  {s['name']:<12}{s['rate_hz']:>6.0f} Hz  wake p99 {s['wake_late_us']['p99']:>8.1f} us  max {s['wake_late_us']['max']:>9.1f} us  "
              f"compute p99 {s['compute_us']['p99']:>8.1f} us  misses {s['deadline_misses']}")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2))
    return 0 if r["deadline_misses"] == 0 else 1
