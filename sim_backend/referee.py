"""The referee: serves, rallies, and what became of every shot.

It owns the serving machine's queue and the optional opponent. At the start of a physics step with
no shuttle in play it launches the next serve when one is due; after every shuttle step it decides
whether the shot is over (down, or airborne longer than ``max_flight_s``: its ``ServeOutcome``)
or, in a rally, whether the opponent plays the robot's return back (it judges the return once it
crossed the net: would it land in? where can it strike it?). A rally runs until a shuttle is down:
the robot missed, its return went out or into the net, or the opponent erred (out, net) or could
not reach the return; there is no cap on its length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from hamletd.config import HamletConfig
from hamletd.core.clock import NS_PER_S
from hamletd.core.court import HALF_LENGTH, HALF_WIDTH_SINGLES, in_designated_area
from hamletd.core.truth import ShuttlePhase
from sim_backend.opponent import Opponent, ReturnSample, Shot, Strike
from sim_backend.outcomes import ServeOutcome, classify
from sim_backend.physics_stepper import PhysicsStepper, ShuttleStep
from sim_backend.reachability import GhostFlight, ReachabilityOracle
from sim_backend.scenarios import ServeRequest
from sim_backend.serving_machine import Launch, ServingMachine
from sim_backend.shuttle import ShuttleFlight

# Looking ahead where a return would land (the opponent's judgement): coarse, but its own physics.
_GHOST_STEP_S = 2e-3
_GHOST_HORIZON_S = 10.0


class WouldLand(NamedTuple):
    """Where a flight would first touch the floor, and when on the flight's own clock."""

    x: float
    y: float
    flight_t: float


@dataclass(frozen=True)
class OpponentShot:
    """One shot of the opponent in a rally (shot 0: its serve) and whether it would land in the
    robot's singles court (SPEC: return_success_rate counts only those)."""

    rally: int
    shot: int
    kind: str
    aim: tuple[float, float]
    strike: tuple[float, float, float]
    t_ns: int
    lands_in: bool


class _Shot:
    """One incoming shot (the machine's serve or an opponent's return) and what became of it."""

    __slots__ = (
        "launch", "flight_id", "t0_ns", "rally", "shot", "hit_flight_t", "hit_t_ns", "return_speed", "closest",
        "judged", "would_land", "body_contact", "ghost", "ghost_chassis", "strike",
    )

    def __init__(self, launch: Launch, flight_id: int, t0_ns: int, rally: int, shot: int) -> None:
        self.launch = launch
        self.flight_id = flight_id
        self.t0_ns = t0_ns
        self.rally = rally
        self.shot = shot
        self.hit_flight_t: float | None = None
        self.hit_t_ns: int | None = None
        self.return_speed: float | None = None
        self.closest = math.inf
        self.judged = False  # the opponent has seen how the return crossed the net
        self.would_land: WouldLand | None = None  # if it is playable
        self.strike: Strike | None = None  # where the opponent will take the return
        self.body_contact = False
        # SPEC reachable, of a serve or an opponent's shot: its true flight from the launch (stepped
        # as the real one goes on, judged with the outcome) against the chassis (x, y, vx, vy) then.
        self.ghost: GhostFlight | None = None
        self.ghost_chassis: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


class Referee:
    """The ``PlayJudge`` of a ``PhysicsStepper``: pass it to ``advance_to``."""

    def __init__(self, config: HamletConfig, physics: PhysicsStepper) -> None:
        sim = config.sim
        self._seed = sim.seed
        self._config_aero_length = sim.aero_length_m
        self._physics = physics
        self._machine = ServingMachine(sim, sim.seed)
        self._max_flight_ns = sim.max_flight_s * NS_PER_S
        self._shot: _Shot | None = None
        self._rallies = 0
        self._opponent: Opponent | None = None
        self._opponent_shots: list[OpponentShot] = []
        self._serve: Shot | None = None  # the opponent's serve waiting in the machine
        self._outcomes: list[ServeOutcome] = []
        self._home_before_each = False
        self._home = config.planner.home
        self._reachability = ReachabilityOracle(config)

    def queue_serves(
        self,
        requests: list[ServeRequest],
        home_before_each: bool = False,
        lead_in_s: float | None = None,
        opponent: bool | Opponent = False,
    ) -> None:
        """Launch these serves one after another (cadence: serving_machine.py).

        With ``home_before_each`` the robot is teleported home in the ready pose when the queue
        starts and whenever a serve is resolved, so every serve is an independent trial (a parked
        robot stays parked). With ``opponent`` each serve starts a rally: the simulated opponent
        (opponent.py; ``True``: one with the default mix) plays back every return that would land in
        and that it can reach, each of its shots is one more outcome (``shot`` 1, 2, ...), and the
        rally ends when a shuttle reaches the floor.
        """
        physics = self._physics
        self._home_before_each = home_before_each
        if opponent is True:
            opponent = Opponent(self._seed)
        self._opponent = opponent or None
        if home_before_each and self._shot is None and not physics.robot_parked:
            physics.reset_robot()
        self._machine.queue(list(requests), physics.physics_ns, lead_in_s)

    def start_rally(self, opponent: Opponent, lead_in_s: float) -> None:
        """The opponent serves a new rally ``lead_in_s`` from now (its player back at its base),
        aimed away from where the robot is (it walks back by itself: no reset)."""
        assert self.all_serves_done
        opponent.reset_position()
        rally = self._rallies
        position, serve = opponent.serve(rally, self._physics.robot.chassis_xy, self._config_aero_length)
        self._serve = serve
        request = ServeRequest(serve.kind, rally, position, serve.velocity, None, False)
        self.queue_serves([request], lead_in_s=lead_in_s, opponent=opponent)

    @property
    def outcomes(self) -> list[ServeOutcome]:
        return list(self._outcomes)

    @property
    def opponent_shots(self) -> list[OpponentShot]:
        return list(self._opponent_shots)

    @property
    def all_serves_done(self) -> bool:
        return self._machine.idle and self._shot is None

    @property
    def serves_pending(self) -> int:
        return self._machine.pending + (self._shot is not None)

    # -- the judge's two calls per physics step --------------------------------------------------
    def no_shuttle(self, t_ns: int) -> None:
        launch = self._machine.due(t_ns)
        if launch is not None:
            # Independent trials meet the air of their own moment (SPEC: reachable never depends on
            # the strategy, whose pace sets when the next serve goes); a rally's serve, the hall's.
            air_time_s = launch.air_time_s if self._home_before_each else None
            flight_id = self._physics.launch(launch.state, launch.aero_length_m, launch.traits, launch.wobble, air_time_s)
            self._shot = _Shot(launch, flight_id, t_ns, self._rallies, 0)
            self._shot.ghost, self._shot.ghost_chassis = self._launch_ghost()
            self._rallies += 1
            serve, self._serve = self._serve, None
            if serve is not None and self._opponent is not None:
                self._record_opponent_shot(self._shot, serve, launch.state[:3], t_ns)

    def _launch_ghost(self) -> tuple[GhostFlight, tuple[float, float, float, float]]:
        """The launch just made and the state the robot starts it in: home at rest for independent
        trials (whatever the strategy did, or the parked robot of ``none``), else where the robot
        truly is."""
        flight = self._physics.flight
        assert flight is not None
        if self._home_before_each:
            return GhostFlight(flight), (self._home[0], self._home[1], 0.0, 0.0)
        chassis = self._physics.robot.true_chassis_state()
        return GhostFlight(flight), (chassis.x, chassis.y, chassis.vx, chassis.vy)

    def _reachable(self, shot: _Shot) -> bool | None:
        if shot.ghost is None:
            return None
        x, y, vx, vy = shot.ghost_chassis
        return self._reachability.reachable(shot.ghost, (x, y), (vx, vy))

    def shuttle_moved(self, step: ShuttleStep) -> None:
        shot = self._shot
        assert shot is not None
        if shot.ghost is not None:
            shot.ghost.keep_up((step.step_end_ns - shot.t0_ns) / NS_PER_S)
        if step.racket_distance_m is not None:
            shot.closest = min(shot.closest, step.racket_distance_m)
        strike = step.strike
        if strike is not None:
            shot.hit_flight_t = strike.flight_t
            shot.hit_t_ns = strike.t_ns
            shot.return_speed = strike.return_speed_mps
        if step.body_contact:
            shot.body_contact = True
        if not step.alive:
            self._resolve(step.segment.t_end_ns)
        elif step.step_end_ns - shot.t0_ns > self._max_flight_ns:
            self._resolve(step.step_end_ns)
        elif self._opponent is not None and self._physics.phase is ShuttlePhase.RETURNED:
            self._opponent_turn(step.step_end_ns)

    def _record_opponent_shot(self, shot: _Shot, played: Shot, strike: tuple[float, ...], t_ns: int) -> None:
        flight = self._physics.flight
        assert flight is not None
        land = ghost_path(flight)[1]
        lands_in = land is not None and -HALF_LENGTH <= land.x < 0.0 and abs(land.y) <= HALF_WIDTH_SINGLES
        self._opponent_shots.append(OpponentShot(
            shot.rally, shot.shot, played.kind, played.aim, (float(strike[0]), float(strike[1]), float(strike[2])), t_ns, lands_in,
        ))

    # -- outcomes --------------------------------------------------------------------------------
    def _outcome(self, shot: _Shot, flight: ShuttleFlight, success: bool, landing: tuple[float, float] | None,
                 landing_t: float | None, clearance: float | None) -> ServeOutcome:
        launch = shot.launch
        return ServeOutcome(
            scenario=launch.request.scenario,
            trial=launch.request.trial,
            hit=shot.hit_flight_t is not None,
            success=success,
            landing=landing,
            flight_id=shot.flight_id,
            launch_t_ns=shot.t0_ns,
            aero_length_m=launch.aero_length_m,
            hit_t_ns=shot.hit_t_ns,
            landing_t_ns=None if landing_t is None else shot.t0_ns + round(landing_t * NS_PER_S),
            return_speed_mps=shot.return_speed,
            net_clearance_m=clearance,
            net_contact=flight.net_contact,
            closest_approach_m=None if math.isinf(shot.closest) else shot.closest,
            rally=shot.rally,
            shot=shot.shot,
            body_contact=shot.body_contact,
            reachable=self._reachable(shot),
            shot_type=launch.request.shot if shot.shot == 0 else None,  # the opponent's kinds: its own business
        )

    def _resolve(self, t_ns: int) -> None:
        """The shuttle is down (or timed out): the shot's outcome, and the serve (rally) is over."""
        physics, shot = self._physics, self._shot
        flight = physics.flight
        assert flight is not None and shot is not None
        success, landing, clearance = classify(flight, shot.hit_flight_t)
        self._outcomes.append(self._outcome(shot, flight, success, landing, flight.landing_t, clearance))
        physics.end_flight()
        self._shot = None
        self._machine.resolved(t_ns)
        if self._home_before_each and not physics.robot_parked and self._machine.pending:
            physics.reset_robot()

    def _opponent_turn(self, t_ns: int) -> None:
        """While the robot's return flies, the opponent judges it at the net (would it land in?
        where can the player take it?), then strikes it there."""
        flight, shot, opponent = self._physics.flight, self._shot, self._opponent
        assert flight is not None and shot is not None and opponent is not None and shot.hit_flight_t is not None
        if not shot.judged:
            crossed = [c for c in flight.crossings if c.t >= shot.hit_flight_t]
            if not crossed:
                return
            shot.judged = True
            first = crossed[0]
            if first.direction > 0 and first.over and not first.contact:
                samples, land = ghost_path(flight)
                if land is not None and in_designated_area(land.x, land.y):  # going out: let it go
                    shot.would_land = land
                    assert shot.hit_t_ns is not None
                    shot.strike = opponent.plan_strike(samples, shot.hit_t_ns / NS_PER_S, shot.rally, shot.shot + 1)
        land, strike = shot.would_land, shot.strike
        if land is None or strike is None or t_ns / NS_PER_S < strike.t:
            return
        clearance = next(c.clearance_m for c in flight.crossings if c.t >= shot.hit_flight_t)
        self._outcomes.append(self._outcome(shot, flight, True, (land.x, land.y), land.flight_t, clearance))
        position = flight.state[:3]
        played = opponent.shot(position, flight.aero_length, shot.rally, shot.shot + 1, strike.kind,
                               self._physics.robot.chassis_xy)
        opponent.struck(t_ns / NS_PER_S, strike.stance)
        flight_id = self._physics.strike_anew(played.velocity)
        self._shot = _Shot(shot.launch, flight_id, t_ns, shot.rally, shot.shot + 1)
        # The opponent's stroke is this shot's launch: reachable from the robot's state now.
        self._shot.ghost, self._shot.ghost_chassis = self._launch_ghost()
        self._record_opponent_shot(self._shot, played, position, t_ns)


def ghost_path(flight: ShuttleFlight) -> tuple[list[ReturnSample], WouldLand | None]:
    """The rest of this flight as a ghost flies it (same physics, hall time) and where (and when, on
    the flight's clock) it would first touch the floor."""
    ghost = flight.copy()
    samples = [ReturnSample(ghost.t_origin + ghost.t, *ghost.state[:3])]
    while ghost.advance(_GHOST_STEP_S) and ghost.t - flight.t < _GHOST_HORIZON_S:
        samples.append(ReturnSample(ghost.t_origin + ghost.t, *ghost.state[:3]))
    if ghost.landing is None or ghost.landing_t is None:
        return samples, None
    return samples, WouldLand(ghost.landing[0], ghost.landing[1], ghost.landing_t)
