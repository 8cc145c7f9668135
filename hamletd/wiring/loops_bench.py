"""The daemon's loops on the real clock against the fake hardware (`hamletd bench loops`).

The whole daemon (perception, control, chassis, diagnostics, telemetry) runs against the simulator
paced at real time, serving-machine shuttles in flight so every stage has work, optionally with the
other core kept busy by a spinning process. Per loop (SPEC): wake lateness and compute time,
deadline misses, ticks; also start lateness, and the CPU use of the daemon and of its telemetry
writer process.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from drivers.registry import build_backend
from hamletd.config import HamletConfig
from hamletd.control.stage import ControlStage
from hamletd.core.clock import WallTimer, seconds_to_ns
from hamletd.core.loop_stats import percentiles_us
from hamletd.telemetry.hub import TelemetryHub
from hamletd.wiring.daemon import build_daemon
from hamletd.wiring.process_tuning import apply_process_tuning
from hamletd.wiring.sim_session import SimSession


def _cpu_seconds() -> float:
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def _process_cpu_seconds(pid: int | None) -> float:
    """utime + stime of another live process (the telemetry writer), 0 when unknown."""
    if pid is None:
        return 0.0
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # stat fields 14, 15


def _start_hog(loops_cores: list[int]) -> subprocess.Popen:
    """A process spinning on a core the daemon is not pinned to (anywhere when it is unpinned).

    A child inherits the daemon's SCHED_FIFO priority and affinity; left so, a spinning hog at the
    loops' own priority on the loops' own core would never give the core back.
    """
    every_core = set(range(os.cpu_count() or 1))
    cores = sorted(every_core - set(loops_cores) or every_core)
    code = ("import os\n"
            "os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))\n"
            f"os.sched_setaffinity(0, {cores})\n"
            "while True:\n    pass\n")
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL)


def _inference_summary(control: ControlStage) -> dict | None:
    """The learned policy's ONNX runs inside the control loop ([arm] strategy = "learned"), else None."""
    if control.policy is None or not len(control.policy.latencies_ns):
        return None
    samples = np.asarray(control.policy.latencies_ns, dtype=np.int64)
    return {"runs": int(samples.size), **percentiles_us(samples).as_dict()}


def measure(config: HamletConfig, duration_s: float, busy: bool) -> dict:
    apply_process_tuning(config.loops)
    backend = build_backend("sim", config, realtime=True)
    session = SimSession(config, backend.world, endless=True)
    hog = _start_hog(config.loops.cpu_affinity) if busy else None
    try:
        with tempfile.TemporaryDirectory() as tmp, TelemetryHub(config, backend.clock, log_path=str(Path(tmp) / "bench.mcap")) as telemetry:
            daemon = build_daemon(config, backend, telemetry, commands=telemetry.commands, mode="run",
                                  extra_loops=session.loops())
            session.attach(daemon)
            backend.open()
            writer = telemetry.writer_pid
            cpu0, writer0, wall = _cpu_seconds(), _process_cpu_seconds(writer), WallTimer()
            try:
                daemon.run(seconds_to_ns(duration_s))
            finally:
                backend.close()
            cpu = _cpu_seconds() - cpu0
            writer_cpu = _process_cpu_seconds(writer) - writer0
            elapsed = wall.elapsed_s()
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    loops = [loop.stats.summary() for loop in daemon.executive.loops]
    return {
        "policy_inference_us": _inference_summary(daemon.control),
        "condition": "other core busy" if busy else "other core idle",
        "duration_s": duration_s,
        "cpu_percent_of_one_core": 100.0 * cpu / elapsed if elapsed > 0 else 0.0,
        "writer_cpu_percent_of_one_core": 100.0 * writer_cpu / elapsed if elapsed > 0 else 0.0,
        "serves": len(session.outcomes),
        "loops": loops,
    }
