"""Robustness benchmarks of the whole daemon (issue #15): `hamletd bench faults`, `bench commands`,
`bench soak`.

* faults: each ``--inject`` fault in its own ``--sim`` run through ``run_service`` (the daemon as
  the service runs it), its diag/faults timing, the messages read back from the MCAP log.
* commands: the daemon's loops on the real clock (as ``bench loops``) with Zenoh on a free
  localhost port, a flood of malformed and valid ctl/* commands from another process
  (``command_flood``); deadline misses, applied/refused counts, order of the valid ones, journal
  lines about refusals.
* soak: ``--sim --realtime`` for a long time with the other core under stress-ng (a Python
  spinner when stress-ng is missing); deadline misses, resident memory growth after warm-up
  (/proc/self/status VmRSS), MCAP bytes against the rate expected from the warm-up.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from drivers.registry import build_backend
from hamletd.config import HamletConfig
from hamletd.core.clock import NS_PER_S, seconds_to_ns
from hamletd.core.executive import Loop
from hamletd.core.stage import Stage
from hamletd.core.topics import DIAG_FAULTS, LOG_GAP
from hamletd.telemetry.commands import Command, CommandInbox
from hamletd.telemetry.hub import TelemetryHub, restart_log_path
from hamletd.wiring.daemon import build_daemon
from hamletd.wiring.fault_injection import parse_injection
from hamletd.wiring.process_tuning import apply_process_tuning
from hamletd.wiring.service import run_service
from hamletd.wiring.sim_session import SimSession

log = logging.getLogger(__name__)

# One of each kind, off the 100 ms heartbeat grid and the 5 ms tick grid, as a real fault would be.
FAULT_CASES = ("arm_silent:2@1.5372", "wheel_fault:1@1.5372", "camera_stall@1.5372", "writer_crash@1.5372")
FAULT_RUN_S = 5.0  # after the injection: the writer's restart takes a second or two of wall time


def _misses(daemon) -> int:
    return sum(loop.stats.summary()["deadline_misses"] for loop in daemon.executive.loops)


def logged_messages(path: Path, topics: tuple[str, ...]) -> list[tuple[str, dict]]:
    """Messages on ``topics`` in an MCAP file, even one cut short by a killed writer."""
    from mcap.reader import make_reader
    from mcap.exceptions import McapError

    out: list[tuple[str, dict]] = []
    if not path.exists():
        return out
    with open(path, "rb") as f:
        try:
            for _schema, channel, message in make_reader(f).iter_messages(topics=list(topics)):
                out.append((channel.topic, json.loads(message.data)))
        except (McapError, EOFError, ValueError, OSError):  # the file of a killed writer ends mid-chunk
            pass
    return out


def _no_zenoh(config: HamletConfig) -> HamletConfig:
    # MCAP only: a bench must not clash with a daemon already on the configured Zenoh port.
    return config.with_overrides(zenoh={"enabled": False})


# ------------------------------------------------------------------------------------- faults
def measure_faults(config: HamletConfig, cases: tuple[str, ...] = FAULT_CASES, tmp: Path | None = None) -> dict:
    config = _no_zenoh(config.with_overrides(drivers={"backend": "sim"}))
    rows = []
    with tempfile.TemporaryDirectory() as own_tmp:
        folder = Path(tmp or own_tmp)
        for case in cases:
            injection = parse_injection(case, len(config.chassis.active.wheels))
            log_path = folder / f"{injection.kind}.mcap"
            run = run_service(config, duration_s=injection.at_ns / NS_PER_S + FAULT_RUN_S, log_path=str(log_path),
                              inject=[injection])
            table = run.daemon.faults.table()
            logs = [log_path] + ([restart_log_path(log_path, 1)] if injection.kind == "writer_crash" else [])
            logged = [m for p in logs for m in logged_messages(p, (DIAG_FAULTS, LOG_GAP))]
            row = next((r for r in table if r["fault"] == injection.kind), None)
            rows.append({
                "inject": case,
                "seen": row is not None,
                **(row or {"device": injection.device_name, "fault": injection.kind}),
                "deadline_misses": _misses(run.daemon),
                "diag_faults_logged": [m for t, m in logged if t == DIAG_FAULTS],
                "log_gap": next((m for t, m in logged if t == LOG_GAP), None),
                "mode_after": run.daemon.board.mode,
            })
    return {"cases": rows}


# ------------------------------------------------------------------------------------- commands
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _OrderedSource:
    """The hub's inbox as the daemon's CommandSource, noting the sender stamps of what is applied."""

    def __init__(self, inbox: CommandInbox) -> None:
        self._inbox = inbox
        self.applied: list[int] = []

    def pending(self, t_ns: int) -> list[Command]:
        commands = self._inbox.pending(t_ns)
        self.applied.extend(c.sender_t_ns for c in commands if c.sender_t_ns is not None)
        return commands


class _CountingHandler(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.lines = 0
        self.refusal_lines = 0

    def emit(self, record: logging.LogRecord) -> None:
        self.lines += 1
        if record.name == "hamletd.telemetry.commands" and "refused" in record.getMessage():
            self.refusal_lines += 1


def measure_commands(config: HamletConfig, duration_s: float, bad_per_s: float, good_per_s: float) -> dict:
    port = _free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    config = config.with_overrides(zenoh={"enabled": True, "listen": [endpoint], "connect": [], "mode": "peer"})
    apply_process_tuning(config.loops)
    backend = build_backend("sim", config, realtime=True)
    session = SimSession(config, backend.world, endless=True)
    counter = _CountingHandler()
    logging.getLogger("hamletd").addHandler(counter)
    try:
        with tempfile.TemporaryDirectory() as tmp, TelemetryHub(config, backend.clock, log_path=str(Path(tmp) / "commands.mcap")) as hub:
            source = _OrderedSource(hub.commands)
            daemon = build_daemon(config, backend, hub, commands=source, mode="run", extra_loops=session.loops())
            session.attach(daemon)
            backend.open()
            flood = subprocess.Popen(
                [sys.executable, "-m", "hamletd.wiring.command_flood", endpoint, config.zenoh.robot_id, str(duration_s),
                 str(bad_per_s), str(good_per_s)],
                stdout=subprocess.PIPE, text=True, env=_child_env(),
            )
            try:
                # The flood's own start-up (imports, the Zenoh session) is inside the run, plus 1 s
                # for the last samples to drain.
                daemon.run(seconds_to_ns(duration_s + 3.0))
            finally:
                backend.close()
            out, _ = flood.communicate(timeout=60)
            sent = json.loads(out.strip().splitlines()[-1]) if out.strip() else {"bad": 0, "good": 0, "seconds": 0.0}
            hub.commands.summarise(time.monotonic_ns() + 10 * NS_PER_S)  # the last window's line
            stats = hub.stats()
    finally:
        logging.getLogger("hamletd").removeHandler(counter)
    applied = source.applied
    return {
        "duration_s": duration_s,
        "sent_bad": sent["bad"], "sent_good": sent["good"], "flood_seconds": sent["seconds"],
        "bad_per_s": sent["bad"] / sent["seconds"] if sent["seconds"] else 0.0,
        "good_per_s": sent["good"] / sent["seconds"] if sent["seconds"] else 0.0,
        "refused": hub.commands.refused, "accepted": hub.commands.accepted, "applied": len(applied),
        "in_order": applied == sorted(applied) and len(set(applied)) == len(applied),
        "all_valid_applied": len(applied) == sent["good"],
        "refusal_log_lines": counter.refusal_lines, "log_lines": counter.lines,
        "deadline_misses": _misses(daemon),
        "dropped_telemetry": stats["dropped"],
        "loops": [loop.stats.summary() for loop in daemon.executive.loops],
    }


def _child_env() -> dict[str, str]:
    root = str(Path(__file__).resolve().parent.parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root, env["PYTHONPATH"]]) if env.get("PYTHONPATH") else root
    return env


# ------------------------------------------------------------------------------------- soak
def _rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


@dataclass
class _Sample:
    t_s: float
    rss_kb: int
    log_bytes: int


class _Sampler(Stage):
    """Every second of the daemon clock: resident memory and log size."""

    name = "soak_sampler"

    def __init__(self, log_path: Path) -> None:
        self._log_path = log_path
        self.samples: list[_Sample] = []

    def step(self, t_ns: int) -> None:
        size = sum(p.stat().st_size for p in self._log_path.parent.glob(self._log_path.stem + "*"))
        self.samples.append(_Sample(t_ns / NS_PER_S, _rss_kb(), size))


def _start_stress(loops_cores: list[int]) -> tuple[subprocess.Popen, str]:
    """Load on the other core: stress-ng when installed, else a Python spinner (said so)."""
    every = set(range(os.cpu_count() or 1))
    cores = sorted(every - set(loops_cores) or every)
    stress = shutil.which("stress-ng")
    def child_setup() -> None:  # not the daemon's SCHED_FIFO nor its core
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        os.sched_setaffinity(0, cores)
    if stress is not None:
        return subprocess.Popen([stress, "--cpu", str(len(cores)), "--vm", "1", "--vm-bytes", "64M", "--quiet"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=child_setup), "stress-ng --cpu --vm"
    code = "while True:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, preexec_fn=child_setup), \
        "python spinner (stress-ng not installed)"


def measure_soak(config: HamletConfig, duration_s: float, warmup_s: float = 30.0) -> dict:
    config = _no_zenoh(config)
    warmup_s = min(warmup_s, duration_s / 3)
    apply_process_tuning(config.loops)
    backend = build_backend("sim", config, realtime=True)
    session = SimSession(config, backend.world, endless=True)
    stress, stress_kind = _start_stress(config.loops.cpu_affinity)
    probe = _start_machine_probe(config, duration_s)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            log_path = Path(tmp) / "soak.mcap"
            sampler = _Sampler(log_path)
            with TelemetryHub(config, backend.clock, log_path=str(log_path)) as hub:
                daemon = build_daemon(config, backend, hub, commands=hub.commands, mode="run",
                                      extra_loops=[*session.loops(), Loop("soak", 1.0, [sampler])])
                session.attach(daemon)
                backend.open()
                try:
                    daemon.run(seconds_to_ns(duration_s))
                finally:
                    backend.close()
            final_bytes = sum(p.stat().st_size for p in log_path.parent.glob(log_path.stem + "*"))
            hub_stats = hub.stats()
    finally:
        stress.kill()
        stress.wait()
    machine = _machine_probe_result(probe)
    samples = sampler.samples
    warm = next((s for s in samples if s.t_s >= warmup_s), samples[0])
    last = samples[-1]
    rate = (warm.log_bytes / warm.t_s) if warm.t_s > 0 else 0.0
    expected = rate * duration_s
    return {
        "duration_s": duration_s, "warmup_s": warmup_s, "stress": stress_kind,
        "deadline_misses": _misses(daemon), "serves": len(session.outcomes),
        "rss_kb_after_warmup": warm.rss_kb, "rss_kb_end": last.rss_kb, "rss_growth_kb": last.rss_kb - warm.rss_kb,
        "rss_growth_kb_per_hour": (last.rss_kb - warm.rss_kb) / max(last.t_s - warm.t_s, 1e-9) * 3600.0,
        "log_bytes": final_bytes, "log_bytes_expected": expected,
        "log_ratio": final_bytes / expected if expected > 0 else None,
        "telemetry_dropped": hub_stats["dropped"],
        "loops": [loop.stats.summary() for loop in daemon.executive.loops],
        "machine": machine,
    }


def _start_machine_probe(config: HamletConfig, duration_s: float) -> subprocess.Popen:
    """The cyclictest-like sleeper of ``machine_probe`` beside the daemon, one priority above it, on
    its cores: the stalls it sees are the machine's, not the daemon's."""
    priority = min(config.loops.realtime_priority + 1, 99) if config.loops.realtime_priority > 0 else 0
    cores = set(config.loops.cpu_affinity)

    def child_setup() -> None:
        if cores:
            os.sched_setaffinity(0, cores)

    return subprocess.Popen([sys.executable, "-m", "hamletd.wiring.machine_probe", str(duration_s), str(priority)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, preexec_fn=child_setup)


def _machine_probe_result(probe: subprocess.Popen) -> dict | None:
    try:
        out, _ = probe.communicate(timeout=30.0)
        return json.loads(out.strip().splitlines()[-1])
    except (subprocess.TimeoutExpired, ValueError, IndexError) as exc:
        probe.kill()
        log.warning("machine probe gave no result: %s", exc)
        return None

