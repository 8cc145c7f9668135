"""What the simulator knows about each serve, and its classification per SPEC.

* hit: the racket face touched the shuttle.
* success: the returned shuttle crossed over the net (above the tape, between the posts) and its
  first floor contact is inside the designated area (``hamletd.core.court.in_designated_area``).
* landing: the first floor contact of the returned shuttle after a hit, else of the served one.
  In a rally the opponent plays a good return before it lands: its landing is where it would have.
* reachable: whether the launch (the serve, or the opponent's stroke in a rally) could be hit at
  all (``sim_backend.reachability``), from where the robot was at that moment.
* shot_type: the scenario's kind of shot (SPEC "shot": clear, drop, drive, smash, lift, net, serve).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from hamletd.core.court import in_designated_area
from sim_backend.shuttle import ShuttleFlight


@dataclass(frozen=True)
class ServeOutcome:
    scenario: str
    trial: int
    hit: bool
    success: bool
    landing: tuple[float, float] | None  # None: still airborne after max_flight_s
    flight_id: int
    launch_t_ns: int
    aero_length_m: float
    hit_t_ns: int | None = None
    landing_t_ns: int | None = None
    return_speed_mps: float | None = None  # right after the stroke
    net_clearance_m: float | None = None  # the return's height above the tape where it crossed the net
    net_contact: bool = False
    closest_approach_m: float | None = None  # shuttle to racket face centre before the hit (None: never near)
    rally: int = 0  # which serve of the world's queue (0, 1, ...) this shot belongs to
    shot: int = 0  # 0: the serving machine's serve; n: the opponent's n-th return in the rally
    body_contact: bool = False  # it struck the robot's frame, arm or body instead of the strings
    reachable: bool | None = None
    shot_type: str | None = "serve"  # None: an opponent's shot in a rally

    def to_json(self) -> dict:
        """SPEC's outcome object (bench serve JSON)."""
        return {
            "scenario": self.scenario,
            "shot": self.shot_type,
            "trial": self.trial,
            "hit": self.hit,
            "success": self.success,
            "reachable": bool(self.reachable),
            "landing": None if self.landing is None else [self.landing[0], self.landing[1]],
        }

    def to_dict(self) -> dict:
        """Every field (training rewards, debugging)."""
        out = asdict(self)
        out["landing"] = None if self.landing is None else list(self.landing)
        return out


def classify(flight: ShuttleFlight, hit_flight_t: float | None) -> tuple[bool, tuple[float, float] | None, float | None]:
    """(success, landing, net clearance of the return) of a finished (or abandoned) flight.

    ``hit_flight_t`` is the stroke's time on the flight's own clock, None without a hit.
    """
    landing = flight.landing
    if hit_flight_t is None:
        return False, landing, None
    returned = [c for c in flight.crossings if c.t >= hit_flight_t]
    first = returned[0] if returned else None
    crossed_over = first is not None and first.direction > 0 and first.over and not first.contact
    success = crossed_over and landing is not None and in_designated_area(landing[0], landing[1])
    clearance = first.clearance_m if first is not None and first.direction > 0 else None
    return success, landing, clearance
