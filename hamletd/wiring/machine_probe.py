"""The machine's own floor under the daemon's deadlines, measured beside it (as cyclictest is run
beside a real-time application): ``python -m hamletd.wiring.machine_probe SECONDS PRIORITY``.

A sleeper wakes every millisecond at SCHED_FIFO ``PRIORITY`` (one above the daemon's, so the daemon
never delays it) and records how late each wake is. It does almost nothing, so a late wake is the
machine taking the core away (a hypervisor's steal, an interrupt storm, a kernel thread above the
daemon), which no code of the daemon can prevent: on a 2-core VM under stress-ng such stalls of
5-95 ms come a few times a minute, and each one is a deadline miss of every loop. Prints one JSON
line when done: wakes, lateness p50/p99/max (us), stalls longer than one control period (5 ms) and
the time they took.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from hamletd.core.loop_stats import percentiles_us

PERIOD_NS = 1_000_000
STALL_NS = 5_000_000  # a whole control period (200 Hz) lost


def probe(seconds: float, priority: int) -> dict:
    policy = "default"
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            policy = "SCHED_FIFO"
        except (OSError, AttributeError):
            policy = "default (SCHED_FIFO refused)"
    late: list[int] = []
    release = time.monotonic_ns()
    end = release + int(seconds * 1e9)
    while release < end:
        release += PERIOD_NS
        wait = release - time.monotonic_ns()
        if wait > 0:
            time.sleep(wait / 1e9)
        now = time.monotonic_ns()
        late.append(now - release)
        if now - release > PERIOD_NS:  # a stall: start again from now rather than catch up
            release = now
    stalls = [x for x in late if x > STALL_NS]
    lateness = percentiles_us(np.array(late, dtype=np.int64))  # the loops' own statistic
    return {
        "policy": policy, "priority": priority, "wakes": len(late),
        "late_p50_us": lateness.p50, "late_p99_us": lateness.p99, "late_max_us": lateness.max,
        "stalls_over_5ms": len(stalls), "stalled_s": sum(stalls) / 1e9,
    }


def main(argv: list[str]) -> int:
    seconds, priority = float(argv[0]), int(argv[1])
    print(json.dumps(probe(seconds, priority)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
