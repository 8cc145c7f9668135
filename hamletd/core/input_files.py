"""Reading the files a user hands hamletd (config and calibration TOML, CSV, JSON, MCAP, ONNX, images).

Every way a file can be unusable before its own format is checked (missing, a folder, unreadable,
not UTF-8 text, not TOML or JSON) becomes one ``InputError`` line naming the file (SPEC: exit 2,
never a traceback). Text is UTF-8; a leading byte-order mark, which Windows editors write, is
dropped. ``error`` lets the config loader raise its ``ConfigError`` subclass instead.
"""

from __future__ import annotations

import csv
import io
import json
import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hamletd.core.errors import InputError

# Coordinates are in metres of a badminton hall (13.4 m court): anything further is a unit or typing
# mistake, never measurement noise. The tracker still gates the plausible outliers.
MAX_COORDINATE_M = 100.0


def require_file(path: str | Path, kind: str = "file", error: type[InputError] = InputError) -> Path:
    """``path`` as a Path once it is known to be a readable regular file (for files a library opens)."""
    path = Path(path)
    try:
        with path.open("rb"):
            pass
    except FileNotFoundError:
        raise error(f"{path}: no such {kind}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not path.is_file():  # a FIFO or a device would block or never end
        raise error(f"{path}: not a regular file")
    return path


def read_bytes(path: str | Path, kind: str = "file", error: type[InputError] = InputError) -> bytes:
    path = require_file(path, kind, error)
    try:
        return path.read_bytes()
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None


def decode_text(data: bytes, path: str | Path, error: type[InputError] = InputError) -> str:
    """UTF-8 text without a leading byte-order mark; the refusal says where the first bad byte is."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start}: {data[exc.start]:#04x}); save it as UTF-8") from None


def read_text(path: str | Path, kind: str = "file", error: type[InputError] = InputError) -> str:
    return decode_text(read_bytes(path, kind, error), path, error)


def read_toml(path: str | Path, kind: str = "file", error: type[InputError] = InputError) -> dict[str, Any]:
    return parse_toml(read_text(path, kind, error), path, error)


def parse_toml(text: str, path: str | Path, error: type[InputError] = InputError) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except (ValueError, RecursionError) as exc:  # an integer too long to convert, nesting too deep
        raise error(f"{path}: not valid TOML: {_first_line(exc)}") from None


def read_json(path: str | Path, kind: str = "file", error: type[InputError] = InputError) -> Any:
    text = read_text(path, kind, error)
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{path}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None
    except (ValueError, RecursionError) as exc:
        raise error(f"{path}: not valid JSON: {_first_line(exc)}") from None


def _refuse_constant(name: str) -> float:
    # NaN and Infinity are Python's extension, not JSON; no field of ours can take them.
    raise ValueError(f"{name} is not a JSON number")


@dataclass(frozen=True)
class CsvTable:
    """A CSV file with a header: its columns by (stripped, lower-case) name and its non-blank rows."""

    path: Path
    columns: dict[str, int]
    rows: list[tuple[int, list[str]]]  # (1-based line number, the header is line 1; fields)

    def text(self, fields: list[str], column: str) -> str:
        return fields[self.columns[column]].strip()

    def number(self, fields: list[str], line: int, column: str) -> float:
        """The cell as a finite number; InputError naming file, line and column if not."""
        text = self.text(fields, column)
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"{self.path}: line {line}: {column}: not a number: {text!r}") from None
        if not math.isfinite(value):
            raise InputError(f"{self.path}: line {line}: {column}: not a finite number: {text!r}")
        return value

    def coordinate(self, fields: list[str], line: int, column: str) -> float:
        """The cell as a world coordinate in metres: a finite number within ``MAX_COORDINATE_M``."""
        value = self.number(fields, line, column)
        if not plausible_coordinate(value):
            raise InputError(
                f"{self.path}: line {line}: {column}: {value:g} m is more than {MAX_COORDINATE_M:g} m from the court centre (metres expected)"
            )
        return value


def read_csv(path: str | Path, required: Sequence[str], header_hint: str) -> CsvTable:
    """Read a CSV whose header names at least the ``required`` columns (any order, more allowed);
    a row shorter than the header is refused, blank rows are skipped."""
    path = Path(path)
    try:
        rows = list(csv.reader(io.StringIO(read_text(path), newline="")))
    except csv.Error as exc:
        raise InputError(f"{path}: not valid CSV: {exc}") from None
    if not rows:
        raise InputError(f"{path}: empty file, expected the header {header_hint}")
    names = [h.strip().lower() for h in rows[0]]
    for i, name in enumerate(names):
        if name and name in names[:i]:
            raise InputError(f"{path}: line 1: column {name} given twice")
    missing = [c for c in required if c not in names]
    if missing:
        raise InputError(f"{path}: line 1: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} (header {header_hint})")
    body = []
    for line, fields in enumerate(rows[1:], start=2):
        if not fields or all(not cell.strip() for cell in fields):
            continue
        if len(fields) < len(names):
            raise InputError(f"{path}: line {line}: expected {len(names)} fields, got {len(fields)}")
        body.append((line, fields))
    return CsvTable(path, {name: i for i, name in enumerate(names) if name}, body)


def finite_number(value: object) -> bool:
    """A JSON number (not a bool) that is a finite float: an integer too large for a float, which
    json.loads accepts, is not (math.isfinite would raise OverflowError on it)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def plausible_coordinate(value: float) -> bool:
    """A finite coordinate within ``MAX_COORDINATE_M`` of the court centre."""
    return math.isfinite(value) and abs(value) <= MAX_COORDINATE_M


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0][:160] if text else type(exc).__name__
