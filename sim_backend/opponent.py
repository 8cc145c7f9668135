"""A simulated human opponent for rallies (SPEC `bench rally`).

It plays the shot types of a mix (``OpponentMix``) toward the robot's half and stands on its own
half like a player: from its base it reacts to the robot's stroke after a human reaction time, runs
at a footwork speed to where the robot's return can be struck, and recovers toward its base after
its own stroke. Where it strikes depends on the shot (``SHAPES``): overhead (clear, drop, smash),
beside the body (drive), low (lift, net): the earliest point of the return, in the shot's height
band, that it can reach in time. A shot type it cannot reach this time gives way to the others of
the mix that it can (their weights renormalised); a return it cannot reach at all is a winner.

It aims at open court: in the shot type's usual depth, the corner of the robot's singles court
farthest from the robot, two standard deviations of its own lateral error inside the sideline. The
launch (elevation from the shot's shape, speed by bisection on the range) comes from the
simulator's nominal nose-first flight (``ShuttleForces``), raised until it clears the net. Then the
stroke's execution error (direction and speed) is applied: a shot can go out or into the net, the
opponent's errors, at the rate its error spread gives. The stroke turns the shuttle over like any
racket stroke, so its shots land a little short of the aim, as a human's do. Every draw comes from a
generator seeded by (seed, rally, shot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple, Sequence

import numpy as np

from hamletd.core.court import HALF_LENGTH, HALF_WIDTH_SINGLES, net_height
from hamletd.core.flight_numerics import rk4_step_point
from sim_backend.shuttle import ShuttleForces

SHOT_TYPES = ("clear", "drop", "drive", "smash", "lift", "net")
# SPEC's default mix.
DEFAULT_MIX = {"clear": 0.3, "drop": 0.2, "lift": 0.15, "drive": 0.15, "net": 0.1, "smash": 0.1}
SERVE_TYPES = ("lift", "net")  # a high serve is a lift, a short serve a net shot (underhand, BWF)

# Strike height bands (m) of a ~1.8 m player: overhead up to the racket's reach above the head
# (standing ~2.6 m, a small jump more), beside the body from the hip to the head, low from a lunge.
OVERHEAD = (2.0, 2.8)
SIDE = (0.9, 2.0)
LOW = (0.2, 0.9)


@dataclass(frozen=True)
class ShotShape:
    """Where a shot type is struck and how it flies: its strike height bands (preferred first), its
    usual depth past the net on the robot's half (m), its launch elevation (deg), the fastest a
    player launches it (m/s) and the least it clears the net by (m). Ranges from the benchmark's
    shot kinds (``incoming_flights._LAUNCH``) and the court's zones (BWF: short service line 1.98 m,
    baseline 6.70 m)."""

    bands: tuple[tuple[float, float], ...]
    depth: tuple[float, float]
    elevation_deg: tuple[float, float]
    max_speed: float
    net_clearance: float


SHAPES = {
    "clear": ShotShape((OVERHEAD, SIDE), (5.2, 6.1), (35.0, 55.0), 60.0, 0.5),
    "drop": ShotShape((OVERHEAD, SIDE), (1.2, 2.4), (-10.0, 15.0), 25.0, 0.5),
    "drive": ShotShape((SIDE,), (3.8, 5.8), (-4.0, 10.0), 40.0, 0.1),
    "smash": ShotShape((OVERHEAD,), (2.8, 5.2), (-25.0, -5.0), 60.0, 0.1),
    "lift": ShotShape((LOW,), (5.2, 6.1), (45.0, 70.0), 50.0, 0.5),
    "net": ShotShape((LOW,), (0.6, 1.8), (20.0, 60.0), 25.0, 0.4),
}


@dataclass(frozen=True)
class PlayerSkill:
    """The opponent's human limits (``Opponent(skill=...)`` to change them).

    reaction_s: simple visual reaction times of trained badminton players lie around 150-250 ms
    (Bańkosz, Nawara & Ociepa, Trends in Sport Sciences 20(1):54-61, 2013; Yüksel & Tosun Tunç,
    Sports 6(1):20, 2018); each stroke of the robot draws one uniformly in this range.
    footwork_mps: a player covers the ~3 m from base to a corner (Badminton England: moves of
    "normally up to 3 metres") in about a second of split step, run and lunge: 3 m/s on average.
    reach_m: racket head from the body centre with a lunge step (arm ~0.7 m, racket 0.68 m).
    direction_sigma_deg, length_sigma: the execution error of a stroke, from elite smashes: an impact
    within one standard deviation of the mean spot on the strings turns the shuttle up to 2.9 deg
    and costs up to 5.3% of its speed ("Effect of racket-shuttlecock impact location on shot
    outcome for badminton smashes by elite players", J. Sports Sci. 38(21):2471-2478, 2020); we take
    them as one-sigma errors of the direction and of the shot's length (the range taken as
    proportional to the speed, an upper bound for drag-limited flights).
    base: where the player waits, the middle of its half (the robot's home mirrored, nearer the net).
    """

    reaction_s: tuple[float, float] = (0.15, 0.25)
    footwork_mps: float = 3.0
    reach_m: float = 1.0
    direction_sigma_deg: float = 2.9
    length_sigma: float = 0.053
    base: tuple[float, float] = (3.3, 0.0)


class OpponentMix:
    """The shot mix: weights per shot type, normalised (SPEC --opponent-mix)."""

    def __init__(self, weights: dict[str, float]) -> None:
        unknown = sorted(set(weights) - set(SHOT_TYPES))
        if unknown:
            raise ValueError(f"unknown shot type {unknown[0]!r} (known: {', '.join(SHOT_TYPES)})")
        for name, w in weights.items():
            if not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 0.0):
                raise ValueError(f"{name}: weight must be a finite number >= 0 (got {w!r})")
        total = float(sum(weights.values()))
        if total <= 0.0:
            raise ValueError("the weights must not all be 0")
        self.weights = {name: float(weights.get(name, 0.0)) / total for name in SHOT_TYPES}

    @classmethod
    def parse(cls, text: str) -> "OpponentMix":
        """``clear=0.3,drop=0.2,...``: shot types left out weigh 0. ValueError (one line) on bad input."""
        weights: dict[str, float] = {}
        for item in text.split(","):
            name, eq, value = item.strip().partition("=")
            name = name.strip()
            if not eq or not name:
                raise ValueError(f"expected NAME=WEIGHT items separated by commas (got {item.strip()!r})")
            if name in weights:
                raise ValueError(f"{name}: given twice")
            if name not in SHOT_TYPES:
                raise ValueError(f"unknown shot type {name!r} (known: {', '.join(SHOT_TYPES)})")
            try:
                weights[name] = float(value)
            except ValueError:
                raise ValueError(f"{name}: weight must be a number (got {value.strip()!r})") from None
        return cls(weights)

    def draw(self, rng: np.random.Generator, among: Sequence[str] = SHOT_TYPES) -> str | None:
        """A shot type from the mix restricted to ``among`` (None when none of them weighs anything)."""
        names = [n for n in SHOT_TYPES if n in among and self.weights[n] > 0.0]
        if not names:
            return None
        p = np.array([self.weights[n] for n in names])
        return names[int(rng.choice(len(names), p=p / p.sum()))]


@dataclass(frozen=True)
class Strike:
    """Where and when (hall time, s) the opponent will strike the robot's return, and with what."""

    t: float
    kind: str
    position: tuple[float, float, float]
    stance: tuple[float, float]  # where the player stands then


class ReturnSample(NamedTuple):
    t: float  # hall time (s)
    x: float
    y: float
    z: float


class Shot(NamedTuple):
    """A stroke of the opponent: the shuttle's new velocity, what it aimed at, and the type."""

    velocity: tuple[float, float, float]
    aim: tuple[float, float]
    kind: str


_AIM_DT = 4e-3  # RK4 step of the aiming integration: mm-accurate at these speeds (L / v >= 0.08 s)
_AIM_TOLERANCE_M = 0.02
_ELEVATION_STEP_DEG = 3.0  # the other elevations tried when the shape's own misses the net or the length
_MIN_ELEVATION_DEG = -30.0
_MAX_ELEVATION_DEG = 75.0
_BEHIND_BASELINE_M = 0.8  # a player may stand this far behind its baseline to strike
_FRONT_M = 0.3  # and strike no closer to the net than this (no reaching over)
# The server stands ~1 m behind the short service line beside the centre line, strikes below 1.15 m.
_SLOPE_STEP = 0.02  # relative speed step of the range's slope
_MAX_SPEED_CHANGE = 0.5  # near the aerodynamic wall the slope vanishes: the error stays a mis-hit
_SERVE_X = 3.0
_SERVE_Y = 0.4
_SERVE_Z = 1.0


def _fly(x: float, y: float, z: float, azimuth: float, elevation: float, speed: float,
         aero_length: float) -> tuple[float, float | None]:
    """The nominal launch's horizontal range to the floor and its height over the net (x = 0, None
    if it never gets there), the true shuttle nose first."""
    c = math.cos(elevation)
    s = (x, y, z, speed * c * math.cos(azimuth), speed * c * math.sin(azimuth), speed * math.sin(elevation))
    acceleration = ShuttleForces(aero_length).acceleration
    over: float | None = None
    for _ in range(5_000):
        prev, s = s, rk4_step_point(acceleration, 0.0, s, _AIM_DT)
        if over is None and (prev[0] > 0.0) != (s[0] > 0.0):
            u = prev[0] / (prev[0] - s[0])
            z_net = prev[2] + u * (s[2] - prev[2])
            over = z_net - net_height(prev[1] + u * (s[1] - prev[1]))
        if s[2] <= 0.0:
            u = prev[2] / (prev[2] - s[2])
            return math.hypot(prev[0] + u * (s[0] - prev[0]) - x, prev[1] + u * (s[1] - prev[1]) - y), over
    return math.inf, over


def launch_toward(position: Sequence[float], target: Sequence[float], aero_length: float, shape: ShotShape,
                  elevation_deg: float) -> tuple[float, float, float]:
    """(speed, azimuth, elevation) of the nominal flight from ``position`` landing at ``target`` and
    clearing the net by the shape's margin within its top speed: at the elevation given, else at the
    nearest one that does (higher over the net, flatter for length). If none does, the longest
    reaching at the top speed (the shot falls short: an error)."""
    x, y, z = (float(v) for v in position)
    tx, ty = float(target[0]), float(target[1])
    azimuth = math.atan2(ty - y, tx - x)
    distance = math.hypot(tx - x, ty - y)
    tries = [elevation_deg] + sorted(
        (e for e in np.arange(_MIN_ELEVATION_DEG, _MAX_ELEVATION_DEG + 1e-9, _ELEVATION_STEP_DEG) if e != elevation_deg),
        key=lambda e: abs(e - elevation_deg),
    )
    longest = (-math.inf, 0.0)
    for e in tries:
        elevation = math.radians(float(e))
        reach, _ = _fly(x, y, z, azimuth, elevation, shape.max_speed, aero_length)
        longest = max(longest, (reach, elevation))
        if reach < distance:
            continue
        slow, fast = 0.0, shape.max_speed
        while fast - slow > 1e-3:
            mid = 0.5 * (slow + fast)
            reach, _ = _fly(x, y, z, azimuth, elevation, mid, aero_length)
            if abs(reach - distance) < _AIM_TOLERANCE_M:
                slow = fast = mid
            elif reach < distance:
                slow = mid
            else:
                fast = mid
        speed = 0.5 * (slow + fast)
        _, over = _fly(x, y, z, azimuth, elevation, speed, aero_length)
        if over is not None and over >= shape.net_clearance:
            return speed, azimuth, elevation
    return shape.max_speed, azimuth, longest[1]


def open_court_aim(kind: str, robot_xy: Sequence[float], lateral_margin: float, depth_margin: float,
                   sides: tuple[float, ...] = (-1.0, 1.0)) -> tuple[float, float]:
    """The point of the robot's singles court in ``kind``'s usual depth farthest from the robot,
    ``lateral_margin`` inside the sideline and ``depth_margin`` off the baseline and the net (on
    one of ``sides``: the sign of y)."""
    near, far = SHAPES[kind].depth
    near, far = max(near, depth_margin), min(far, HALF_LENGTH - depth_margin)
    if near > far:
        near = far = 0.5 * (near + far)
    rx, ry = float(robot_xy[0]), float(robot_xy[1])
    half = max(HALF_WIDTH_SINGLES - lateral_margin, 0.0)
    corners = [(-d, s * half) for d in (near, far) for s in sides]
    return max(corners, key=lambda c: (c[0] - rx) ** 2 + (c[1] - ry) ** 2)


@dataclass
class Opponent:
    """The opponent of one run: its mix, skill and seed, and where its player stands.

    The player's position is a function of hall time: after each stroke it recovers toward its base
    at its footwork speed from where it stood to strike.
    """

    seed: int
    mix: OpponentMix = field(default_factory=lambda: OpponentMix(DEFAULT_MIX))
    skill: PlayerSkill = field(default_factory=PlayerSkill)
    _stance: tuple[float, float] | None = None  # where it stood at its last stroke
    _stance_t: float = 0.0

    def rng(self, rally: int, shot: int, stream: int = 0) -> np.random.Generator:
        """Stream 0: the reaction and the choice of shot; 1: the aim and the stroke's error."""
        return np.random.default_rng([self.seed, rally, shot, stream])

    def position_at(self, t: float) -> tuple[float, float]:
        """The player's (x, y) at hall time ``t``."""
        bx, by = self.skill.base
        if self._stance is None:
            return bx, by
        sx, sy = self._stance
        d = math.hypot(bx - sx, by - sy)
        moved = min(d, self.skill.footwork_mps * max(t - self._stance_t, 0.0))
        if d == 0.0:
            return bx, by
        return sx + (bx - sx) * moved / d, sy + (by - sy) * moved / d

    def reset_position(self) -> None:
        """Back at its base (a new rally)."""
        self._stance = None

    def plan_strike(self, samples: Sequence[ReturnSample], robot_stroke_t: float, rally: int, shot: int) -> Strike | None:
        """Where the player strikes the robot's return (``samples`` of its path ahead, hall time;
        the robot struck it at ``robot_stroke_t``), as shot ``shot`` of ``rally``; None if no point
        of it is within reach in time."""
        skill = self.skill
        rng = self.rng(rally, shot)
        start_t = robot_stroke_t + float(rng.uniform(*skill.reaction_s))
        px, py = self.position_at(start_t)
        earliest: dict[tuple[float, float], tuple[ReturnSample, tuple[float, float]]] = {}
        bands = {band for shape in SHAPES.values() for band in shape.bands}
        for s in samples:
            if not (_FRONT_M <= s.x <= HALF_LENGTH + _BEHIND_BASELINE_M):
                continue
            d = math.hypot(s.x - px, s.y - py)
            run = max(d - skill.reach_m, 0.0)
            if run > skill.footwork_mps * (s.t - start_t):
                continue
            stance = (px + (s.x - px) * run / d, py + (s.y - py) * run / d) if d > 0.0 else (px, py)
            for band in bands:
                if band not in earliest and band[0] <= s.z <= band[1]:
                    earliest[band] = (s, stance)
        playable = [kind for kind, shape in SHAPES.items() if any(b in earliest for b in shape.bands)]
        kind = self.mix.draw(rng)
        if kind not in playable:
            kind = self.mix.draw(rng, playable)
        if kind is None:
            return None
        s, stance = next(earliest[b] for b in SHAPES[kind].bands if b in earliest)
        return Strike(s.t, kind, (s.x, s.y, s.z), stance)

    def struck(self, t: float, stance: tuple[float, float]) -> None:
        """The player struck at hall time ``t`` standing at ``stance``: it recovers from there."""
        self._stance, self._stance_t = stance, t

    def shot(self, position: Sequence[float], aero_length: float, rally: int, shot: int,
             kind: str | None = None, robot_xy: Sequence[float] = (-3.6, 0.0),
             sides: tuple[float, ...] = (-1.0, 1.0)) -> Shot:
        """The stroke at ``position`` (shot ``shot`` of ``rally``): ``kind`` (default: drawn from
        the mix) aimed at open court away from ``robot_xy``, with the execution error applied.

        The error is set where it shows, on the floor: the direction off by ``direction_sigma_deg``,
        the length by ``length_sigma`` of the shot's length (realised through the launch speed, so
        a short one may end in the net). The player aims two of its standard deviations inside the
        lines it plays near (the net counts): about 2% of its shots out past each.
        """
        skill = self.skill
        rng = self.rng(rally, shot, 1)
        drawn = self.mix.draw(rng)
        kind = drawn if kind is None else kind
        assert kind is not None
        shape = SHAPES[kind]
        sigma = math.radians(skill.direction_sigma_deg)
        x, y, z = (float(v) for v in position)
        near = open_court_aim(kind, robot_xy, 0.0, 0.0, sides)
        length = math.hypot(near[0] - x, near[1] - y)
        aim = open_court_aim(kind, robot_xy, 2.0 * math.tan(sigma) * length, 2.0 * skill.length_sigma * length, sides)
        length = math.hypot(aim[0] - x, aim[1] - y)
        elevation_deg = float(rng.uniform(*shape.elevation_deg))
        speed, azimuth, elevation = launch_toward(position, aim, aero_length, shape, elevation_deg)
        e_direction, e_length = rng.standard_normal(2)
        azimuth += sigma * e_direction
        # The speed that changes the range by the length error, from the range's slope there.
        reach, _ = _fly(x, y, z, azimuth, elevation, speed, aero_length)
        faster, _ = _fly(x, y, z, azimuth, elevation, speed * (1.0 + _SLOPE_STEP), aero_length)
        slope = (faster - reach) / (speed * _SLOPE_STEP)
        change = skill.length_sigma * length * e_length / max(slope, 1e-6)
        speed = min(max(speed + change, (1.0 - _MAX_SPEED_CHANGE) * speed), (1.0 + _MAX_SPEED_CHANGE) * speed)
        c = math.cos(elevation)
        velocity = (speed * c * math.cos(azimuth), speed * c * math.sin(azimuth), speed * math.sin(elevation))
        return Shot(velocity, aim, kind)

    def serve(self, rally: int, robot_xy: Sequence[float], aero_length: float) -> tuple[tuple[float, float, float], Shot]:
        """The rally's first shot: a high (lift) or short (net) serve from beside the centre line,
        struck below 1.15 m (BWF), alternating sides, into the diagonal half of the robot's court,
        as the mix weighs lifts and net shots. A mix with neither opens with one of its own types
        from the same spot at that shot's striking height (a fed shuttle): the opponent never plays
        a type the mix leaves out (SPEC)."""
        rng = self.rng(rally, 0)
        kind = self.mix.draw(rng, SERVE_TYPES)
        side = 1.0 if rally % 2 == 0 else -1.0
        position = (_SERVE_X, side * _SERVE_Y, _SERVE_Z)
        if kind is None:
            kind = self.mix.draw(rng) or "lift"
            low, high = SHAPES[kind].bands[0]
            position = (_SERVE_X, side * _SERVE_Y, 0.5 * (low + high))
        # The diagonal service court: across the centre line from the server (y of the other sign).
        return position, self.shot(position, aero_length, rally, 0, kind, robot_xy, (-side,))
