"""`hamletd log recover`: a log cut short, rewritten as a complete MCAP file.

A run killed with its writer (power loss, SIGKILL of the process group) leaves a file without
summary or footer, often cut inside its last chunk. Recovery reads it as a stream, record by
record (no index needed), and writes every whole record again through mcap's Writer: the
header's profile, schemas, channels, metadata, attachments and every message of every intact
chunk, in file order, into a new chunked, indexed file with a summary. A chunk that is whole
but fails its CRC or decompression is skipped and counted (its framing is intact, so reading
goes on after it); a record cut by the end of the file, or framing that makes no sense, ends
the reading there: after it nothing can be found reliably. A chunk cut by the end of the file
(the writer's open chunk when it died) still holds whole messages: its compressed prefix is
decoded as far as it goes and every whole record in it is kept (SPEC: every whole message IN
holds).

``merge`` writes several logs one after the other into one file the same way (a run whose
writer was restarted: the hub merges its parts when it closes).
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import lz4.frame
import zstandard
from mcap.exceptions import EndOfFile
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from hamletd import __version__
from hamletd.core.errors import InputError
from hamletd.core.input_files import require_file
from hamletd.telemetry.mcap_read import DAMAGE, MCAP_MAGIC


@dataclass
class RecoveryReport:
    messages: int = 0
    channels: int = 0
    damaged_chunks: int = 0  # whole chunks whose content failed its CRC or decompression
    orphans: int = 0  # messages of a channel whose record was lost
    complete: bool = False  # IN had its footer: nothing was cut
    cut_at: int | None = None  # byte offset of the record the reading stopped at
    salvaged: int = 0  # messages kept from the chunk the cut went through
    size: int = 0

    def line(self, out: Path) -> str:
        text = f"{out}: kept {self.messages} messages on {self.channels} channels"
        if self.complete:
            return text + " (the input was complete)"
        extra = [f"input cut at byte {self.cut_at} of {self.size}" + (
            f": {self.salvaged} whole messages kept from the chunk cut there" if self.salvaged else ": the record there is dropped")]
        if self.damaged_chunks:
            extra.append(f"{self.damaged_chunks} damaged chunks skipped")
        if self.orphans:
            extra.append(f"{self.orphans} messages without their channel dropped")
        return f"{text} ({'; '.join(extra)})"


def recover(src: Path, dst: Path, chunk_bytes: int) -> RecoveryReport:
    """Rewrite ``src`` into ``dst`` (written beside it under a temporary name, then renamed, so a
    failure never leaves a half-written ``dst``). Raises InputError for what the user can fix."""
    _check_input(src)
    if dst.exists() and dst.resolve() == src.resolve():
        raise InputError(f"{dst}: is the input file; recover into another file")
    if dst.is_dir():
        raise InputError(f"{dst}: is a folder; name the file to write")
    if not dst.parent.is_dir():
        raise InputError(f"{dst}: no such folder: {dst.parent}")
    tmp = dst.with_name(f".{dst.name}.recovering")
    try:
        with open(src, "rb") as fin, open(tmp, "wb") as fout:
            report = _copy(fin, fout, chunk_bytes)
            report.size = os.fstat(fin.fileno()).st_size
        os.replace(tmp, dst)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(f"{exc.filename or dst}: {exc.strerror}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return report


def _check_input(src: Path) -> None:
    require_file(src)
    with open(src, "rb") as f:
        magic = f.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        raise InputError(f"{src}: not an MCAP file")


def merge(parts: list[Path], dst: Path, chunk_bytes: int) -> RecoveryReport:
    """``parts`` (each complete or cut) one after the other into ``dst``, one schema and channel
    per (name or topic, encoding) across them; written under a temporary name, then renamed."""
    for part in parts:
        _check_input(part)
    tmp = dst.with_name(f".{dst.name}.merging")
    total = RecoveryReport(complete=True)
    try:
        with open(tmp, "wb") as fout:
            out = _Output(fout, chunk_bytes)
            for part in parts:
                with open(part, "rb") as fin:
                    report = out.copy(fin)
                total.messages += report.messages
                total.damaged_chunks += report.damaged_chunks
                total.orphans += report.orphans
                total.salvaged += report.salvaged
                total.complete = total.complete and report.complete
                total.size += part.stat().st_size
            total.channels = out.finish()
        os.replace(tmp, dst)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return total


def _copy(fin: IO[bytes], fout: IO[bytes], chunk_bytes: int) -> RecoveryReport:
    out = _Output(fout, chunk_bytes)
    report = out.copy(fin)
    report.channels = out.finish()
    return report


class _Output:
    """One output file that the records of one or more input logs are copied into."""

    def __init__(self, fout: IO[bytes], chunk_bytes: int) -> None:
        self._fout, self._chunk_bytes = fout, chunk_bytes
        self.writer: Writer | None = None
        self._schema_keys: dict[tuple, int] = {}  # (name, encoding, data) -> id in OUT
        self._channel_keys: dict[tuple, int] = {}  # (topic, encoding, schema id in OUT) -> id in OUT
        self._schemas: dict[int, int] = {}  # id in the input being copied -> id in OUT
        self._channels: dict[int, int] = {}

    def copy(self, fin: IO[bytes]) -> RecoveryReport:
        report = RecoveryReport()
        self._schemas, self._channels = {0: 0}, {}  # ids are per input file
        name = getattr(fin, "name", "input")
        started = False
        records = StreamReader(fin, emit_chunks=True, validate_crcs=True).records
        position = fin.tell()
        try:
            for record in records:
                if isinstance(record, Header):
                    started = True
                    if self.writer is None:
                        self.writer = Writer(self._fout, chunk_size=self._chunk_bytes, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
                        self.writer.start(profile=record.profile, library=f"{record.library}; recovered by hamletd {__version__}")
                elif not started:
                    raise InputError(f"{name}: not an MCAP file (no header record)")
                elif isinstance(record, (DataEnd, Footer)):
                    report.complete = True
                    break  # the summary that follows is rebuilt by the writer
                elif isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except DAMAGE:
                        report.damaged_chunks += 1
                        inner = []
                    for r in inner:
                        self._write(r, report)
                else:
                    self._write(record, report)
                position = fin.tell()
        except DAMAGE:
            report.cut_at = position
            if started:
                before = report.messages
                for r in _whole_records_of_cut_chunk(fin, position):
                    self._write(r, report)
                report.salvaged = report.messages - before
        if not started:
            raise InputError(f"{name}: not an MCAP file (cut inside its header)")
        return report

    def finish(self) -> int:
        assert self.writer is not None
        self.writer.finish()
        return len(self._channel_keys)

    def _write(self, record: object, report: RecoveryReport) -> None:
        writer = self.writer
        assert writer is not None
        if isinstance(record, Message):
            channel = self._channels.get(record.channel_id)
            if channel is None:
                report.orphans += 1
                return
            writer.add_message(channel, log_time=record.log_time, data=record.data, publish_time=record.publish_time,
                               sequence=record.sequence)
            report.messages += 1
        elif isinstance(record, Schema):
            if record.id not in self._schemas:
                key = (record.name, record.encoding, bytes(record.data))
                if key not in self._schema_keys:
                    self._schema_keys[key] = writer.register_schema(record.name, record.encoding, record.data)
                self._schemas[record.id] = self._schema_keys[key]
        elif isinstance(record, Channel):
            # A channel whose schema record was lost is kept without schema rather than dropped.
            if record.id not in self._channels:
                key = (record.topic, record.message_encoding, self._schemas.get(record.schema_id, 0))
                if key not in self._channel_keys:
                    self._channel_keys[key] = writer.register_channel(record.topic, record.message_encoding, key[2], dict(record.metadata))
                self._channels[record.id] = self._channel_keys[key]
        elif isinstance(record, Metadata):
            writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)
        # Message indexes, chunk indexes, statistics and summary offsets are rebuilt by the writer.


_CHUNK_OPCODE = 0x06
_CHUNK_FIXED = 8 + 8 + 8 + 4  # message start and end time, uncompressed size and CRC


def _whole_records_of_cut_chunk(fin: IO[bytes], position: int) -> list:
    """The whole records inside a chunk record that the end of the file cut (none when the record
    at ``position`` is something else or its prefix decodes to nothing)."""
    fin.seek(position)
    raw = fin.read()
    if len(raw) < 9 + _CHUNK_FIXED + 4 or raw[0] != _CHUNK_OPCODE:
        return []
    body = memoryview(raw)[9:]
    (name_len,) = struct.unpack_from("<I", body, _CHUNK_FIXED)
    start = _CHUNK_FIXED + 4 + name_len + 8
    if len(body) <= start:
        return []
    try:
        compression = bytes(body[_CHUNK_FIXED + 4:_CHUNK_FIXED + 4 + name_len]).decode()
        data = bytes(body[start:])
        if compression == "zstd":
            prefix = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        elif compression == "lz4":
            prefix = lz4.frame.LZ4FrameDecompressor().decompress(data)
        elif compression == "":
            prefix = data
        else:
            return []
    except (*DAMAGE, RuntimeError):
        return []
    records: list = []
    try:
        for record in StreamReader(io.BytesIO(prefix), skip_magic=True).records:
            records.append(record)
    except (*DAMAGE, EndOfFile):
        pass  # the record the cut went through
    return records
