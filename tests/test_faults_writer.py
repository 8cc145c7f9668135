"""The telemetry writer's faults: killed (restarted off the loops, the gap marked in the new log)
and a full disk (logging stops with one error line, the daemon's ticks go on)."""

import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from mcap.reader import make_reader

from hamletd.config import load_config
from hamletd.core.clock import ManualClock, MonotonicClock
from hamletd.telemetry.hub import TelemetryHub, restart_log_path
from hamletd.wiring.stress_bench import logged_messages

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class _Blob:
    t_ns: int
    n: int

    def to_json(self) -> dict:
        return {"t_ns": self.t_ns, "n": self.n}


def _config():
    return load_config(ROOT / "hamletd.toml").with_overrides(zenoh={"enabled": False})


def _topic(path: Path, topic: str) -> list[dict]:
    return [m for _, m in logged_messages(path, (topic,))]


def test_a_killed_writer_is_restarted_off_the_loops_and_the_gap_is_marked(tmp_path):
    path = tmp_path / "run.mcap"
    clock = ManualClock(0)
    restarts = []
    with TelemetryHub(_config(), clock, log_path=path) as hub:
        hub.on_writer_restart = lambda seen, up, detail: restarts.append((seen, up, detail))
        launch, launched_on = hub._launch_writer, []

        def launch_recorded(start):
            launched_on.append(threading.current_thread())
            return launch(start)

        hub._launch_writer = launch_recorded
        n = 0
        first_pid = hub.writer_pid
        os.kill(first_pid, signal.SIGKILL)
        deadline = time.monotonic() + 60
        while not restarts and time.monotonic() < deadline:
            hub.publish("state/blob", _Blob(clock.now_ns(), n))
            hub.tick(clock.now_ns())
            clock.advance(5_000_000)
            n += 1
            time.sleep(0.002)
        assert restarts, "no restart within 60 s"
        assert hub.writer_pid != first_pid and hub.writer_restarts == 1
        # No tick waited for the restart: the new writer was launched off the loop's thread (a
        # tick's wall time cannot show it on this VM, whose own stalls reach 100 ms).
        assert launched_on and threading.current_thread() not in launched_on
        for _ in range(3):
            hub.publish("state/blob", _Blob(clock.now_ns(), n))
            hub.tick(clock.now_ns())
            clock.advance(5_000_000)
            n += 1
    seen, up, detail = restarts[0]
    assert 0 <= seen <= up and "code -9" in detail
    # One file for the run (SPEC), complete with its summary: the part logged after the restart
    # was merged into it when the hub closed, after what the killed writer had written.
    assert not restart_log_path(path, 1).exists()
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    (gap,) = _topic(path, "log/gap")
    assert gap["from_ns"] == seen and gap["to_ns"] == up and gap["previous_log"] == str(path) and gap["dropped_messages"] > 0
    blobs = [m["n"] for m in _topic(path, "state/blob")]
    assert blobs and blobs == sorted(blobs) and blobs[-1] == n - 1


@pytest.fixture
def tiny_disk(tmp_path):
    """A 256 KiB tmpfs: the log fills it within a second (needs mount rights, else skipped)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    yield disk
    subprocess.run(["umount", str(disk)], check=False)


def test_a_full_disk_stops_logging_with_one_error_and_the_ticks_go_on(tiny_disk):
    clock = MonotonicClock()  # the real clock: the hub must never wait for the writer
    hub = TelemetryHub(_config(), clock, log_path=tiny_disk / "run.mcap")
    hub.start()
    tick_s = []
    for n in range(3000):  # about 1.8 MB of log into 256 KiB
        begin = time.perf_counter()
        hub.publish("state/blob", _Blob(clock.now_ns(), n))
        hub.record("raw/blob", _Padded(clock.now_ns(), os.urandom(300).hex()))  # incompressible: the disk fills
        hub.tick(clock.now_ns())
        tick_s.append(time.perf_counter() - begin)
    hub.close()
    stats = hub.stats()
    assert stats["writer_restarts"] == 0 and stats["dropped"] == 0  # the writer lived on, only the log stopped
    assert stats["errors"] == 1  # one error, not one per message
    assert stats["mcap_messages"] < 3000
    # The ticks never waited for the writer: a hub that did would be slow on most of them (the
    # percentile, not the slowest: this VM's own stalls reach 100 ms on a tick or two).
    assert sorted(tick_s)[int(0.99 * len(tick_s))] < 0.02


@dataclass(frozen=True)
class _Padded:
    t_ns: int
    pad: str

    def to_json(self) -> dict:
        return {"t_ns": self.t_ns, "pad": self.pad}
