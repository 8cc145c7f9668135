"""The serving machine: launches queued serves one at a time, with per-trial seeded jitter.

Cadence (SPEC leaves it to us): the first launch of a queue comes ``serve_lead_in_s`` after it was
queued; each next one ``serve_interval_s`` after the previous flight is resolved (first floor
contact of the served or returned shuttle, or ``max_flight_s``). So a slow return never overlaps
the next serve, and the robot always gets the same pause to recover, however long a rally took.

Jitter: unless a scenario turns it off, every trial draws its own launch speed, direction and
shuttle L from a generator seeded by (seed, scenario name, trial), so a trial's serve is the same
whatever ran before it and however many trials are asked for. The shuttle's own aerodynamics (its
launch wobble, feather asymmetry, high-speed drag: ``shuttle.ShuttleTraits``) come from a second
generator of the same trial, so they never shift the launch's draws; without jitter they take their
mid-range values at phase 0. So does the moment of the hall's air the trial meets (``air_time_s``,
a third generator): the air is a function of time, and a serve launched when the previous one was
resolved would otherwise meet other gusts under another strategy.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from dataclasses import dataclass

import numpy as np

from hamletd.config.sim import SimConfig
from sim_backend.scenarios import ServeRequest
from sim_backend.shuttle import NOMINAL, LaunchWobble, ShuttleTraits

# Keeps a jittered factor positive however wide the configured spread.
_MIN_FACTOR = 0.2
# Per shuttle, the wobble's start angle is uniform in [0.4, 1.6] x launch_wobble_deg and its decay in
# [4/7, 10/7] x launch_wobble_decay_ms: 10-40 degrees and 20-50 ms at the hall values (issue #12).
_WOBBLE_ANGLE_SPAN = (0.4, 1.6)
_WOBBLE_DECAY_SPAN = (4.0 / 7.0, 10.0 / 7.0)
_TRAITS_STREAM = 1  # the second generator of a trial
_AIR_STREAM = 2  # the third
_AIR_SPAN_S = 3600.0  # a trial's moment of the hall's air is uniform over an hour of it


@dataclass(frozen=True)
class Launch:
    request: ServeRequest
    state: tuple[float, float, float, float, float, float]
    aero_length_m: float
    traits: ShuttleTraits = NOMINAL  # without the hall's wind (the physics adds its air)
    wobble: LaunchWobble | None = None
    air_time_s: float = 0.0  # the hall air's time at the launch, for an independent trial


def _trial_rng(request: ServeRequest, seed: int, *stream: int) -> np.random.Generator:
    """The generator of one trial of a scenario (the launch's; ``stream`` names the others)."""
    return np.random.default_rng([seed, zlib.crc32(request.scenario.encode()), request.trial, *stream])


def jittered_launch(request: ServeRequest, sim: SimConfig, seed: int) -> Launch:
    """The launch a request gets in trial ``request.trial`` under ``seed`` (exact without jitter)."""
    vx, vy, vz = request.velocity
    aero = request.aero_length_m if request.aero_length_m is not None else sim.aero_length_m
    if request.jitter:
        rng = _trial_rng(request, seed)
        e_speed, e_elev, e_azim, e_aero = rng.standard_normal(4)
        speed = math.sqrt(vx * vx + vy * vy + vz * vz) * max(_MIN_FACTOR, 1.0 + sim.launch_speed_jitter * e_speed)
        spread = math.radians(sim.launch_angle_jitter_deg)
        elevation = math.atan2(vz, math.hypot(vx, vy)) + spread * e_elev
        azimuth = math.atan2(vy, vx) + spread * e_azim
        vx = speed * math.cos(elevation) * math.cos(azimuth)
        vy = speed * math.cos(elevation) * math.sin(azimuth)
        vz = speed * math.sin(elevation)
        aero *= max(_MIN_FACTOR, 1.0 + sim.aero_length_jitter * e_aero)
    x, y, z = request.position
    traits, wobble = _shuttle_traits(request, sim, seed, (vx, vy, vz))
    air_time_s = 0.0
    if request.jitter:
        air_time_s = float(_trial_rng(request, seed, _AIR_STREAM).uniform(0.0, _AIR_SPAN_S))
    return Launch(request, (x, y, z, vx, vy, vz), aero, traits, wobble, air_time_s)


def _shuttle_traits(
    request: ServeRequest, sim: SimConfig, seed: int, velocity: tuple[float, float, float]
) -> tuple[ShuttleTraits, LaunchWobble | None]:
    """The launched shuttle's own aerodynamics (nominal, no draw at all, when the knobs are off)."""
    wobbles = sim.launch_wobble_deg > 0.0
    if not wobbles and sim.shuttle_asymmetry == 0.0 and sim.shuttle_high_speed_gain == 0.0:
        return NOMINAL, None
    if request.jitter:
        rng = _trial_rng(request, seed, _TRAITS_STREAM)
        angle_f, decay_f = rng.uniform(*_WOBBLE_ANGLE_SPAN), rng.uniform(*_WOBBLE_DECAY_SPAN)
        lean_phase, asymmetry_phase = rng.uniform(0.0, 2.0 * math.pi, 2)
    else:
        angle_f, decay_f = sum(_WOBBLE_ANGLE_SPAN) / 2.0, sum(_WOBBLE_DECAY_SPAN) / 2.0
        lean_phase = asymmetry_phase = 0.0
    wobble = None
    if wobbles:
        wobble = LaunchWobble.across(
            math.radians(sim.launch_wobble_deg * angle_f), sim.launch_wobble_decay_ms * 1e-3 * decay_f, velocity, float(lean_phase)
        )
    return ShuttleTraits(sim.shuttle_high_speed_gain, sim.shuttle_asymmetry, float(asymmetry_phase)), wobble


class ServingMachine:
    def __init__(self, sim: SimConfig, seed: int) -> None:
        self._sim = sim
        self._seed = seed
        self._queue: deque[ServeRequest] = deque()
        self._next_ns: int | None = None
        self._busy = False  # a launched flight is not resolved yet

    def queue(self, requests: list[ServeRequest], now_ns: int, lead_in_s: float | None = None) -> None:
        """Add serves; if the machine is idle the first goes after the lead-in."""
        self._queue.extend(requests)
        if not self._busy and self._next_ns is None and self._queue:
            lead = self._sim.serve_lead_in_s if lead_in_s is None else lead_in_s
            self._next_ns = now_ns + int(round(lead * 1e9))

    def due(self, t_ns: int) -> Launch | None:
        """The launch due at ``t_ns``, if any (the machine is then busy until ``resolved``)."""
        if self._busy or self._next_ns is None or t_ns < self._next_ns:
            return None
        request = self._queue.popleft()
        self._next_ns = None
        self._busy = True
        return jittered_launch(request, self._sim, self._seed)

    def resolved(self, t_ns: int) -> None:
        """The current flight ended at ``t_ns``: schedule the next serve after the interval."""
        self._busy = False
        if self._queue:
            self._next_ns = t_ns + int(round(self._sim.serve_interval_s * 1e9))

    @property
    def pending(self) -> int:
        """Serves not launched yet."""
        return len(self._queue)

    @property
    def idle(self) -> bool:
        return not self._busy and not self._queue
