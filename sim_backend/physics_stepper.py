"""The physics on its fixed grid: the manual clock, the shuttle, the robot, the cameras' exposures.

``advance_to(t_ns, judge)`` steps the physics up to ``t_ns`` and sets the clock there: the shuttle
at ``sim.physics_hz`` (RK4, racket sweep, body, net and floor), the robot in pybullet (DIRECT)
every ``physics_hz / robot_hz`` of those steps, the camera exposures at their own instants.
Because the grid does not depend on how ``advance_to`` is called, a seed gives the same run
whether the daemon advances 5 ms at a time or a test 10 s. Between grid points the shuttle is where
the last grid point left it (at most one physics step old), the robot's published state at most
one robot step old.

Who launches a shuttle and when its play is over is not physics: the ``PlayJudge`` (the referee)
is called at two fixed points of every step, and answers through ``launch``, ``strike_anew`` and
``end_flight``.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Iterator, Sequence
from fractions import Fraction
from typing import NamedTuple, Protocol

import numpy as np

from calibration.rig_file import load_rig
from hamletd.config import HamletConfig
from hamletd.core.clock import NS_PER_S, ManualClock
from hamletd.core.physical_constants import GRAVITY
from hamletd.core.robot_model import RACKET_HEAD_SEMI_AXES
from hamletd.core.truth import ShuttlePhase
from sim_backend.bullet import pybullet as p, ray_test, ray_test_batch
from sim_backend.camera_model import StereoProjector
from sim_backend.cameras import CameraSimulator
from sim_backend.court_scene import build_court
from sim_backend.racket_contact import FacePose, RacketMotion, find_contact, hit_coefficients, stroke_velocity
from sim_backend.robot import SimRobot
from hamletd.core.flight_numerics import hermite_state
from sim_backend.shuttle import CORK_RADIUS_M, NOMINAL, SHUTTLE_MASS_KG, LaunchWobble, ShuttleFlight, ShuttleTraits, Turnover, Wind

# Off the court behind the robot's back corner, beyond the reach of any serve (SPEC --strategy none).
PARK_XY = (-8.3, -4.3)
# The racket face is tracked (a pybullet query per robot step) while the shuttle is this close.
_TRACK_RANGE_M = 3.5
# Slack of the near-racket test on top of the distance shuttle and head can close in a step.
_NEAR_SLACK_M = 0.25
# Effort-driven joints leave the solver only joint limits and contacts: a few iterations do.
_PHYSICS_SOLVER_ITERATIONS = 10
# A shuttle striking the robot anywhere but the strings: feathers and cork on metal, a dead bounce.
_BODY_RESTITUTION = 0.3
_BODY_SPEED_KEPT = 0.5
_BODY_STANDOFF_M = 0.01
# A sphere holding the whole robot (arm stretched up: 2.4 m), for the cameras' occlusion test.
_ROBOT_CENTRE_Z = 1.2
_ROBOT_RADIUS_M = 1.7

ShuttleState = tuple[float, float, float, float, float, float]


class FlightSegment(NamedTuple):
    """The shuttle's path through one physics step; it ends early if the shuttle landed inside it."""

    t_start_ns: int
    start: ShuttleState
    t_end_ns: int
    end: ShuttleState


class RacketStrike(NamedTuple):
    """The robot's racket struck the shuttle."""

    flight_t: float  # on the flight's own clock
    t_ns: int
    return_speed_mps: float


class ShuttleStep(NamedTuple):
    """What one physics step did to the shuttle, for the judge."""

    segment: FlightSegment
    step_end_ns: int
    alive: bool  # still in the air at the step's end
    racket_distance_m: float | None  # shuttle to racket face centre at the step's end, while it is tracked
    strike: RacketStrike | None
    body_contact: bool  # struck the robot's frame, arm or body instead of the strings


class PlayJudge(Protocol):
    """Decides what is in play; the stepper calls it at fixed points of every physics step."""

    def no_shuttle(self, t_ns: int) -> None:
        """No shuttle is in play at the start of the step from ``t_ns``: it may ``launch`` one."""
        ...

    def shuttle_moved(self, step: ShuttleStep) -> None:
        """The shuttle went through one step: the judge may ``end_flight`` or ``strike_anew``."""
        ...


class PhysicsStepper:
    def __init__(self, config: HamletConfig) -> None:
        sim = config.sim
        self._config = config
        self.clock = ManualClock(0)
        robot_seq, camera_seq, stroke_seq = np.random.SeedSequence(sim.seed).spawn(3)
        self._stroke_rng = np.random.default_rng(stroke_seq)
        # The reality gap's own generators (the streams above stay as they were): the hall's air,
        # and each hit's restitution and friction.
        self.wind = None
        if sim.wind_mps > 0.0 or sim.wind_gust_mps > 0.0:
            air = np.random.default_rng([sim.seed, zlib.crc32(b"hall air")])
            self.wind = Wind.draw(sim.wind_mps, sim.wind_gust_mps, sim.wind_gust_period_s, air)
        self._contact_rng = np.random.default_rng([sim.seed, zlib.crc32(b"racket contact")])
        rate = Fraction(str(sim.physics_hz))
        self._num, self._den = rate.numerator, rate.denominator
        self._robot_every = int(round(sim.physics_hz / sim.robot_hz))
        self._robot_dt = 1.0 / sim.robot_hz
        self._client = p.connect(p.DIRECT)
        self._closed = False
        try:
            p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=self._client)
            p.setTimeStep(self._robot_dt, physicsClientId=self._client)
            p.setPhysicsEngineParameter(numSolverIterations=_PHYSICS_SOLVER_ITERATIONS, physicsClientId=self._client)
            self.court = build_court(self._client)
            self.robot = SimRobot(self._client, config.resolve_path(config.chassis.active.urdf), config, np.random.default_rng(robot_seq))
            rig = load_rig(config.resolve_path(config.cameras.calibration))
            self.projector = StereoProjector(rig)
            self._camera_centres = [c.tolist() for c in self.projector.centres]
            self.cameras = CameraSimulator(config, self.projector, np.random.default_rng(camera_seq), self._occluded)
        except BaseException:
            self.close()
            raise
        self._n = 0
        self._t_ns = 0
        self._next_ns = self._step_time(1)
        self.flight: ShuttleFlight | None = None  # the shuttle in play
        self.phase = ShuttlePhase.INCOMING
        self.flight_id = 0  # of the shuttle in play (or the last one); counts every launch and stroke anew
        self.robot_parked = False
        self._motion: RacketMotion | None = None
        self._face_cache: tuple[int, FacePose] | None = None  # (t_ns, FacePose) after the last robot step
        self._semi_axes = RACKET_HEAD_SEMI_AXES
        self._head_reach = max(RACKET_HEAD_SEMI_AXES)
        self.reset_robot()

    def close(self) -> None:
        """Release the pybullet connection; idempotent."""
        if not self._closed:
            self._closed = True
            p.disconnect(physicsClientId=self._client)

    # -- time ------------------------------------------------------------------------------------
    @property
    def physics_ns(self) -> int:
        """Time of the last physics step (<= the clock)."""
        return self._t_ns

    def _step_time(self, n: int) -> int:
        return (n * NS_PER_S * self._den) // self._num

    def grid_after(self, until_ns: int) -> Iterator[int]:
        """The physics grid's times after the last step, up to ``until_ns`` (a ghost flight's steps)."""
        n = self._n + 1
        while (t := self._step_time(n)) <= until_ns:
            yield t
            n += 1

    def advance_to(self, t_ns: int, judge: PlayJudge) -> None:
        """Step everything up to ``t_ns`` and set the clock there."""
        if t_ns < self.clock.now_ns():
            raise ValueError(f"advance_to({t_ns}) is in the past (now {self.clock.now_ns()})")
        while self._next_ns <= t_ns:
            self._physics_step(judge)
        self.clock.set(t_ns)

    # -- the shuttle in play (the judge's hands) --------------------------------------------------
    def launch(
        self, state: Sequence[float], aero_length_m: float, traits: ShuttleTraits = NOMINAL, wobble: LaunchWobble | None = None,
        air_time_s: float | None = None,
    ) -> int:
        """A new shuttle in the air from ``state`` (now, in the hall's air); returns its flight id.
        ``air_time_s``: the shuttle meets the air of that moment instead of now's (an independent
        trial's, the same whenever it is launched)."""
        self.flight_id += 1
        if self.wind is not None:
            wind = self.wind if air_time_s is None else self.wind.shifted(self._t_ns / NS_PER_S, air_time_s)
            traits = ShuttleTraits(traits.high_speed_gain, traits.asymmetry, traits.asymmetry_phase, wind)
        self.flight = ShuttleFlight(state, aero_length_m, traits, self._t_ns / NS_PER_S, wobble)
        self.phase = ShuttlePhase.INCOMING
        return self.flight_id

    def strike_anew(self, velocity: Sequence[float]) -> int:
        """Someone off the robot (the opponent) strikes the shuttle where it is: a new flight from
        there, turning over as after any racket stroke; returns its flight id."""
        flight = self.flight
        assert flight is not None
        position = flight.state[:3]
        v_in = np.array(flight.state[3:])
        v_out = np.array(velocity)
        sim = self._config.sim
        shot = ShuttleFlight((*position, *v_out), flight.aero_length, flight.traits, flight.t_origin + flight.t)
        shot.stroke(v_out, Turnover.after_stroke(v_in, v_out, self._stroke_rng, sim.turnover_s, sim.oscillation_s))
        self.flight_id += 1
        self.flight = shot
        self.phase = ShuttlePhase.INCOMING
        self._motion = None
        return self.flight_id

    def end_flight(self) -> None:
        """The shuttle is out of play (down, or timed out)."""
        self.flight = None
        self._motion = None

    # -- robot -----------------------------------------------------------------------------------
    def reset_robot(
        self, xy: tuple[float, float] | None = None, alpha: float = 0.0, q: tuple[float, ...] | np.ndarray | None = None
    ) -> None:
        """Teleport the robot (independent trials): default home and ready pose. Un-parks it."""
        xy = self._config.planner.home if xy is None else xy
        q = self._config.arm.ready_pose if q is None else q
        self.robot.reset((float(xy[0]), float(xy[1])), float(alpha), np.asarray(q, dtype=float), self._t_ns)
        self.robot_parked = False
        self._motion = None
        self._face_cache = None

    def park_robot_off_court(self) -> None:
        """Take the robot out of play (SPEC --strategy none): behind the back corner, its commands
        ignored and its racket out of contact, until ``reset_robot``."""
        self.reset_robot(PARK_XY, 0.0)
        self.robot_parked = True

    def robot_contacts(self) -> set[str]:
        """What the robot touches now, of "floor", "net" and "post" (training penalties, tests)."""
        c, body, court = self._client, self.robot.body, self.court
        touched = set()
        for name, other in (("floor", court.floor), ("net", court.net), ("post", court.posts[0]), ("post", court.posts[1])):
            if p.getContactPoints(bodyA=body, bodyB=other, physicsClientId=c):
                touched.add(name)
        return touched

    # -- the physics step ------------------------------------------------------------------------
    def _physics_step(self, judge: PlayJudge) -> None:
        n = self._n
        t0 = self._t_ns
        t1 = self._next_ns
        if self.flight is None:
            judge.no_shuttle(t0)
        if n % self._robot_every == 0:
            self._robot_step(t0)
        segment = None
        if self.flight is not None:
            step = self._flight_step(t0, t1)
            segment = step.segment
            judge.shuttle_moved(step)
        cameras = self.cameras
        while cameras.next_exposure_ns <= t1:
            cameras.expose(self._shuttle_at(cameras.next_exposure_ns, segment) if cameras.streaming else None)
        robot = self.robot
        if robot.state_ns != robot.step_end_ns:
            robot.publish_until(t1)
        self._n = n + 1
        self._t_ns = t1
        self._next_ns = self._step_time(n + 2)

    def _robot_step(self, t0: int) -> None:
        robot = self.robot
        flight = self.flight
        track = False
        if flight is not None and self.phase is ShuttlePhase.INCOMING and not self.robot_parked:
            cx, cy = robot.chassis_xy
            track = math.hypot(flight.state[0] - cx, flight.state[1] - cy) < _TRACK_RANGE_M
        if not track:
            robot.step(t0, self._robot_dt)
            self._motion = None
            self._face_cache = None
            return
        cache = self._face_cache
        start = cache[1] if cache is not None and cache[0] == t0 else robot.face_pose()
        robot.step(t0, self._robot_dt)
        end = robot.face_pose()
        self._face_cache = (robot.step_end_ns, end)
        self._motion = RacketMotion(t0 / NS_PER_S, start, robot.step_end_ns / NS_PER_S, end)

    def _flight_step(self, t0: int, t1: int) -> ShuttleStep:
        """One shuttle step from t0 to t1 (ns)."""
        flight = self.flight
        assert flight is not None
        h = (t1 - t0) / NS_PER_S
        s0 = flight.state
        t_before = flight.t
        motion = self._motion
        if motion is not None and self.phase is ShuttlePhase.INCOMING:
            before = flight.snapshot()  # to go back to the contact, if there is one
            racket = self._racket_interaction(flight, motion, before, s0, t0, h, flight.advance(h))
            alive, distance, strike, body_contact = racket
        else:
            alive, distance, strike, body_contact = flight.advance(h), None, None, False
        t_end = t1 if alive else t0 + round((flight.t - t_before) * NS_PER_S)  # landed inside the step
        segment = FlightSegment(t0, s0, t_end, flight.state)
        if self.phase is not ShuttlePhase.DEAD and flight.crossings and flight.crossings[-1].contact:
            self.phase = ShuttlePhase.DEAD  # caught by the net: out of play, whoever hit it
        return ShuttleStep(segment, t1, alive, distance, strike, body_contact)

    def _racket_interaction(
        self, flight: ShuttleFlight, motion: RacketMotion, before: tuple, s0: ShuttleState, t0: int, h: float, alive: bool
    ) -> tuple[bool, float, RacketStrike | None, bool]:
        """The swept contact test, and a stroke if it hits, else the body test: (alive, distance to
        the racket face centre at the step's end, the strike, whether the body was struck)."""
        s1 = flight.state
        ta = t0 / NS_PER_S
        tb = ta + (flight.t - before[1])
        c0 = motion.centre_at(ta)
        c1 = motion.centre_at(tb)
        distance = math.dist(s1[:3], c1)
        reach = (math.sqrt(s0[3] ** 2 + s0[4] ** 2 + s0[5] ** 2) + motion.max_point_speed) * h + _NEAR_SLACK_M
        contact = None
        if math.dist(s0[:3], c0) <= reach + self._head_reach:
            contact = find_contact(motion, ta, np.array(s0[:3]), tb, np.array(s1[:3]), self._semi_axes, CORK_RADIUS_M)
        if contact is None:
            cx, cy = self.robot.chassis_xy
            struck = not _segment_clear(s0, s1, (cx, cy, _ROBOT_CENTRE_Z)) and self._body_contact(flight, s0, s1)
            return flight.in_air, distance, None, struck
        sim = self._config.sim
        flight.restore(before)
        flight.advance(contact.t - ta)
        v_in = np.array(flight.state[3:])
        e, mu = hit_coefficients(
            contact.local, self._semi_axes, sim.racket_restitution, sim.racket_friction, sim.racket_restitution_spread,
            sim.racket_friction_spread, sim.racket_sweet_spot_falloff, self._contact_rng,
        )
        v_out = stroke_velocity(v_in, contact.racket_velocity, contact.normal, e, mu)
        turnover = Turnover.after_stroke(v_in, v_out, self._stroke_rng, sim.turnover_s, sim.oscillation_s)
        flight.stroke(v_out, turnover)
        self.robot.apply_impulse(SHUTTLE_MASS_KG * (v_in - v_out), contact.point)
        self.phase = ShuttlePhase.RETURNED
        strike = RacketStrike(flight.t, int(round(contact.t * NS_PER_S)), float(np.linalg.norm(v_out)))
        alive = flight.advance(tb - contact.t) if tb > contact.t else flight.in_air
        return alive, distance, strike, False

    def _body_contact(self, flight: ShuttleFlight, s0: ShuttleState, s1: ShuttleState) -> bool:
        """Did the shuttle's path go through the robot's frame, arm or body (not the strings)? Then
        it bounces off softly and is out of play."""
        hit = ray_test(s0[:3], s1[:3], self._client)
        if hit.body != self.robot.body:
            return False
        if hit.link == self.robot.racket_link:
            # The head's collision box holds the strings: those are the swept face test's.
            face = self.robot.face_pose()
            local = face.rotation.T @ (np.array(hit.position) - np.array(face.centre))
            a, b = self._semi_axes
            if (local[0] / (a + CORK_RADIUS_M)) ** 2 + (local[1] / (b + CORK_RADIUS_M)) ** 2 <= 1.0:
                return False
        normal = np.array(hit.normal)
        v = np.array(s1[3:])
        vn = float(v @ normal)
        if vn < 0.0:
            v = v - (1.0 + _BODY_RESTITUTION) * vn * normal
        point = np.array(hit.position) + _BODY_STANDOFF_M * normal
        flight.state = (*point.tolist(), *(_BODY_SPEED_KEPT * v).tolist())
        flight.turnover = None
        self.phase = ShuttlePhase.DEAD
        return True

    # -- cameras ---------------------------------------------------------------------------------
    def _shuttle_at(self, t_ns: int, segment: FlightSegment | None) -> tuple[tuple, tuple] | None:
        """The shuttle's position and velocity at an exposure inside this step, if it is flying
        (plain floats: the cameras' per-exposure path is plain-float arithmetic)."""
        if segment is None:
            return None
        ta, sa, tb, sb = segment
        if t_ns > tb:
            return None  # landed before the exposure
        if t_ns == tb or tb == ta:
            state = sb
        else:
            state = hermite_state(sa, sb, (tb - ta) / NS_PER_S, (t_ns - ta) / (tb - ta))
        return state[:3], state[3:]

    def _occluded(self, point: Sequence[float]) -> tuple[bool, bool]:
        """Is the robot between each camera and ``point``? (a ray test when it could be)"""
        target = [float(point[0]), float(point[1]), float(point[2])]
        cx, cy = self.robot.chassis_xy
        centre = (cx, cy, _ROBOT_CENTRE_Z)
        left, right = self._camera_centres
        if _segment_clear(left, target, centre) and _segment_clear(right, target, centre):
            return False, False
        hits = ray_test_batch(self._camera_centres, [target, target], self._client)
        body = self.robot.body
        return hits[0].body == body, hits[1].body == body


def _segment_clear(a: Sequence[float], b: Sequence[float], centre: tuple[float, float, float]) -> bool:
    """The segment a-b (the first three coordinates of each: positions or states) passes farther
    than the robot's bounding radius from its centre."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ox, oy, oz = centre[0] - a[0], centre[1] - a[1], centre[2] - a[2]
    length2 = dx * dx + dy * dy + dz * dz
    s = 0.0 if length2 == 0.0 else min(1.0, max(0.0, (ox * dx + oy * dy + oz * dz) / length2))
    ex, ey, ez = ox - s * dx, oy - s * dy, oz - s * dz
    return ex * ex + ey * ey + ez * ez > _ROBOT_RADIUS_M * _ROBOT_RADIUS_M
