"""The soak's machine probe: a 1 kHz sleeper whose late wakes are the machine's stalls."""

import json
import subprocess
import sys

from hamletd.wiring.machine_probe import probe


def test_the_probe_wakes_every_millisecond_and_counts_what_it_lost():
    r = probe(0.3, 0)  # the default policy: a test must not need CAP_SYS_NICE
    assert 150 <= r["wakes"] <= 300  # 1 kHz, fewer where a stall swallowed wakes
    assert 0.0 <= r["late_p50_us"] <= r["late_p99_us"] <= r["late_max_us"]
    assert r["stalls_over_5ms"] >= 0 and r["stalled_s"] >= 0.0
    assert (r["stalls_over_5ms"] == 0) == (r["stalled_s"] == 0.0)


def test_the_probe_runs_as_a_process_and_prints_one_json_line():
    out = subprocess.run([sys.executable, "-m", "hamletd.wiring.machine_probe", "0.1", "0"], capture_output=True, text=True, check=True).stdout
    (line,) = out.strip().splitlines()
    assert json.loads(line)["priority"] == 0
