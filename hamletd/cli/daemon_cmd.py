"""`hamletd` without a subcommand: the daemon (``hamletd.wiring.service``), on the configured
backend or on the simulator, and its one-screen summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TextIO

from hamletd.core.clock import NS_PER_S


def run(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.core.logging_setup import setup_logging
    from hamletd.core.errors import InputError
    from hamletd.wiring.fault_injection import parse_injection
    from hamletd.wiring.service import run_service

    config = load_config_from_args(args)
    if args.sim:
        config = config.with_overrides(drivers={"backend": "sim"})
    if args.seed is not None:
        config = config.with_overrides(sim={"seed": args.seed})
    if args.preset is not None:
        config = config.with_overrides(sim={"preset": args.preset})
    if args.chassis is not None:
        config = config.with_overrides(chassis={"profile": args.chassis})
    inject = [parse_injection(text, len(config.chassis.active.wheels)) for text in args.inject or ()]
    if inject and not args.sim:
        raise InputError("--inject: faults are injected into the simulator only: add --sim")
    setup_logging(args.log_level or config.logging.level)
    result = run_service(config, duration_s=args.duration, realtime=args.realtime, log_path=args.log, inject=inject)
    print_summary(sys.stdout, result.daemon, result.session, result.wall_seconds, result.log_file)
    return 0


def print_summary(out: TextIO, daemon, session, wall_s: float, log_file: Path | None) -> None:
    """The one-screen summary of a run: outcomes, then loop statistics."""
    clock_s = daemon.backend.clock.now_ns() / NS_PER_S
    print("hamletd run summary", file=out)
    if session is not None:
        totals = session.totals()
        factor = f", {session.sim_seconds / wall_s:.1f}x real time" if wall_s > 0 else ""
        print(f"  simulated {session.sim_seconds:.1f} s in {wall_s:.1f} s of wall time{factor}", file=out)
        print(f"  serves {totals.serves}   hits {totals.hits} ({100 * totals.hit_rate:.1f}%)   "
              f"successes {totals.successes} ({100 * totals.success_rate:.1f}%)", file=out)
    else:
        print(f"  ran {clock_s:.1f} s", file=out)
    print(f"  {'loop':<12}{'Hz':>6}{'ticks':>9}{'late p99 us':>13}{'compute p50 us':>16}{'p99':>8}{'misses':>8}{'errors':>8}", file=out)
    for loop in daemon.executive.loops:
        s = loop.stats.summary()
        print(f"  {s['name']:<12}{s['rate_hz']:>6.0f}{s['ticks']:>9d}{s['wake_late_us']['p99']:>13.1f}"
              f"{s['compute_us']['p50']:>16.1f}{s['compute_us']['p99']:>8.1f}{s['deadline_misses']:>8d}{s['errors']:>8d}", file=out)
    faults = daemon.faults
    if faults is not None and (faults.events or faults.not_seen):
        print_fault_table(out, faults.table())
        for injection in faults.not_seen:
            print(f"  injected {injection.kind} on {injection.device_name} at {injection.at_ns / NS_PER_S:g} s: not seen (run too short?)", file=out)
    if log_file is not None:
        print(f"  log: {log_file}", file=out)


def print_fault_table(out: TextIO, rows: list[dict]) -> None:
    """Faults of a run (diag/faults): detection after injection, reaction, time to safe state."""
    def ms(value: float | None) -> str:
        return "-" if value is None else f"{value:.1f}"

    print(f"  {'device':<10}{'fault':<18}{'at s':>8}{'detect ms':>11}{'safe ms':>9}{'recovered s':>13}  reaction", file=out)
    for r in rows:
        at = r["injected_s"] if r["injected_s"] is not None else r["detected_s"]
        recovered = "-" if r["recovered_s"] is None else f"{r['recovered_s']:.3f}"
        print(f"  {r['device']:<10}{r['fault']:<18}{at:>8.3f}{ms(r['detection_ms']):>11}{ms(r['time_to_safe_ms']):>9}"
              f"{recovered:>13}  {r['action']}", file=out)
