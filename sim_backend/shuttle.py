"""One shuttle's flight in the simulator: its true forces, the turnover after a stroke, the net
and the floor.

Between strokes a shuttle flies nose (cork) first and follows a = g - |v| v / L, the SPEC law, so a
serving-machine launch is clean. Right after a racket stroke it flies skirt first and has to turn
over: Cohen, Darbois Texier, Quere, Clanet, "The physics of badminton", New J. Phys. 17, 063001
(2015) film a ~1 ms contact, a ~20 ms flip and ~80 ms of oscillation before the shuttle is aligned
with its velocity again (SPEC). While its axis is at an angle to the velocity the shuttle shows more
than its frontal area and its drag grows, and like any inclined body it feels a force across the
flow; both are modelled below from that angle. All of it is ``ShuttleForces``, integrated by the
shared RK4 of ``hamletd.core.flight_numerics``.

A real shuttle in a real hall is not the predictor's model (issue #12 item 2; every term below is
off under the ``ideal`` preset, so that a served shuttle follows a = g - |v| v / L exactly):
``ShuttleTraits`` hold what one shuttle in one hall adds (L rising at high speed, a feather
asymmetry's side force turning with the shuttle's spin, the hall's drafts), ``LaunchWobble`` the
axis a serving machine leaves off the velocity for the first tens of milliseconds.

``ShuttleFlight`` steps one shuttle (plain floats, the simulator's inner loop) and records net
crossings, net contact and the first floor contact, which ends the flight. ``simulate_flight`` is the
offline truth integrator for everyone else (``incoming_flights`` makes the benchmark's flights with it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hamletd.core.court import HALF_WIDTH_DOUBLES, NET_HEIGHT_POSTS, net_height
from hamletd.core.flight_numerics import hermite_crossing, hermite_state, rk4_step_point
from hamletd.core.physical_constants import GRAVITY

SHUTTLE_MASS_KG = 0.005  # SPEC: about 5 g
CORK_RADIUS_M = 0.0125  # the 25 mm cork is what touches the strings
SKIRT_RADIUS_M = 0.034  # the ~68 mm skirt is what the cameras see
NET_DEPTH_M = 0.76  # BWF: the net hangs 760 mm below its tape; below it a shuttle passes under
POST_RADIUS_M = 0.02
FLIP_S = 0.020  # Cohen et al. 2015 (SPEC): turnover
OSCILLATION_S = 0.080  # Cohen et al. 2015 (SPEC): oscillation after the flip
# Broadside, a shuttle (10 cm long, 6.8 cm skirt) shows ~1.8x its 28 cm^2 frontal area (Cohen et
# al. 2015 give the dimensions); with a similar drag coefficient the drag grows as 1 + 0.8 sin^2.
SIDE_DRAG_GAIN = 0.8
# Normal force of an inclined body ~ sin(2 angle) / 2 of the dynamic pressure; the gain is our
# assumption (no measurement found), kept small so the flip bends the path by centimetres.
CROSS_FORCE_GAIN = 0.3
# A shuttle caught by the net loses almost all its speed and drops on the hitter's side.
NET_RESTITUTION = 0.1
NET_SPEED_KEPT = 0.2
NET_STANDOFF_M = 0.01
# Above about 30 m/s (Re ~ 1.4e5 on the 68 mm skirt) the skirt narrows under the load and the drag
# coefficient falls: Chan & Rossmann, Sports Eng. 15, 61-71 (2012) saw it in the wind tunnel (drag
# reduction by skirt deformation at smash speeds); a later wind-tunnel study of feather vs moulded
# skirts (30-145 km/h) has C_D falling from 0.62 to 0.50-0.55 above 105 km/h (29 m/s), i.e. L rising
# 13-24%. The rise is a smooth step (tanh) centred there, ~95% done 10 m/s higher.
HIGH_SPEED_ONSET_MPS = 30.0
HIGH_SPEED_WIDTH_MPS = 6.0
# A spinning shuttle carries its feathers' asymmetry round its axis: the side force turns about the
# velocity. Cohen et al. 2015 give R Omega / U >> 0.1 for gyroscopic stability (R = 3 cm: Omega >> 30
# rad/s at 10 m/s); 15 rev/s once spun up and a spin-up time of 0.15 s are our assumptions (the
# shuttle leaves the machine's wheels, or the strings, without spin), so the force barely turns
# while the shuttle is fast and averages out later: the drift is gathered early in the flight.
SPIN_RATE_RADPS = 2.0 * math.pi * 15.0
SPIN_UP_S = 0.15


@dataclass(frozen=True)
class Wind:
    """The hall's air: a mean draft and slow gusts, a pure function of hall time (seconds), so a
    ghost copy of a flight meets the same air.

    Each gust component is a sum of sinusoids of random phase and period around ``period_s``
    (drawn once per hall from the sim seed), scaled so its standard deviation is ``gust_mps``;
    the vertical part is a third of the horizontal (ventilation drafts are mostly horizontal).
    """

    mean: tuple[float, float, float]
    gust_mps: float
    omegas: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]  # rad/s per component
    phases: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    amplitudes: tuple[float, float, float]  # per sinusoid, per component

    COMPONENTS = 3  # sinusoids per axis

    @classmethod
    def draw(cls, speed_mps: float, gust_mps: float, period_s: float, rng: np.random.Generator) -> "Wind":
        heading = float(rng.uniform(0.0, 2.0 * math.pi))
        omegas = tuple(tuple(float(w) for w in 2.0 * math.pi / (period_s * rng.uniform(0.5, 2.0, cls.COMPONENTS))) for _ in range(3))
        phases = tuple(tuple(float(p) for p in rng.uniform(0.0, 2.0 * math.pi, cls.COMPONENTS)) for _ in range(3))
        a = gust_mps * math.sqrt(2.0 / cls.COMPONENTS)  # variance of a sinusoid: a^2 / 2
        return cls(
            (speed_mps * math.cos(heading), speed_mps * math.sin(heading), 0.0), gust_mps,
            omegas, phases, (a, a, a / 3.0),  # type: ignore[arg-type]
        )

    def shifted(self, hall_now_s: float, air_now_s: float) -> "Wind":
        """The same air read ``air_now_s - hall_now_s`` later: its reading at hall time t is this
        one's at t - hall_now_s + air_now_s (the phases moved, so ``at`` costs the same)."""
        lag = air_now_s - hall_now_s
        phases = tuple(tuple(p + w * lag for w, p in zip(ws, ps)) for ws, ps in zip(self.omegas, self.phases))
        return Wind(self.mean, self.gust_mps, self.omegas, phases, self.amplitudes)  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        # The last two readings: a flight's RK4 reads the air at a step's start, twice at its middle
        # and at its end, which is the next step's start, so a memo of two halves the evaluations
        # (a reading is returned only for the very same time: bit for bit what it would compute).
        object.__setattr__(self, "_memo", [math.nan, (0.0, 0.0, 0.0), math.nan, (0.0, 0.0, 0.0)])

    def at(self, t: float) -> tuple[float, float, float]:
        memo = self._memo
        if t == memo[0]:
            return memo[1]
        if t == memo[2]:
            return memo[3]
        mx, my, mz = self.mean
        if self.gust_mps == 0.0:
            return mx, my, mz
        # Written out for COMPONENTS = 3 on plain floats (a generator sum per axis cost more than
        # its nine sines), each axis summed left to right.
        sin = math.sin
        (wx0, wx1, wx2), (wy0, wy1, wy2), (wz0, wz1, wz2) = self.omegas
        (px0, px1, px2), (py0, py1, py2), (pz0, pz1, pz2) = self.phases
        ax, ay, az = self.amplitudes
        value = (
            mx + ax * (sin(wx0 * t + px0) + sin(wx1 * t + px1) + sin(wx2 * t + px2)),
            my + ay * (sin(wy0 * t + py0) + sin(wy1 * t + py1) + sin(wy2 * t + py2)),
            mz + az * (sin(wz0 * t + pz0) + sin(wz1 * t + pz1) + sin(wz2 * t + pz2)),
        )
        memo[2], memo[3], memo[0], memo[1] = memo[0], memo[1], t, value
        return value


@dataclass(frozen=True)
class ShuttleTraits:
    """What one shuttle in one hall adds to the SPEC law, for its whole life (all its flights).

    ``high_speed_gain``: L grows by this fraction well above ``HIGH_SPEED_ONSET_MPS``.
    ``asymmetry``: a side force of this fraction of the drag, across the velocity, turning with the
    spin from ``asymmetry_phase``. ``wind``: the hall's air (drag acts on the velocity through it).
    """

    high_speed_gain: float = 0.0
    asymmetry: float = 0.0
    asymmetry_phase: float = 0.0
    wind: Wind | None = None

    @property
    def nominal(self) -> bool:
        return self.high_speed_gain == 0.0 and self.asymmetry == 0.0 and self.wind is None


NOMINAL = ShuttleTraits()


@dataclass(frozen=True)
class LaunchWobble:
    """A machine-launched shuttle's axis off its velocity at launch (the wheels grip the skirt
    unevenly): ``start_angle`` (rad), gone smoothly after ``decay_s`` (an exponential envelope, e^-3
    at the end, tapered to exactly zero). While it lasts the shuttle has the turnover's extra drag
    and cross force (toward ``lean``, across the launch velocity). It has the ``Turnover``
    interface, so a flight carries it in the turnover's place from t = 0.
    """

    start_angle: float
    decay_s: float
    lean: tuple[float, float, float]

    @property
    def duration_s(self) -> float:
        return self.decay_s

    def angle(self, t: float) -> float:
        if t >= self.decay_s:
            return 0.0
        u = max(t, 0.0) / self.decay_s
        return self.start_angle * math.exp(-3.0 * u) * 0.5 * (1.0 + math.cos(math.pi * u))

    def coefficients(self, t: float) -> tuple[float, float]:
        """(drag factor, cross-force factor) at ``t`` seconds after the launch."""
        theta = self.angle(t)
        s = math.sin(theta)
        return 1.0 + SIDE_DRAG_GAIN * s * s, CROSS_FORCE_GAIN * 0.5 * math.sin(2.0 * theta)

    @classmethod
    def across(cls, start_angle: float, decay_s: float, velocity: tuple[float, float, float], phase: float) -> "LaunchWobble":
        """A wobble leaning toward ``phase`` (rad) round the launch velocity."""
        a, b = _across((float(velocity[0]), float(velocity[1]), float(velocity[2])))  # plain floats: the flight's inner loop
        c, s = math.cos(phase), math.sin(phase)
        lean = (c * a[0] + s * b[0], c * a[1] + s * b[1], c * a[2] + s * b[2])
        return cls(float(start_angle), float(decay_s), lean)


def _across(v: tuple[float, float, float]) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Two unit vectors across ``v`` (a right-handed pair with it): the first horizontal, unless
    ``v`` is vertical."""
    vx, vy, vz = v
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    h = math.hypot(vx, vy)
    if h < 1e-9 * max(speed, 1e-300):
        return (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    ax, ay = vy / h, -vx / h  # v x z, normalised
    ux, uy, uz = vx / speed, vy / speed, vz / speed
    return (ax, ay, 0.0), (ay * uz, -ax * uz, ax * uy - ay * ux)  # a x u


@dataclass(frozen=True)
class Turnover:
    """The angle between the shuttle's axis (nose direction) and its velocity after a stroke.

    It starts at ``start_angle`` (about pi for a straight return: the skirt leads), falls to zero
    over ``flip_s`` on a cosine ramp, overshoots by ``overshoot`` of the start angle and decays over
    ``oscillation_s`` (two periods, amplitude e^-3 at the end). ``lean`` is the unit vector across
    the outgoing velocity toward which the nose points, the direction of the cross force.
    """

    start_angle: float
    lean: tuple[float, float, float]
    overshoot: float = 0.25
    flip_s: float = FLIP_S
    oscillation_s: float = OSCILLATION_S

    @property
    def duration_s(self) -> float:
        return self.flip_s + self.oscillation_s

    def angle(self, t: float) -> float:
        if t < 0.0:
            return self.start_angle
        if t < self.flip_s:
            return self.start_angle * 0.5 * (1.0 + math.cos(math.pi * t / self.flip_s))
        tau = t - self.flip_s
        if tau < self.oscillation_s:
            return (
                self.start_angle
                * self.overshoot
                * math.exp(-3.0 * tau / self.oscillation_s)
                * math.sin(4.0 * math.pi * tau / self.oscillation_s)
            )
        return 0.0

    def coefficients(self, t: float) -> tuple[float, float]:
        """(drag factor, cross-force factor) at ``t`` seconds after the stroke."""
        theta = self.angle(t)
        s = math.sin(theta)
        return 1.0 + SIDE_DRAG_GAIN * s * s, CROSS_FORCE_GAIN * 0.5 * math.sin(2.0 * theta)

    @classmethod
    def after_stroke(
        cls,
        v_in: np.ndarray | None,
        v_out: np.ndarray,
        rng: np.random.Generator | None = None,
        flip_s: float = FLIP_S,
        oscillation_s: float = OSCILLATION_S,
    ) -> "Turnover":
        """The turnover of a shuttle that arrived with ``v_in`` (nose first) and leaves with ``v_out``.

        Without ``v_in`` the shuttle is taken to have come straight back at the racket. ``rng``
        varies the overshoot and, for a head-on return, the lean; without it they are fixed.
        """
        out = np.asarray(v_out, dtype=float)
        out_dir = out / max(np.linalg.norm(out), 1e-9)
        nose = -out_dir if v_in is None else np.asarray(v_in, dtype=float) / max(np.linalg.norm(v_in), 1e-9)
        start = math.acos(min(1.0, max(-1.0, float(nose @ out_dir))))
        lean = nose - (nose @ out_dir) * out_dir
        if np.linalg.norm(lean) < 1e-6:
            # Head on, the flip direction is set by the feathers' asymmetry: any direction across.
            helper = np.array([0.0, 0.0, 1.0]) if abs(out_dir[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
            a = np.cross(out_dir, helper)
            a /= np.linalg.norm(a)
            b = np.cross(out_dir, a)
            phi = 0.0 if rng is None else float(rng.uniform(0.0, 2.0 * math.pi))
            lean = math.cos(phi) * a + math.sin(phi) * b
        lean = lean / np.linalg.norm(lean)
        overshoot = 0.25 if rng is None else float(rng.uniform(0.15, 0.35))
        return cls(start, (float(lean[0]), float(lean[1]), float(lean[2])), overshoot, flip_s, oscillation_s)


@dataclass(frozen=True)
class ShuttleForces:
    """The simulator's true shuttle, per unit mass: the one place its force terms live.

    Nose first it feels gravity and the SPEC drag along its velocity, |v| v / L. During a
    ``turnover`` (t counted from the stroke; or a ``LaunchWobble`` from the launch) the drag grows
    and a cross force toward the turnover's lean appears, both from the angle between axis and
    velocity. ``traits`` add the rest of a real shuttle (``ShuttleTraits``); ``t_hall`` is the hall
    time of t = 0, where the wind is read. The predictor's model (``hamletd.perception.drag_law``)
    is fitted against this world, never imported by it.
    """

    aero_length: float
    turnover: Turnover | LaunchWobble | None = None
    traits: ShuttleTraits = NOMINAL
    t_hall: float = 0.0
    _inverse_length: float = field(init=False, repr=False)
    _terms: tuple[Wind | None, float, float, float] = field(init=False, repr=False, compare=False)
    # The shuttle's acceleration at ``t`` seconds since its last stroke (a
    # ``flight_numerics.Acceleration``), the variant for the terms this shuttle has chosen once
    # here: the RK4 calls it four times per physics step.
    acceleration: Callable[[float, float, float, float, float, float, float], tuple[float, float, float]] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "_inverse_length", 1.0 / self.aero_length)
        traits = self.traits
        # _real's terms, read at each call by one unpacking
        object.__setattr__(self, "_terms", (traits.wind, traits.high_speed_gain, traits.asymmetry, traits.asymmetry_phase))
        if not traits.nominal:
            chosen = self._real
        elif self.turnover is None:
            chosen = self._nominal
        else:
            chosen = self._turning
        object.__setattr__(self, "acceleration", chosen)

    def _nominal(self, t: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
        """The SPEC law: gravity and |v| v / L."""
        s = math.sqrt(vx * vx + vy * vy + vz * vz) * -self._inverse_length
        return s * vx, s * vy, s * vz - GRAVITY

    def _turning(self, t: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
        """The SPEC law with the turnover's extra drag and cross force."""
        k = self._inverse_length
        turnover = self.turnover
        assert turnover is not None
        drag, cross = turnover.coefficients(t)
        lean = turnover.lean
        s = math.sqrt(vx * vx + vy * vy + vz * vz)
        d = drag * k * s
        c = cross * k * s * s
        return -d * vx + c * lean[0], -d * vy + c * lean[1], -GRAVITY - d * vz + c * lean[2]

    def effective_length(self, airspeed: float) -> float:
        """L at this airspeed (m/s): the SPEC L, grown by the high-speed gain."""
        gain = self.traits.high_speed_gain
        if gain == 0.0:
            return self.aero_length
        return self.aero_length * (1.0 + gain * 0.5 * (1.0 + math.tanh((airspeed - HIGH_SPEED_ONSET_MPS) / HIGH_SPEED_WIDTH_MPS)))

    def _real(self, t: float, x: float, y: float, z: float, vx: float, vy: float, vz: float) -> tuple[float, float, float]:
        """The acceleration with the shuttle's traits: drag on the airspeed, L growing with it, the
        asymmetry's side force turning with the spin. ``effective_length`` and ``_across`` are
        written out in it, in the same operations (this is the hall's inner loop)."""
        wind, gain, asymmetry, asymmetry_phase = self._terms
        if wind is not None:
            wx, wy, wz = wind.at(self.t_hall + t)
            vx, vy, vz = vx - wx, vy - wy, vz - wz
        s = math.sqrt(vx * vx + vy * vy + vz * vz)
        length = self.aero_length
        if gain != 0.0:
            length = length * (1.0 + gain * 0.5 * (1.0 + math.tanh((s - HIGH_SPEED_ONSET_MPS) / HIGH_SPEED_WIDTH_MPS)))
        k = 1.0 / length
        m = -k * s
        ax, ay, az = m * vx, m * vy, m * vz
        turnover = self.turnover
        if turnover is not None:
            drag, cross = turnover.coefficients(t)
            lean = turnover.lean
            c = cross * k * s * s
            ax, ay, az = drag * ax + c * lean[0], drag * ay + c * lean[1], drag * az + c * lean[2]
        if asymmetry != 0.0 and s > 0.0:
            phase = asymmetry_phase + SPIN_RATE_RADPS * (t - SPIN_UP_S * (1.0 - math.exp(-t / SPIN_UP_S)))
            f = asymmetry * k * s * s
            fc, fs = f * math.cos(phase), f * math.sin(phase)
            h = math.hypot(vx, vy)
            if h < 1e-9 * max(s, 1e-300):  # vertical airspeed: _across's fixed pair
                ax, ay, az = ax + fc, ay + fs, az
            else:
                a0, a1 = vy / h, -vx / h
                ux, uy, uz = vx / s, vy / s, vz / s
                ax, ay, az = ax + fc * a0 + fs * (a1 * uz), ay + fc * a1 + fs * (-a0 * uz), az + fs * (a0 * uy - a1 * ux)
        return ax, ay, az - GRAVITY


@dataclass(frozen=True)
class NetCrossing:
    """The flight passed the net's plane x = 0 at (y, z) at time ``t`` (s since the flight began)."""

    t: float
    y: float
    z: float
    direction: int  # +1: toward the opponent (+x), -1: toward the robot
    over: bool  # above the tape and between the posts
    contact: bool  # caught by the net or a post

    @property
    def clearance_m(self) -> float:
        """Height above the tape (negative: below it)."""
        return self.z - net_height(min(abs(self.y), HALF_WIDTH_DOUBLES))


class ShuttleFlight:
    """A shuttle from its launch to its first floor contact, integrated in steps of the caller's size.

    ``t`` counts seconds since the flight began, at hall time ``t_origin``. ``stroke`` replaces the
    velocity (a racket hit) and starts a turnover; ``advance`` integrates, catches the net and ends
    the flight on the floor. ``turnover`` may also be a ``LaunchWobble`` from t = 0 (``launch_wobble``).
    ``traits``: the shuttle's own aerodynamics beyond the SPEC law (``ShuttleTraits``).
    """

    __slots__ = (
        "state", "aero_length", "t", "turnover", "t_stroke", "crossings", "landing", "landing_t", "_forces", "traits", "t_origin",
    )

    def __init__(
        self,
        state: np.ndarray | tuple[float, ...],
        aero_length: float,
        traits: ShuttleTraits = NOMINAL,
        t_origin: float = 0.0,
        launch_wobble: LaunchWobble | None = None,
    ) -> None:
        if not aero_length > 0.0:
            raise ValueError("aero_length must be > 0")
        self.state: tuple[float, float, float, float, float, float] = tuple(float(v) for v in state)  # type: ignore[assignment]
        self.aero_length = float(aero_length)
        self.t = 0.0
        self.turnover: Turnover | LaunchWobble | None = launch_wobble
        self.t_stroke = 0.0
        self.crossings: list[NetCrossing] = []
        self.landing: tuple[float, float] | None = None  # (x, y) of the first floor contact
        self.landing_t: float | None = None
        self.traits = traits
        self.t_origin = float(t_origin)
        self._forces = ShuttleForces(self.aero_length)  # rebuilt when the turnover or the stroke time changes

    def copy(self) -> "ShuttleFlight":
        """An independent flight in exactly this state (a ghost: stepped alike, it flies alike to the bit)."""
        ghost = ShuttleFlight(self.state, self.aero_length, self.traits, self.t_origin, None)
        ghost.t, ghost.turnover, ghost.t_stroke = self.t, self.turnover, self.t_stroke
        ghost.crossings = list(self.crossings)
        ghost.landing, ghost.landing_t = self.landing, self.landing_t
        return ghost

    @property
    def in_air(self) -> bool:
        return self.landing is None

    @property
    def net_contact(self) -> bool:
        return any(c.contact for c in self.crossings)

    def snapshot(self) -> tuple:
        return (self.state, self.t, self.turnover, self.t_stroke, len(self.crossings), self.landing, self.landing_t)

    def restore(self, snap: tuple) -> None:
        self.state, self.t, self.turnover, self.t_stroke, n, self.landing, self.landing_t = snap
        del self.crossings[n:]

    def stroke(self, v_out: np.ndarray | tuple[float, float, float], turnover: Turnover | None) -> None:
        """A racket stroke now: new velocity, and (for a real shuttle) the turnover that follows."""
        x, y, z = self.state[:3]
        self.state = (x, y, z, float(v_out[0]), float(v_out[1]), float(v_out[2]))
        self.turnover = turnover
        self.t_stroke = self.t

    def advance(self, h: float) -> bool:
        """Integrate ``h`` seconds (one step); return whether the shuttle is still in the air."""
        if self.landing is not None or h <= 0.0:
            return self.landing is None
        s0 = self.state
        turnover = self.turnover
        since = self.t - self.t_stroke
        if turnover is not None and since >= turnover.duration_s:
            turnover = None  # a step that starts after the turnover flies nose first throughout
        forces = self._forces
        t_hall = self.t_origin + self.t_stroke
        if forces.turnover is not turnover or forces.t_hall != t_hall or forces.traits is not self.traits:
            forces = self._forces = ShuttleForces(self.aero_length, turnover, self.traits, t_hall)
        s1 = rk4_step_point(forces.acceleration, since, s0, h)
        x0, x1 = s0[0], s1[0]
        if (x0 > 0.0) != (x1 > 0.0) and x0 != x1:
            u = x0 / (x0 - x1)
            if self._cross_net(s0, s1, u, h):
                return self.advance((1.0 - u) * h)
        if s1[2] <= 0.0 < s0[2]:
            u = hermite_crossing(s0[2], s0[5] * h, s1[2], s1[5] * h, 0.0)
            landed = hermite_state(s0, s1, h, u)
            self.state = (landed[0], landed[1], 0.0) + landed[3:]
            self.t += u * h
            self.landing = (landed[0], landed[1])
            self.landing_t = self.t
            return False
        self.state = s1
        self.t += h
        return True

    def _cross_net(self, s0: tuple[float, ...], s1: tuple[float, ...], u: float, h: float) -> bool:
        """Record a crossing of x = 0 at fraction u; on net or post contact, move the shuttle there."""
        yc = s0[1] + u * (s1[1] - s0[1])
        zc = s0[2] + u * (s1[2] - s0[2])
        direction = 1 if s1[0] > s0[0] else -1
        ay = abs(yc)
        tape = net_height(min(ay, HALF_WIDTH_DOUBLES))
        in_net = ay <= HALF_WIDTH_DOUBLES + POST_RADIUS_M and tape - NET_DEPTH_M <= zc <= tape
        at_post = abs(ay - HALF_WIDTH_DOUBLES) <= POST_RADIUS_M and 0.0 <= zc <= NET_HEIGHT_POSTS
        contact = in_net or at_post
        over = ay <= HALF_WIDTH_DOUBLES and zc > tape
        self.crossings.append(NetCrossing(self.t + u * h, yc, zc, direction, over, contact))
        if not contact:
            return False
        vx, vy, vz = (s0[3 + i] + u * (s1[3 + i] - s0[3 + i]) for i in range(3))
        self.state = (
            -direction * NET_STANDOFF_M, yc, zc,
            -NET_RESTITUTION * vx, NET_SPEED_KEPT * vy, NET_SPEED_KEPT * min(vz, 0.0),
        )
        self.t += u * h
        self.turnover = None
        return True


def simulate_flight(
    state0: np.ndarray,
    aero_length: float,
    duration: float,
    dt: float = 1e-3,
    after_stroke: bool = False,
    rng: np.random.Generator | None = None,
    incoming_velocity: np.ndarray | None = None,
    traits: ShuttleTraits = NOMINAL,
    launch_wobble: LaunchWobble | None = None,
    t_origin: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The simulator's truth flight from ``state0`` (x, y, z, vx, vy, vz): times (n,) and states (n, 6).

    Sampled every ``dt`` from 0 for ``duration`` seconds, or up to and including the first floor
    contact, which ends the flight (net contact does not: the shuttle drops from the net).
    ``after_stroke`` starts with the turnover of a shuttle just hit by a racket (``incoming_velocity``
    its velocity before the stroke; by default it came straight back); ``rng`` varies the turnover.
    ``traits``, ``launch_wobble`` and ``t_origin`` (hall time of the start) as ``ShuttleFlight`` takes them.
    """
    flight = ShuttleFlight(state0, aero_length, traits, t_origin, launch_wobble)
    if after_stroke:
        flight.stroke(flight.state[3:], Turnover.after_stroke(incoming_velocity, np.asarray(flight.state[3:]), rng))
    times = [0.0]
    states = [flight.state]
    steps = max(0, math.ceil(duration / dt - 1e-9))
    for i in range(steps):
        h = min(dt, duration - i * dt)
        alive = flight.advance(h)
        times.append(flight.t)
        states.append(flight.state)
        if not alive:
            break
    return np.array(times), np.array(states, dtype=float)
