"""Serving-machine scenario files (SPEC) and the serve requests made from them.

A scenarios file is a JSON list of {"name": str, "position": [x, y, z], "velocity": [vx, vy, vz],
"aero_length_m": float (optional), "jitter": bool (optional, default true), "shot": str (optional:
clear, drop, drive, smash, lift, net, serve; default "serve")}: where and how the machine launches
the shuttle, world frame, and what kind of shot that launch stands for (outcomes carry it). Every defect is one ``InputError`` naming the file and
the item (index and name) and field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hamletd.core.errors import InputError
from hamletd.core.input_files import finite_number, read_json

_FIELDS = {"name", "position", "velocity", "aero_length_m", "jitter", "shot"}
SHOT_TYPES = ("clear", "drop", "drive", "smash", "lift", "net", "serve")
DEFAULT_SHOT = "serve"
# Sanity bounds: a machine stands on the opponent's side of the hall and launches below ~150 m/s.
_MAX_X, _MAX_ABS_Y, _MAX_Z = 10.0, 5.0, 4.0
_MAX_SPEED = 150.0
_AERO_LENGTH_RANGE = (1.0, 20.0)


@dataclass(frozen=True)
class Scenario:
    name: str
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    aero_length_m: float | None = None  # None: the config's sim.aero_length_m
    jitter: bool = True
    shot: str = DEFAULT_SHOT


@dataclass(frozen=True)
class ServeRequest:
    """One launch for the world: a scenario's launch for one trial (the trial seeds its jitter)."""

    scenario: str
    trial: int
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    aero_length_m: float | None
    jitter: bool
    shot: str = DEFAULT_SHOT

    @classmethod
    def from_scenario(cls, scenario: Scenario, trial: int) -> "ServeRequest":
        return cls(scenario.name, trial, scenario.position, scenario.velocity, scenario.aero_length_m, scenario.jitter, scenario.shot)


def plan_serves(scenarios: list[Scenario], trials: int) -> list[ServeRequest]:
    """``trials`` rounds through every scenario in file order (trial index = round)."""
    return [ServeRequest.from_scenario(s, trial) for trial in range(trials) for s in scenarios]


def _triple(item: dict, key: str, where: str) -> tuple[float, float, float]:
    value = item[key]
    if not isinstance(value, list) or len(value) != 3 or not all(finite_number(v) for v in value):
        raise InputError(f"{where}: {key}: expected a list of 3 finite numbers (got {value!r})")
    return float(value[0]), float(value[1]), float(value[2])


def _scenario(item: Any, index: int, path: Path) -> Scenario:
    where = f"{path}: item {index}"
    if not isinstance(item, dict):
        raise InputError(f"{where}: expected an object with name, position, velocity (got {type(item).__name__})")
    name = item.get("name")
    if isinstance(name, str) and name.strip():
        where = f"{path}: item {index} ({name})"
    unknown = sorted(set(item) - _FIELDS)
    if unknown:
        raise InputError(f"{where}: {unknown[0]}: unknown field (known: {', '.join(sorted(_FIELDS))})")
    for key in ("name", "position", "velocity"):
        if key not in item:
            raise InputError(f"{where}: {key}: missing")
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{where}: name: expected a non-empty string (got {name!r})")
    position = _triple(item, "position", where)
    velocity = _triple(item, "velocity", where)
    x, y, z = position
    if not (0.0 < x <= _MAX_X):
        raise InputError(f"{where}: position: the machine stands on the opponent's half, 0 < x <= {_MAX_X} (got x = {x})")
    if abs(y) > _MAX_ABS_Y or not (0.0 < z <= _MAX_Z):
        raise InputError(f"{where}: position: expected |y| <= {_MAX_ABS_Y} and 0 < z <= {_MAX_Z} (got {list(position)})")
    speed = math.sqrt(sum(v * v for v in velocity))
    if not (0.0 < speed <= _MAX_SPEED):
        raise InputError(f"{where}: velocity: speed must be in (0, {_MAX_SPEED}] m/s (got {speed:.3g})")
    aero = item.get("aero_length_m")
    if aero is not None:
        lo, hi = _AERO_LENGTH_RANGE
        if not finite_number(aero) or not (lo <= aero <= hi):
            raise InputError(f"{where}: aero_length_m: expected a number in [{lo}, {hi}] m (got {aero!r})")
        aero = float(aero)
    jitter = item.get("jitter", True)
    if not isinstance(jitter, bool):
        raise InputError(f"{where}: jitter: expected true or false (got {jitter!r})")
    shot = item.get("shot", DEFAULT_SHOT)
    if shot not in SHOT_TYPES:
        raise InputError(f"{where}: shot: expected one of {', '.join(SHOT_TYPES)} (got {shot!r})")
    return Scenario(name.strip(), position, velocity, aero, jitter, shot)


def load_scenarios(path: str | Path) -> list[Scenario]:
    """Read and check a scenarios file."""
    path = Path(path)
    doc = read_json(path, "scenarios file")
    if not isinstance(doc, list):
        raise InputError(f"{path}: expected a JSON list of scenarios (got {type(doc).__name__})")
    if not doc:
        raise InputError(f"{path}: the list of scenarios is empty")
    scenarios = [_scenario(item, i, path) for i, item in enumerate(doc)]
    seen: dict[str, int] = {}
    for i, s in enumerate(scenarios):
        if s.name in seen:
            raise InputError(f"{path}: item {i} ({s.name}): name: already used by item {seen[s.name]}")
        seen[s.name] = i
    return scenarios
