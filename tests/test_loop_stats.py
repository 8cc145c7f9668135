"""Per-loop timing statistics: the percentiles diag/loops and the benches report, and the window
of ticks a report covers (its ring buffer wraps)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hamletd.core.loop_stats import LoopStats, percentiles_us


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 10**9), min_size=1, max_size=400))
def test_percentiles_are_numpys_linear_ones(samples):
    a = np.array(samples, dtype=np.int64)
    p = percentiles_us(a)
    p50, p99 = np.percentile(a, [50, 99])
    assert abs(p.p50 - p50 / 1e3) <= 1e-9 * max(1.0, p50)
    assert abs(p.p99 - p99 / 1e3) <= 1e-9 * max(1.0, p99)
    assert p.max == a.max() / 1e3


def test_no_samples_report_zeros():
    assert percentiles_us(np.zeros(0, dtype=np.int64)).as_dict() == {"p50": 0.0, "p99": 0.0, "max": 0.0}


def test_a_report_covers_the_ticks_since_the_last_across_the_ring_buffers_wrap():
    stats = LoopStats("control", 200.0, capacity=8)
    for i in range(13):
        stats.record(late_ns=i * 1000, start_late_ns=0, compute_ns=0, missed=i == 12)
    report = stats.summary(since_tick=9)  # ticks 9..12, stored at 1..4 after the wrap
    assert report["wake_late_us"] == {"p50": 10.5, "p99": 11.97, "max": 12.0}
    assert report["ticks"] == 13 and report["deadline_misses"] == 1
    assert stats.summary(since_tick=0)["wake_late_us"]["p50"] == 8.5  # only the last 8 are kept
