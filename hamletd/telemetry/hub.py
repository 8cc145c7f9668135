"""TelemetryHub: the daemon's Telemetry (hamletd.core.blackboard): Zenoh out, commands in, MCAP log.

The work is split over two processes, so that none of it holds the loops' GIL:

* Loop thread: ``publish``/``record`` append (topic, kind, message, log time) to the tick's list;
  ``tick`` (the executive's hook after every tick) turns them into their ``to_json`` objects and
  hands the tick to the writer process in one write (hamletd.telemetry.writer_pipe).
* Writer process (hamletd.telemetry.writer): JSON encoding, MCAP, the Foxglove scene and live view,
  the Zenoh publishers and the ``ctl/*`` subscriber. Commands come back over a second pipe to a
  thread of this process that hands them to ``commands`` (a CommandInbox: validated there, off
  the loops, and drained by the CommandStage at its tick).

On the real clock a tick never waits for the writer: what the pipe cannot take waits in a backlog
of at most ``[logging] backlog_mb``; past it, messages are dropped, counted and logged. On a manual
clock (--sim, replay) the writer sets the pace instead, so a simulated run loses nothing. When the
daemon closes the hub, or dies, the writer finishes the MCAP file.

A writer that dies is restarted (at most ``MAX_WRITER_RESTARTS`` times) by a thread of its own,
never by the loops: until the new one is up, messages are dropped and counted; it logs to
``<stem>.restartN.mcap`` (the old file is cut where the writer died), and its first message, on
``log/gap``, says what was lost between which times; when the hub closes, the parts are merged
into the run's one file (``log_recover.merge``). ``on_writer_restart`` (the daemon's fault
monitor) hears of each restart.

Log times are the daemon clock at publish/record (SPEC: MCAP log_time uses the daemon clock); the
payload's own ``t_ns`` is the MCAP publish_time.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import pickle
import subprocess
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import hamletd
from hamletd.core.clock import NS_PER_S, Clock, WallTimer
from hamletd.config import HamletConfig, dump_toml
from hamletd.core.errors import ConfigError, HamletError, InputError
from hamletd.core.topics import CTL_PREFIX, LOG_GAP, REFUSED_COMMANDS
from hamletd.telemetry.commands import CommandInbox
from hamletd.telemetry.json_codec import message_to_json
from hamletd.telemetry.mcap_log import METADATA_CONFIG, METADATA_RUN, default_log_path
from hamletd.telemetry.writer_pipe import (BATCH, COMMAND, FAILED, PUBLISH, READY, RECORD, START, STATS, BatchPickler,
                                           FrameReader, FrameSender, WriterStart, ZenohSettings, enlarge_pipe,
                                           frame)
from hamletd.telemetry.zenoh_session import build_zenoh_config

log = logging.getLogger(__name__)

START_TIMEOUT_S = 60.0  # imports, the URDF and a Zenoh session, on a loaded machine
CLOSE_TIMEOUT_S = 30.0
COALESCE_S = 0.02  # manual clock: latency is of no concern there, throughput is
MAX_WRITER_RESTARTS = 3  # a writer that keeps dying is left dead: the loops go on without it
_START_ERRORS: dict[str, type[HamletError]] = {"InputError": InputError, "ConfigError": ConfigError}

Pending = tuple[str, int, Any, int]  # (topic, PUBLISH or RECORD, message, log time)


@dataclass
class LiveView:
    """The writer process's Foxglove live view ([logging] foxglove_port)."""

    port: int
    served: list[str] = field(default_factory=list)  # known once the hub is closed

    def topics(self) -> list[str]:
        return sorted(self.served)


class TelemetryHub:
    """One per daemon: ``start()``, then publish/record (and tick) from the loops, then ``close()``."""

    def __init__(
        self,
        config: HamletConfig,
        clock: Clock,
        log_path: str | Path | None = None,
        *,
        zenoh_enabled: bool | None = None,
    ) -> None:
        self._config = config
        self._clock = clock
        zc = config.zenoh
        self._zenoh_enabled = zc.enabled if zenoh_enabled is None else zenoh_enabled
        if self._zenoh_enabled:
            # Built (and so validated) now, so a bad [zenoh] fails before anything starts; the
            # writer process builds its own.
            build_zenoh_config(zc, config.resolve_path(zc.config_file) if zc.config_file else None, config.source or "hamletd.toml")
        lc = config.logging
        if log_path is not None:
            self.log_path: Path | None = Path(log_path)
        elif lc.mcap:
            self.log_path = default_log_path(Path(lc.mcap_dir), zc.robot_id)
        else:
            self.log_path = None
        self.commands = CommandInbox(on_refused=self._record_refused)
        self._tick_messages: list[Pending] = []
        self._pickler = BatchPickler()
        self._from_other_threads: list[Pending] = []  # refusals, stamped on the reply thread
        self._other_threads_lock = threading.Lock()
        self._process: subprocess.Popen | None = None
        self._frames_fd = -1
        self._sender: FrameSender | None = None
        self._replies: FrameReader | None = None
        self._reply_thread: threading.Thread | None = None
        self._live: LiveView | None = None
        self._started = self._closed = False
        self._writer_gone_reported = False
        self._failed_topics: set[str] = set()
        self._errors = 0
        self._handoff_ns = 0
        self._writer_stats: dict[str, Any] = {}
        # writer restarts: (t_ns seen gone, t_ns up again, detail) to whoever listens
        self.on_writer_restart: Callable[[int, int, str], None] | None = None
        self.writer_restarts = 0
        self._restart_thread: threading.Thread | None = None
        self._restarted: tuple | None = None  # the new writer, handed from the restart thread to the loop thread
        self._gap: tuple[int, int, str, str] | None = None  # (from t_ns, dropped before, previous log, reason)
        self._dropped_before_restarts = 0

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the writer process and wait for its outputs to open (their errors raise here)."""
        if self._started:
            return
        self._started = True
        try:
            self._process, self._frames_fd, self._sender, self._replies, ready = self._launch_writer(self._writer_start(), first=True)
        except BaseException:
            self._closed = True
            raise
        if ready.get("live_port"):
            self._live = LiveView(ready["live_port"])
        self._start_replies()

    def _launch_writer(self, start: WriterStart, first: bool = False) -> tuple[subprocess.Popen, int, FrameSender, FrameReader, dict[str, Any]]:
        """Spawn a writer, hand it ``start`` and wait for READY (raises, the writer stopped, if it fails).
        The ``first`` one is the hub's writer from its spawn on (writer_pid even if it fails)."""
        frames_r, frames_w = os.pipe()
        replies_r, replies_w = os.pipe()
        enlarge_pipe(frames_w)
        try:
            process = _spawn_writer(frames_r, replies_w)
            if first:
                self._process = process
        except BaseException:
            os.close(frames_w)
            os.close(replies_r)
            raise
        finally:
            os.close(frames_r)
            os.close(replies_w)
        replies = FrameReader(replies_r)
        # Blocking until READY: start-up is not on the loops.
        sender = FrameSender(frames_w, block=True, limit_bytes=self._config.logging.backlog_mb << 20)
        sender.send(frame(START, pickle.dumps(start)), 0)
        try:
            ready = self._await_writer(process, replies)
        except BaseException:
            self._stop_writer_of(process, frames_w, replies, None)
            raise
        sender.block = self._clock.is_manual
        return process, frames_w, sender, replies, ready

    def _start_replies(self) -> None:
        self._reply_thread = threading.Thread(target=self._receive_replies, args=(self._replies,), name="telemetry replies", daemon=True)
        self._reply_thread.start()

    def close(self) -> None:
        """Hand over what is left, let the writer finish the MCAP file and close Zenoh; idempotent."""
        if self._closed:
            return
        if self._restart_thread is not None:
            self._restart_thread.join()  # a restart under way: its writer gets what is left
            self._install_restarted(self._clock.now_ns())
        self._closed = True
        sender = self._sender
        if sender is None:
            return
        self._take_from_other_threads()
        if self._tick_messages and not sender.reader_gone:
            messages, self._tick_messages = self._tick_messages, []
            sender.block = False  # bounded by the wait below, even with a stuck writer
            self._hand_off(sender, messages)
        if not sender.wait_until_sent(CLOSE_TIMEOUT_S) and not sender.reader_gone:
            log.error("telemetry writer did not take the last %d messages within %.0f s: not logged", sender.backlog_messages, CLOSE_TIMEOUT_S)
        self._stop_writer()
        self._merge_restarted_parts()

    def _merge_restarted_parts(self) -> None:
        """A run whose writer was restarted logged into ``<stem>.restartN.mcap`` after each restart,
        the file before cut where its writer died: at the end (the loops have stopped) the parts
        become the one complete file of the run (SPEC), the cut part's whole messages kept."""
        if self.log_path is None or self.writer_restarts == 0:
            return
        parts = [self.log_path, *(restart_log_path(self.log_path, k) for k in range(1, self.writer_restarts + 1))]
        parts = [part for part in parts if part.is_file()]
        if len(parts) < 2:
            return
        from hamletd.telemetry.log_recover import merge

        try:
            report = merge(parts, self.log_path, chunk_bytes=self._config.logging.chunk_kb * 1024)
        except Exception as exc:  # the parts stay as they are: each can still be recovered alone
            log.error("telemetry: merging the log's %d parts into %s failed (%s); they are left as written", len(parts), self.log_path, exc)
            return
        for part in parts[1:]:
            part.unlink(missing_ok=True)
        log.info("telemetry: the writer was restarted %d times; its %d parts merged into %s (%d messages)",
                 self.writer_restarts, len(parts), self.log_path, report.messages)

    @property
    def live(self) -> LiveView | None:
        """The Foxglove live view while running ([logging] foxglove_port), else None."""
        return self._live

    @property
    def writer_pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    def __enter__(self) -> "TelemetryHub":
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _writer_start(self) -> WriterStart:
        config, lc, zc = self._config, self._config.logging, self._config.zenoh
        zenoh = None
        if self._zenoh_enabled:
            zenoh = ZenohSettings(
                robot_id=zc.robot_id, mode=zc.mode, listen=list(zc.listen), connect=list(zc.connect),
                multicast_scouting=zc.multicast_scouting,
                config_file=str(config.resolve_path(zc.config_file)) if zc.config_file else None,
                label=config.source or "hamletd.toml",
            )
        return WriterStart(
            log_path=None if self.log_path is None else str(self.log_path),
            metadata={
                METADATA_RUN: {"robot_id": zc.robot_id, "clock": "manual" if self._clock.is_manual else "monotonic"},
                METADATA_CONFIG: {"toml": dump_toml(config), "source": config.source},
            },
            chunk_bytes=lc.chunk_kb * 1024,
            rotate_bytes=lc.rotate_mb * 1024 * 1024,
            flush_s=lc.flush_s,
            coalesce_s=COALESCE_S if self._clock.is_manual else 0.0,
            scene_hz=lc.scene_hz,
            scene_motion_hz=lc.scene_motion_hz,
            racket_urdf=str(config.resolve_path(config.arm.urdf)) if config.arm.urdf else None,
            foxglove_host=lc.foxglove_host,
            foxglove_port=lc.foxglove_port,
            zenoh=zenoh,
            loops_cores=tuple(config.loops.cpu_affinity),
            loop_thread_id=threading.get_native_id(),  # start() runs on the loops' thread
            log_level=logging.getLogger().getEffectiveLevel(),
        )

    def _await_writer(self, process: subprocess.Popen, replies: FrameReader) -> dict[str, Any]:
        begin = WallTimer.now_ns()
        while WallTimer.now_ns() - begin < START_TIMEOUT_S * NS_PER_S:
            frames = replies.frames(1.0)
            if replies.eof:
                code = process.wait()
                raise HamletError(f"the telemetry writer process exited while starting (exit code {code}; its error is above)")
            for kind, payload in frames or ():
                if kind == READY:
                    return pickle.loads(payload)
                if kind == FAILED:
                    name, text = pickle.loads(payload)
                    raise _START_ERRORS.get(name, HamletError)(text if name else f"telemetry writer: {text}")
        raise HamletError(f"the telemetry writer process did not start within {START_TIMEOUT_S:.0f} s")

    def _stop_writer(self) -> None:
        """EOF to the writer, then wait for it to finish the file and exit."""
        assert self._process is not None and self._replies is not None
        code = self._stop_writer_of(self._process, self._frames_fd, self._replies, self._reply_thread)
        if code != 0 and not self._writer_gone_reported:
            log.error("telemetry writer process ended with exit code %s", code)

    @staticmethod
    def _stop_writer_of(process: subprocess.Popen, frames_fd: int, replies: FrameReader, reply_thread: threading.Thread | None) -> int:
        os.close(frames_fd)
        try:
            code = process.wait(timeout=CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            log.error("telemetry writer did not finish within %.0f s: killed (the MCAP log is cut there)", CLOSE_TIMEOUT_S)
            process.kill()
            code = process.wait()
        if reply_thread is not None:
            reply_thread.join()
        else:
            while not replies.eof:  # start-up failed: no reply thread read up to EOF
                replies.frames(None)
        os.close(replies.fd)
        return code

    # ------------------------------------------------------------------ writer restarts
    def _writer_gone(self, now_ns: int) -> None:
        """Loop thread, once per dead writer: note the gap and start the restart thread."""
        self._writer_gone_reported = True
        assert self._process is not None and self._sender is not None
        code = self._process.poll()
        if self.writer_restarts >= MAX_WRITER_RESTARTS:
            log.error("telemetry writer process is gone (exit code %s) after %d restarts: no more MCAP log nor Zenoh; the loops go on",
                      code, self.writer_restarts)
            return
        self.writer_restarts += 1
        reason = f"writer process exited (code {code})" if code is not None else "writer stopped reading"
        log.error("telemetry writer process is gone (%s): restarting it; the loops go on, messages are dropped until it is up", reason)
        previous = self._current_log_path()
        self._gap = (now_ns, self._sender.dropped_messages, "" if previous is None else str(previous), reason)
        start = self._writer_start()
        if start.log_path is not None:
            start = dataclasses.replace(start, log_path=str(restart_log_path(Path(start.log_path), self.writer_restarts)))
        old = (self._process, self._replies, self._reply_thread)
        self._restart_thread = threading.Thread(target=self._restart, args=(start, old), name="telemetry writer restart", daemon=True)
        self._restart_thread.start()

    def _current_log_path(self) -> Path | None:
        if self.log_path is None:
            return None
        return self.log_path if self.writer_restarts <= 1 else restart_log_path(self.log_path, self.writer_restarts - 1)

    def _restart(self, start: WriterStart, old: tuple) -> None:
        """Restart thread: reap the dead writer, launch a new one, hand it to the loop thread."""
        process, replies, reply_thread = old
        exit_code = process.wait()
        if reply_thread is not None:
            reply_thread.join()  # it reads the dead writer's pipe up to EOF
        begin = WallTimer.now_ns()
        try:
            launched = self._launch_writer(start)
        except Exception as exc:
            log.error("telemetry writer could not be restarted: %s; the loops go on without it", exc)
            return
        self._restarted = (*launched, (WallTimer.now_ns() - begin) / 1e6, exit_code)

    def _install_restarted(self, now_ns: int) -> None:
        """Loop thread: the new writer takes over; its first message marks the gap."""
        restarted, self._restarted = self._restarted, None
        self._restart_thread = None
        if restarted is None or self._gap is None:
            return
        old_sender = self._sender
        assert old_sender is not None
        dead_frames_fd, dead_replies = self._frames_fd, self._replies
        self._process, self._frames_fd, self._sender, self._replies, _ready, wall_ms, exit_code = restarted
        # The dead writer's pipes: only this thread wrote to the one, its reply thread has ended on the other.
        os.close(dead_frames_fd)
        assert dead_replies is not None
        os.close(dead_replies.fd)
        self._start_replies()
        self._writer_gone_reported = False
        from_ns, dropped_before, previous, reason = self._gap
        self._gap = None
        # Seen as a pipe nobody read before the process was reaped: its exit code is known now.
        reason = f"writer process exited (code {exit_code})" if exit_code is not None else reason
        dropped = old_sender.dropped_messages - dropped_before
        self._dropped_before_restarts += old_sender.dropped_messages
        self._tick_messages.insert(0, (LOG_GAP, RECORD, _Gap(now_ns, from_ns, dropped, previous, reason), now_ns))
        detail = f"{reason}; restarted in {wall_ms:.0f} ms of wall time, {dropped} messages lost"
        log.warning("telemetry writer restarted: %s", detail)
        if self.on_writer_restart is not None:
            self.on_writer_restart(from_ns, now_ns, detail)

    # ------------------------------------------------------------------ loop thread
    def publish(self, topic: str, message: Any) -> None:
        self._tick_messages.append((topic, PUBLISH, message, self._clock.now_ns()))

    def record(self, topic: str, message: Any) -> None:
        self._tick_messages.append((topic, RECORD, message, self._clock.now_ns()))

    def tick(self, now_ns: int) -> None:
        """Hand this tick's messages to the writer process in one write (the executive's hook)."""
        if self._from_other_threads:
            self._take_from_other_threads()
        if self._restarted is not None and not self._closed:
            self._install_restarted(now_ns)
        sender = self._sender
        if sender is None or self._closed:
            if self._closed:
                self._tick_messages.clear()
            return  # before start(): kept for the first tick after it
        if self._tick_messages:
            messages, self._tick_messages = self._tick_messages, []
            self._hand_off(sender, messages)
        elif sender.backlog_bytes:
            sender.push()

    def _hand_off(self, sender: FrameSender, messages: list[Pending]) -> None:
        begin = WallTimer.now_ns()
        payload, count = self._batch(messages)
        sender.send(frame(BATCH, payload), count)
        self._handoff_ns += WallTimer.now_ns() - begin
        if sender.reader_gone and not self._writer_gone_reported and not self._closed:
            self._writer_gone(self._clock.now_ns())

    def _batch(self, messages: list[Pending]) -> tuple[bytes, int]:
        records = []
        for topic, kind, message, log_time in messages:
            try:
                obj = message_to_json(message)
                t_ns = obj.get("t_ns")
            except Exception as exc:
                self._fail_once(topic, f"cannot encode {type(message).__name__}: {exc}")
                continue
            publish_time = t_ns if isinstance(t_ns, int) and t_ns >= 0 else log_time
            records.append((kind, topic, log_time, publish_time, obj))
        try:
            return self._pickler.dumps(records), len(records)
        except Exception:  # NotJsonable (or a structure too deep): find the culprits, send the rest
            carried = []
            for record in records:
                try:
                    self._pickler.dumps(record)
                    carried.append(record)
                except Exception as exc:
                    self._fail_once(record[1], f"cannot encode {type(record[4]).__name__}: {exc}")
            return self._pickler.dumps(carried), len(carried)

    def _fail_once(self, what: str, text: str) -> None:
        self._errors += 1
        if what not in self._failed_topics:
            self._failed_topics.add(what)
            log.error("telemetry %s: %s (further failures counted)", what, text)

    # ------------------------------------------------------------------ other threads
    def _take_from_other_threads(self) -> None:
        with self._other_threads_lock:
            self._tick_messages += self._from_other_threads
            self._from_other_threads = []

    def _record_refused(self, name: str, payload: bytes, reason: str) -> None:
        now = self._clock.now_ns()
        with self._other_threads_lock:
            self._from_other_threads.append((REFUSED_COMMANDS, RECORD, _Refused(now, name, payload, reason), now))

    def _receive_replies(self, replies: FrameReader) -> None:
        while not replies.eof:
            for kind, payload in replies.frames(None) or ():
                try:
                    if kind == COMMAND:
                        name, data = pickle.loads(payload)
                        self.commands.submit(name, data)
                    elif kind == STATS:
                        self._writer_stats = pickle.loads(payload)
                        if self._live is not None:
                            self._live.served = list(self._writer_stats.get("live_topics", ()))
                except Exception:  # this thread is the only way in for commands: it must go on
                    log.exception("telemetry reply of type %d failed", kind)

    def stats(self) -> dict[str, Any]:
        """The hub's figures; the writer's (messages, mcap_*, zenoh_puts, worker_busy_s) after close()."""
        writer, sender = self._writer_stats, self._sender
        return {
            "messages": writer.get("messages", 0),
            "mcap_messages": writer.get("mcap_messages", 0),
            "zenoh_puts": writer.get("zenoh_puts", 0),
            "errors": self._errors + writer.get("errors", 0),
            "dropped": (sender.dropped_messages if sender is not None else 0) + self._dropped_before_restarts,
            "writer_restarts": self.writer_restarts,
            "max_backlog": sender.max_backlog_messages if sender is not None else 0,
            "max_backlog_bytes": sender.max_backlog_bytes if sender is not None else 0,
            "handoff_s": self._handoff_ns / 1e9,
            "worker_busy_s": writer.get("busy_s", 0.0),
            "mcap_bytes": writer.get("mcap_bytes", 0),
            "commands_accepted": self.commands.accepted,
            "commands_refused": self.commands.refused,
        }


def _spawn_writer(frames_fd: int, replies_fd: int) -> subprocess.Popen:
    """``python -m hamletd.telemetry.writer``; -P and this package's folder first on the path, so
    the writer runs the very code this process runs, whatever the working directory holds."""
    root = str(Path(hamletd.__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([root, env["PYTHONPATH"]]) if env.get("PYTHONPATH") else root
    return subprocess.Popen(
        [sys.executable, "-P", "-m", "hamletd.telemetry.writer", str(frames_fd), str(replies_fd)],
        pass_fds=(frames_fd, replies_fd),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,  # the daemon's stdout is its summary (or a bench's JSON)
        env=env,
    )


def restart_log_path(first: Path, restart: int) -> Path:
    """Where the ``restart``-th restarted writer logs: ``<stem>.restartN.mcap`` beside the first."""
    return first.with_name(f"{first.stem}.restart{restart}{first.suffix}")


@dataclass(frozen=True)
class _Gap:
    """log/gap: the first message of a restarted writer's log."""

    t_ns: int
    from_ns: int
    dropped_messages: int
    previous_log: str
    reason: str

    def to_json(self) -> dict:
        return {"t_ns": self.t_ns, "from_ns": self.from_ns, "to_ns": self.t_ns, "dropped_messages": self.dropped_messages,
                "previous_log": self.previous_log, "reason": self.reason}


@dataclass(frozen=True)
class _Refused:
    """A refused command as logged: what arrived and why it was refused."""

    t_ns: int
    name: str
    payload: bytes
    reason: str

    def to_json(self) -> dict:
        return {"t_ns": self.t_ns, "key": CTL_PREFIX + (self.name or "*"), "payload": self.payload[:4096].decode("utf-8", "replace"), "reason": self.reason}
