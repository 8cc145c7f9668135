"""SPEC's ``reachable``: could the robot have hit this launch at all, whatever its strategy?

A launch is reachable iff some point of its true flight, later than the launch plus the configured
perception delay (``[perception] delay_s``), can be met by the racket with the chassis moving
time-optimally from its state at the launch within the chassis profile's plant speed and
acceleration limits, inside the arm's reach band from the URDF.

* The true flight: a ghost copy of the simulator's own shuttle at the launch (its true forces, the
  hall's air and the shuttle's traits included) stepped to its first floor contact: the flight as it
  is when nobody strikes it, the same under every strategy (``--strategy none`` flies exactly it).
* The chassis: ``hamletd.core.reach`` (a point mass with the plant's |v| and |a| limits, exact
  from rest) from the state the trial starts in: every bench serve starts at home at rest, so the
  flag never depends on what the robot did.
* The court: only the flight's points on the robot's half count (the chassis cannot pass the net,
  and a shuttle the net catches never crosses it).
* The racket: the reach band of the simulated robot's URDF (face centre height and horizontal
  distance from the chassis centre at every arm azimuth), grown by the racket head's half-length
  and the cork's radius, since any point of the strings may meet the cork. The arm's own travel
  time is not counted: the check is of the physical limit, generous where it must guess.
"""

from __future__ import annotations

import numpy as np

from hamletd.config import HamletConfig
from hamletd.core.reach import chassis_reaches, reach_band
from hamletd.core.robot_model import RACKET_HEAD_SEMI_AXES
from sim_backend.shuttle import CORK_RADIUS_M, ShuttleFlight

GHOST_STEP_S = 1e-3  # the ghost flight's steps (the physics grid's own at the default 1 kHz)
GHOST_HORIZON_S = 6.0  # longer than any incoming flight
GHOST_LEAD_S = 0.05  # how far the ghost of a launch keeps ahead of the real flight
_STRINGS_MARGIN_M = max(RACKET_HEAD_SEMI_AXES) + CORK_RADIUS_M


class GhostFlight:
    """A ghost copy of a flight at its launch, stepped to its first floor contact bit for bit as
    ``true_flight`` steps it, but a little at a time (``keep_up``) as the real flight goes on: done
    in one go at the launch, its 2,000-6,000 steps stalled the simulator 30-60 ms, which a real-time
    run (``--sim --realtime``, the soak) pays as a cascade of late ticks."""

    def __init__(self, flight: ShuttleFlight, horizon_s: float = GHOST_HORIZON_S) -> None:
        self._ghost = flight.copy()
        self._t0 = self._ghost.t
        self._horizon_s = horizon_s
        self._times, self._states = [0.0], [self._ghost.state]
        self._done = False

    def keep_up(self, elapsed_s: float) -> None:
        """Step until the ghost is ``GHOST_LEAD_S`` ahead of ``elapsed_s`` since the launch (or down)."""
        self._step_until(elapsed_s + GHOST_LEAD_S)

    def finish(self) -> tuple[np.ndarray, np.ndarray]:
        """(times since the launch (n,), states (n, 6)) to the first floor contact."""
        self._step_until(np.inf)
        return np.array(self._times), np.array(self._states, dtype=float)

    def _step_until(self, elapsed_s: float) -> None:
        ghost, t0 = self._ghost, self._t0
        while not self._done and ghost.t - t0 < elapsed_s:
            if ghost.advance(GHOST_STEP_S) and ghost.t - t0 < self._horizon_s:
                self._times.append(ghost.t - t0)
                self._states.append(ghost.state)
                continue
            if ghost.landing is not None:
                self._times.append(ghost.t - t0)
                self._states.append(ghost.state)
            self._done = True


def true_flight(flight: ShuttleFlight, horizon_s: float = GHOST_HORIZON_S) -> tuple[np.ndarray, np.ndarray]:
    """(times since now (n,), states (n, 6)) of a ghost copy of ``flight`` to its first floor contact."""
    return GhostFlight(flight, horizon_s).finish()


class ReachabilityOracle:
    """The reachable flag of launches in one configured world (robot URDF, chassis profile, delay)."""

    def __init__(self, config: HamletConfig) -> None:
        profile = config.chassis.active
        self.band = reach_band(str(config.resolve_path(profile.urdf)))
        self.max_speed = profile.plant_max_speed_mps
        self.max_accel = profile.plant_max_accel_mps2
        self.delay_s = config.perception.delay_s

    def reachable_points(self, times: np.ndarray, states: np.ndarray, chassis_xy: np.ndarray, chassis_v: np.ndarray) -> np.ndarray:
        """Which samples of a flight (times from the launch) the racket could meet."""
        radius = self.band.max_radius(states[:, 2], _STRINGS_MARGIN_M)
        # Only the robot's half (x < 0) counts: the chassis cannot pass the net, and a flight the
        # net catches (it drops on the hitter's side) never comes to the robot at all.
        candidates = (times > self.delay_s) & np.isfinite(radius) & (states[:, 0] < 0.0)
        ok = np.zeros(len(times), dtype=bool)
        if candidates.any():
            ok[candidates] = chassis_reaches(
                chassis_xy, chassis_v, states[candidates, :2], times[candidates], radius[candidates], self.max_speed, self.max_accel
            )
        return ok

    def reachable(self, flight: ShuttleFlight | GhostFlight, chassis_xy: tuple[float, float], chassis_v: tuple[float, float] = (0.0, 0.0)) -> bool:
        """Whether the flight just launched (``flight`` at its launch, or its ghost taken then) is
        reachable by a chassis at ``chassis_xy`` moving at ``chassis_v`` at that moment."""
        ghost = flight if isinstance(flight, GhostFlight) else GhostFlight(flight)
        times, states = ghost.finish()
        return bool(self.reachable_points(times, states, np.asarray(chassis_xy, dtype=float), np.asarray(chassis_v, dtype=float)).any())
