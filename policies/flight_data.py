"""The flight dataset the arm policy trains on: launch states the serving machine can replay.

Format: JSON lines, one flight per line:
``{"name", "position": [x, y, z], "velocity": [vx, vy, vz], "aero_length_m", "landing": [x, y],
"source", "raw": int, "split": "train" | "test"}``. ``raw`` names the recorded flight an augmented
one was made from; the split is by raw flight, so no test flight is a transform of a training one.

Raw flights come from MCAP run logs (``mcap_flights.py``: a real robot's or a simulated run's
detections re-triangulated and fitted by the daemon's perception) or, until real logs exist, from
the simulator: serving-machine launches over the whole court (``serve_distribution``) and the
simulated opponent's rally shots (``sim_backend.opponent``). The paper's augmentation then makes
``copies`` flights of each raw one by translation (the launch moved so its landing point stays on
the robot's half) and left-right flipping (y -> -y, every other copy: landing points even over both
halves). The paper's 10,000 = 9,000 for training + 1,000 held-out test come from 1,000 raw
flights x 10 copies with a 10% raw test share.

    python -m policies.flight_data build --out FILE.jsonl [--raw N] [--copies K] [--seed S] [--mcap LOG ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from hamletd.core.court import HALF_LENGTH, HALF_WIDTH_SINGLES
from hamletd.core.errors import InputError
from hamletd.core.input_files import finite_number, read_text
from hamletd.perception.flight_events import landing
from policies.serve_distribution import random_serves
from sim_backend.opponent import SHOT_TYPES, Opponent

SPLITS = ("train", "test")
SHOTS = ("serve", *SHOT_TYPES)
_LANDING_DT = 0.005
_LANDING_HORIZON_S = 15.0  # every flight here is down well before
# Landing points of augmented flights stay this far inside the robot's half (x in the half's
# depth range, |y| inside the singles sidelines): the robot's reachable court.
_LAND_X = (-HALF_LENGTH + 0.4, -1.6)
_LAND_Y = HALF_WIDTH_SINGLES - 0.2
# The serving machine stands on the opponent's half (sim_backend.scenarios' bounds).
_LAUNCH_X = (0.3, 9.5)
_LAUNCH_ABS_Y = 4.8


@dataclass(frozen=True)
class Flight:
    name: str
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    aero_length_m: float
    landing: tuple[float, float]
    source: str
    raw: int
    split: str = "train"
    shot: str = "serve"  # SPEC's shot types: serve for the serving machine, the opponent's kind else

    def to_json(self) -> dict:
        d = asdict(self)
        d["position"], d["velocity"], d["landing"] = list(self.position), list(self.velocity), list(self.landing)
        return d

    def scenario(self) -> dict:
        """The SPEC scenario object that replays this launch."""
        return {"name": self.name, "position": list(self.position), "velocity": list(self.velocity),
                "aero_length_m": self.aero_length_m, "shot": self.shot}


def landing_of(position, velocity, aero_length_m: float) -> tuple[float, float] | None:
    """Where the drag-law flight from this launch first reaches the floor (None: not in 15 s)."""
    contact = landing(np.array([*position, *velocity], dtype=float), aero_length_m, _LANDING_DT, _LANDING_HORIZON_S)
    if contact is None or contact.t <= 0.0:
        return None
    return float(contact.state[0]), float(contact.state[1])


def make_flight(name: str, position, velocity, aero_length_m: float, source: str, raw: int, shot: str = "serve") -> Flight | None:
    landing = landing_of(position, velocity, aero_length_m)
    if landing is None:
        return None
    r = lambda v: tuple(round(float(c), 4) for c in v)  # noqa: E731
    return Flight(name, r(position), r(velocity), round(float(aero_length_m), 4), r(landing), source, raw, shot=shot)


def simulated_raw_flights(n: int, seed: int, hit_height_m: float) -> list[Flight]:
    """Half serving-machine launches, half the simulated opponent's rally shots."""
    rng = np.random.default_rng(seed)
    flights: list[Flight] = []
    for i, s in enumerate(random_serves(n - n // 2, seed, hit_height_m)):
        f = make_flight(f"serve-{i:04d}", s["position"], s["velocity"], s["aero_length_m"], "sim-serve", len(flights))
        if f is not None:
            flights.append(f)
    opponent = Opponent(seed)
    shot = 0
    while len(flights) < n:
        position = (float(rng.uniform(1.5, 6.0)), float(rng.uniform(-2.5, 2.5)), float(rng.uniform(0.8, 2.6)))
        aero = float(rng.uniform(3.9, 5.5))
        shot += 1
        stroke = opponent.shot(position, aero, rally=0, shot=shot)  # its kind drawn from the rally mix
        f = make_flight(f"{stroke.kind}-{shot:04d}", position, stroke.velocity, aero, "sim-rally", len(flights), shot=stroke.kind)
        if f is not None and f.landing[0] < 0.0:
            flights.append(f)
    return flights


def augment(raw: Flight, copies: int, rng: np.random.Generator) -> list[Flight]:
    """``copies`` translated flights, every other one also flipped left-right; raw landings off the
    robot's reachable court are moved onto it."""
    out: list[Flight] = []
    attempts = 0
    while len(out) < copies and attempts < 50 * copies:
        attempts += 1
        flip = len(out) % 2 == 1
        sign = -1.0 if flip else 1.0
        lx, ly = raw.landing[0], sign * raw.landing[1]
        tx, ty = float(rng.uniform(*_LAND_X)), float(rng.uniform(-_LAND_Y, _LAND_Y))
        dx, dy = tx - lx, ty - ly
        px, py, pz = raw.position[0] + dx, sign * raw.position[1] + dy, raw.position[2]
        if not (_LAUNCH_X[0] <= px <= _LAUNCH_X[1] and abs(py) <= _LAUNCH_ABS_Y):
            continue
        vx, vy, vz = raw.velocity
        out.append(replace(
            raw,
            name=f"{raw.name}-a{len(out)}{'f' if flip else ''}",
            position=(round(px, 4), round(py, 4), pz),
            velocity=(vx, round(sign * vy, 4), vz),
            landing=(round(tx, 4), round(ty, 4)),
        ))
    return out


def build_dataset(raw: list[Flight], copies: int, test_share: float, seed: int) -> list[Flight]:
    """Augmented flights, split by raw flight (the held-out raw flights' copies are the test set)."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(raw))
    n_test = int(round(test_share * len(raw)))
    test = set(int(i) for i in order[:n_test])
    flights: list[Flight] = []
    for i, flight in enumerate(raw):
        split = "test" if i in test else "train"
        flights.extend(replace(f, split=split) for f in augment(flight, copies, rng))
    return flights


def save(path: str | Path, flights: list[Flight]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(f.to_json()) + "\n" for f in flights))
    return path


def _triple(value, where: str, key: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(finite_number(v) for v in value):
        raise InputError(f"{where}: {key}: expected a list of finite numbers (got {value!r})")
    return tuple(float(v) for v in value)


def load(path: str | Path, split: str | None = None) -> list[Flight]:
    """The flights of a dataset file (of one split); every defect is one line naming the line."""
    text = read_text(path, "flight dataset")
    flights: list[Flight] = []
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}: line {n}"
        try:
            d = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}: not JSON ({exc.msg})") from None
        if not isinstance(d, dict):
            raise InputError(f"{where}: expected a JSON object")
        missing = [k for k in ("name", "position", "velocity", "aero_length_m", "landing", "source", "raw", "split") if k not in d]
        if missing:
            raise InputError(f"{where}: {missing[0]}: missing")
        if d["split"] not in SPLITS:
            raise InputError(f"{where}: split: expected train or test (got {d['split']!r})")
        pos, vel, land = _triple(d["position"], where, "position"), _triple(d["velocity"], where, "velocity"), _triple(d["landing"], where, "landing")
        if len(pos) != 3 or len(vel) != 3 or len(land) != 2:
            raise InputError(f"{where}: position and velocity need 3 numbers, landing 2")
        aero = d["aero_length_m"]
        if not isinstance(aero, (int, float)) or not 1.0 <= aero <= 20.0:
            raise InputError(f"{where}: aero_length_m: expected a number in [1, 20] (got {aero!r})")
        shot = d.get("shot", "serve")
        if shot not in SHOTS:
            raise InputError(f"{where}: shot: expected one of {', '.join(SHOTS)} (got {shot!r})")
        flights.append(Flight(str(d["name"]), pos, vel, float(aero), land, str(d["source"]), int(d["raw"]), d["split"], shot))  # type: ignore[arg-type]
    if split is not None:
        flights = [f for f in flights if f.split == split]
    if not flights:
        raise InputError(f"{path}: no flights" + (f" in the {split} split" if split else ""))
    return flights


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m policies.flight_data", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="raw flights (MCAP logs, else simulated) -> augmented train/test dataset")
    b.add_argument("--out", required=True)
    b.add_argument("--raw", type=int, default=1000, help="simulated raw flights (without --mcap)")
    b.add_argument("--copies", type=int, default=10, help="augmented flights per raw flight")
    b.add_argument("--test-share", type=float, default=0.1)
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--hit-height", type=float, default=0.9, help="simulated serves come down through this height")
    b.add_argument("--mcap", nargs="*", default=[], help="run logs to import the raw flights from")
    args = parser.parse_args(argv)
    try:
        if args.mcap:
            from policies.mcap_flights import import_flights

            raw = [f for path in args.mcap for f in import_flights(path)]
            raw = [replace(f, raw=i) for i, f in enumerate(raw)]
        else:
            raw = simulated_raw_flights(args.raw, args.seed, args.hit_height)
        flights = build_dataset(raw, args.copies, args.test_share, args.seed)
    except InputError as exc:
        print(f"flight_data: {exc}", file=sys.stderr)
        return 2
    save(args.out, flights)
    n_train = sum(f.split == "train" for f in flights)
    print(f"wrote {args.out}: {len(raw)} raw flights -> {n_train} train + {len(flights) - n_train} test")
    return 0


if __name__ == "__main__":
    sys.exit(main())
