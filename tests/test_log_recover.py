"""`hamletd log recover`: a log cut anywhere becomes a complete, indexed MCAP file holding every
whole message; a real daemon killed with SIGKILL (its whole process group, writer included)
leaves a log that, recovered, reaches to within 0.5 s of the kill."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from daemon_process import wait_listening
from hamletd.cli.main import main
from hamletd.telemetry.log_recover import recover
from hamletd.telemetry.mcap_log import McapLog

ROOT = Path(__file__).resolve().parent.parent
HAMLETD = [sys.executable, "-m", "hamletd"]
SCHEMA = ("t", b'{"type": "object"}')


def _write_log(path: Path, n: int, chunk_bytes: int = 4096, close: bool = False) -> list[tuple[int, bytes]]:
    """A run log as the writer process makes one, flushed (chunk closed) every 50 messages; left
    open-ended (no summary) unless ``close``."""
    log = McapLog(path, chunk_bytes=chunk_bytes, rotate_bytes=1 << 30, metadata={"hamletd.run": {"robot_id": "t"}})
    log.open()
    written = []
    for i in range(n):
        data = json.dumps({"t_ns": i * 1000, "pad": "x" * (i % 40)}).encode()
        log.write("state/a" if i % 3 else "raw/b", SCHEMA, i * 1000, i * 1000, data)
        written.append((i * 1000, data))
        if i % 50 == 49:
            log.flush()
    log.flush()
    if close:
        log.close()
    return written


def _read_indexed(path: Path) -> tuple[int, list[tuple[int, bytes]]]:
    """(message count in the summary, messages) through the standard indexed reader."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "no summary"
        messages = [(m.log_time, m.data) for _, _, m in reader.iter_messages(log_time_order=False)]
        assert bool(messages) == bool(summary.chunk_indexes), "messages without chunk index"
        if messages:  # the metadata precedes the first chunk
            assert "hamletd.run" in [m.name for m in reader.iter_metadata()]
        return summary.statistics.message_count, messages


def test_every_cut_keeps_the_whole_messages_before_it(tmp_path: Path) -> None:
    src = tmp_path / "run.mcap"
    written = _write_log(src, 600)
    full = src.read_bytes()
    previous = -1
    for cut in range(64, len(full), len(full) // 23):
        cut_file = tmp_path / "cut.mcap"
        cut_file.write_bytes(full[:cut])
        out = tmp_path / "out.mcap"
        report = recover(cut_file, out, chunk_bytes=1 << 16)
        count, messages = _read_indexed(out)
        assert count == report.messages == len(messages)
        assert messages == written[:len(messages)], f"cut at {cut}: not the logged prefix"
        assert report.cut_at is not None and report.cut_at <= cut and not report.complete
        assert len(messages) >= previous
        previous = len(messages)
    assert previous > 500  # the last cut lost less than the open chunk


def test_a_complete_log_is_copied_whole(tmp_path: Path) -> None:
    src = tmp_path / "run.mcap"
    written = _write_log(src, 120, close=True)
    out = tmp_path / "out.mcap"
    report = recover(src, out, chunk_bytes=1 << 16)
    assert report.complete and report.cut_at is None
    assert _read_indexed(out) == (120, written)


def test_a_damaged_chunk_is_skipped_and_reading_goes_on(tmp_path: Path) -> None:
    src = tmp_path / "run.mcap"
    written = _write_log(src, 300, chunk_bytes=1 << 20)  # one chunk per 50 messages
    chunks = []  # (offset, compressed size) of each chunk record
    with open(src, "rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        while True:
            offset = f.tell()
            try:
                record = next(records)
            except EndOfFile:  # open-ended: no footer
                break
            if isinstance(record, Chunk):
                chunks.append((offset, len(record.data)))
    assert len(chunks) == 6
    data = bytearray(src.read_bytes())
    offset, size = chunks[1]
    data[offset + 9 + 44 + size // 2] ^= 0xFF  # opcode and length (9), chunk fields (44), then the records
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    out = tmp_path / "out.mcap"
    report = recover(damaged, out, chunk_bytes=1 << 16)
    count, messages = _read_indexed(out)
    assert report.damaged_chunks == 1 and count == len(messages) == report.messages
    assert messages == written[:50] + written[100:]


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("hello")
    header_cut = tmp_path / "short.mcap"
    src = tmp_path / "run.mcap"
    _write_log(src, 10)
    header_cut.write_bytes(src.read_bytes()[:12])
    for args, text in (
        ([str(not_mcap), str(tmp_path / "o.mcap")], "not an MCAP file"),
        ([str(tmp_path / "missing.mcap"), str(tmp_path / "o.mcap")], "no such file"),
        ([str(tmp_path), str(tmp_path / "o.mcap")], "is a folder"),
        ([str(header_cut), str(tmp_path / "o.mcap")], "cut inside its header"),
        ([str(src), str(src)], "is the input file"),
        ([str(src), str(tmp_path)], "is a folder; name the file"),
        ([str(src), str(tmp_path / "nowhere" / "o.mcap")], "no such folder"),
    ):
        if text == "no such folder":  # refused by the argument parser, before anything is read
            with pytest.raises(SystemExit) as exc:
                main(["log", "recover", *args])
            assert exc.value.code == 2
        else:
            assert main(["log", "recover", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert text in err and "\n" not in err and "Traceback" not in err, err
    assert not (tmp_path / "o.mcap").exists()
    assert main(["log", "recover", str(src), str(tmp_path / "o.mcap")]) == 0
    assert "kept 10 messages on 2 channels" in capsys.readouterr().out


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _killed_daemon_loss_s(tmp_path: Path, run_s: float) -> tuple[float, int]:
    """Run ``hamletd --sim --realtime --log`` in its own process group, SIGKILL the whole group
    after ``run_s`` of published state, recover the log; (daemon time lost, messages kept).

    The daemon clock at the kill is measured from outside: its payloads' ``t_ns`` against this
    process's monotonic clock when they arrive over Zenoh. The realtime pacer never lets the
    simulated clock run ahead of the wall, so ``kill - min(arrival - t_ns)`` bounds it from above
    (up to the smallest delivery latency, about a millisecond)."""
    import zenoh

    port = _free_port()
    config = tmp_path / "hamletd.toml"
    config.write_text(f'[zenoh]\nlisten = ["tcp/127.0.0.1:{port}"]\n')
    log_file = tmp_path / "killed.mcap"
    offsets: list[int] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        arrival = time.monotonic_ns()
        with lock:
            offsets.append(arrival - json.loads(sample.payload.to_bytes())["t_ns"])

    daemon = subprocess.Popen(
        [*HAMLETD, "--config", str(config), "--sim", "--realtime", "--duration", "600", "--log", str(log_file)],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
    )
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    try:
        wait_listening(daemon, port)
        with zenoh.open(conf) as session:
            session.declare_subscriber("hamlet/sim/state/robot", on_sample)
            deadline = time.monotonic() + 60
            while not offsets and time.monotonic() < deadline and daemon.poll() is None:
                time.sleep(0.05)
            assert offsets, "no state/robot from the daemon"
            time.sleep(run_s)
            kill_ns = time.monotonic_ns()
            os.killpg(daemon.pid, signal.SIGKILL)
            daemon.wait(10)
    finally:
        if daemon.poll() is None:
            os.killpg(daemon.pid, signal.SIGKILL)
            daemon.wait(10)
        daemon.stderr.close()
    with lock:
        offset = min(offsets)
    out = tmp_path / "recovered.mcap"
    report = recover(log_file, out, chunk_bytes=512 * 1024)
    assert not report.complete, "the killed writer finished the file: it was not killed"
    count, messages = _read_indexed(out)
    assert count == report.messages
    last_log_time = max(t for t, _ in messages)
    return (kill_ns - offset - last_log_time) / 1e9, count


def test_a_daemon_killed_with_its_writer_loses_at_most_half_a_second(tmp_path: Path) -> None:
    loss_s, count = _killed_daemon_loss_s(tmp_path, run_s=3.0)
    print(f"SIGKILL of the process group: recovered {count} messages, {loss_s * 1000:.0f} ms of daemon time lost")
    assert count > 1000  # about 1300 messages a second of simulated time
    assert -0.005 < loss_s <= 0.5, f"lost {loss_s * 1000:.0f} ms before the kill"


def test_the_whole_messages_of_the_chunk_the_cut_goes_through_are_kept(tmp_path: Path) -> None:
    # One open chunk of ~1 MB (several zstd blocks), cut two thirds of the way through it: what
    # decodes of its compressed prefix is kept, record by record (SPEC: every whole message).
    src = tmp_path / "run.mcap"
    log = McapLog(src, chunk_bytes=4 << 20, rotate_bytes=1 << 30, metadata={"hamletd.run": {"robot_id": "t"}})
    log.open()
    rng = np.random.default_rng(0)
    written = []
    for i in range(1000):
        data = json.dumps({"t_ns": i * 1000, "noise": rng.bytes(600).hex()}).encode()
        log.write("state/a", SCHEMA, i * 1000, i * 1000, data)
        written.append((i * 1000, data))
    log.flush()
    full = src.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full[: int(len(full) * 0.67)])
    out = tmp_path / "out.mcap"
    report = recover(cut, out, chunk_bytes=1 << 16)
    count, messages = _read_indexed(out)
    assert report.salvaged == report.messages == count > 300
    assert messages == written[:count]
