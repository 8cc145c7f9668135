"""The arm policy's training environment: one incoming shot per episode, Gymnasium API, on the daemon.

The whole daemon runs as on the robot under ``--sim`` (``build_daemon`` on the pybullet backend,
lockstep): perception on the simulated cameras, eq. 1, the chassis planner and controller with
the simulator's chassis noise, the observation builder and the safety layer. The environment's
agent takes the place of the ONNX model: at every control tick of a flight the ControlStage asks
its teacher to observe (``_EnvTeacher.observe``), and there the daemon's thread hands the
observation (and pi^_PM's label, the privileged teacher's action) to ``step`` and waits for the
action, which the stage's learned path then runs through the safety layer exactly like an ONNX
output (``_ActionPolicy.infer``). The daemon lives in its own thread only to be paused there; the
two threads strictly alternate, so a seed gives the same episode every time.

An episode is one launch (drawn from the flight dataset) from the serve to its outcome: hit,
success or miss. When the safety layer refuses an output, pi_PM takes the flight over (as in the
daemon) and the agent's episode ends there with the unsafe-action penalty; the outcome of that
flight is not the agent's. With ``teacher_drives`` (reset option, DAgger's mixture) pi^_PM drives
the flight and the steps carry its actions.

Domain randomisation: ``reset(seed=...)`` (and every ``episodes_per_world`` episodes) builds a new
world whose [sim] knobs are drawn from the given ranges around the config's preset, with its own
noise seed; the serving machine's per-shot jitter (L, speed, angle) varies every episode.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from hamletd.config import HamletConfig
from hamletd.control.stage import ControlStage
from hamletd.control.teacher import PrivilegedTeacher
from hamletd.core.blackboard import NullTelemetry
from hamletd.core.executive import Loop
from hamletd.core.robot_model import NUM_JOINTS
from hamletd.core.stage import Stage
from hamletd.core.truth import ShuttlePhase, TruthSource
from hamletd.wiring.daemon import build_daemon, run_coroutine
from policies.flight_data import Flight
from policies.rewards import RewardTerms, StepState, reward_terms_outcome, reward_terms_step
from sim_backend.backend import build_backend
from sim_backend.scenarios import ServeRequest

HISTORY = 8
_LEAD_IN_S = 0.3  # serve this long after an episode starts: perception and the planner are at rest by then


@dataclass
class _Handoff:
    kind: str  # "obs" or "outcome"
    observation: np.ndarray | None = None
    label: np.ndarray | None = None  # pi^_PM's action at this observation
    label_valid: bool = False  # the shuttle is still incoming (after the stroke pi^_PM only goes home)
    outcome: Any = None


class _Channel:
    """The two threads' strict alternation: one waits while the other runs."""

    def __init__(self) -> None:
        self.to_env: queue.Queue[_Handoff | BaseException] = queue.Queue(maxsize=1)
        self.to_daemon: queue.Queue[Any] = queue.Queue(maxsize=1)


_STOP = object()


class _EnvTeacher(PrivilegedTeacher):
    """pi^_PM (the privileged teacher) whose observe() is the environment's pause point."""

    def __init__(self, truth: TruthSource, hit_height_m: float, channel: _Channel, world_stop: "threading.Event", velocity_limit: np.ndarray) -> None:
        super().__init__(truth, hit_height_m)
        self.velocity_limit = velocity_limit
        self._channel = channel
        self._stopping = world_stop
        self.episode_open = False
        self.teacher_drives = False
        self.action = np.zeros(NUM_JOINTS)
        self.executive = None

    def drives(self, flight_id: int) -> bool:
        return self.teacher_drives or not self.episode_open

    def observe(self, t_ns: int, flight_id: int, observation: np.ndarray, teacher_qd: np.ndarray) -> None:
        if not self.episode_open or self._stopping.is_set():
            return
        truth = self.truth.shuttle_truth()
        incoming = truth is not None and truth.phase is ShuttlePhase.INCOMING
        # The label is what the safety layer would let pi^_PM send: within the joints' speed limits.
        label = np.clip(teacher_qd, -self.velocity_limit, self.velocity_limit).astype(np.float32)
        self._channel.to_env.put(_Handoff("obs", observation, label, incoming))
        reply = self._channel.to_daemon.get()
        if reply is _STOP:
            self._stop()
            return
        self.action = np.asarray(reply, dtype=float)

    def _stop(self) -> None:
        self._stopping.set()
        self.episode_open = False
        if self.executive is not None:
            self.executive.request_stop()


class _ActionPolicy:
    """The ControlStage's learned policy: the action ``step`` handed over at this tick's observe()."""

    def __init__(self, teacher: _EnvTeacher) -> None:
        self._teacher = teacher

    def infer(self, observation: np.ndarray) -> np.ndarray:
        return self._teacher.action


class _OutcomeWatch(Stage):
    """After each control tick: a resolved shot ends the episode; the daemon waits for the next serve."""

    name = "train_outcomes"

    def __init__(self, world, teacher: _EnvTeacher, channel: _Channel, stopping: threading.Event) -> None:
        self._world, self._teacher, self._channel, self._stopping = world, teacher, channel, stopping
        self._seen = 0

    def step(self, t_ns: int) -> None:
        outcomes = self._world.referee.outcomes
        if len(outcomes) == self._seen or self._stopping.is_set():
            return
        self._seen = len(outcomes)
        self._teacher.episode_open = False
        self._channel.to_env.put(_Handoff("outcome", outcome=outcomes[-1]))
        reply = self._channel.to_daemon.get()  # the next launch is queued by the env meanwhile
        if reply is _STOP:
            self._teacher._stop()


@dataclass
class _World:
    backend: Any
    daemon: Any
    control: ControlStage
    teacher: _EnvTeacher
    channel: _Channel
    thread: threading.Thread
    stopping: threading.Event
    episodes: int = 0
    errors: list[BaseException] = field(default_factory=list)


class FlightDraw:
    """Which launch an episode plays: a shot type by its weight, then one of its flights uniformly.
    No weights: every flight equally likely (the dataset's own mix, half of it serves)."""

    def __init__(self, flights: list[Flight], shot_weights: dict[str, float] | None = None) -> None:
        self.flights = flights
        weights = {s: w for s, w in (shot_weights or {}).items() if w > 0.0}
        self._by_shot: dict[str, list[Flight]] = {}
        for flight in flights:
            self._by_shot.setdefault(flight.shot, []).append(flight)
        missing = sorted(s for s in weights if s not in self._by_shot)
        if missing:
            raise ValueError(f"shot_weights: no flight of type {', '.join(missing)}")
        self._shots = sorted(weights)
        total = sum(weights.values())
        self._probabilities = np.array([weights[s] / total for s in self._shots])

    def __call__(self, rng: np.random.Generator) -> Flight:
        if not self._shots:
            return self.flights[int(rng.integers(len(self.flights)))]
        of_shot = self._by_shot[self._shots[int(rng.choice(len(self._shots), p=self._probabilities))]]
        return of_shot[int(rng.integers(len(of_shot)))]


class HamletArmEnv(gym.Env):
    """Observation: the policy input (8, 8) float32; action: the 5 joint velocity commands (rad/s)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        config: HamletConfig,
        flights: list[Flight],
        reward_weights: dict[str, float],
        randomisation: dict[str, tuple[float, float]] | None = None,
        episodes_per_world: int = 20,
        chassis_profiles: list[str] | None = None,
        shot_weights: dict[str, float] | None = None,
        scope: str = "every_hit",
        seed: int = 0,
    ) -> None:
        if not flights:
            raise ValueError("HamletArmEnv needs at least one flight")
        self._draw_flight = FlightDraw(flights, shot_weights)
        # ``scope`` is the daemon's [policy] scope in the episodes: "every_hit" trains the policy on every
        # hit; "paper_rule" ends an episode where the daemon would hand the flight to pi_PM.
        self.config = config.with_overrides(drivers={"backend": "sim"}, arm={"strategy": "model"}, policy={"scope": scope})
        self.weights = dict(reward_weights)
        self.randomisation = dict(randomisation or {})
        self.episodes_per_world = episodes_per_world
        self.chassis_profiles = list(chassis_profiles or [])
        limits = self._velocity_limits()
        self.velocity_limit = limits
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (HISTORY, NUM_JOINTS + 3), np.float32)
        self.action_space = gym.spaces.Box(-limits.astype(np.float32), limits.astype(np.float32), (NUM_JOINTS,), np.float32)
        self._world: _World | None = None
        self._rng = np.random.default_rng(seed)
        self._world_seed = seed
        self._last: _Handoff | None = None
        self._state: StepState | None = None
        self._flight: Flight | None = None
        self._fallbacks_at_start = 0
        self._handovers_at_start = 0
        self._teacher_drives = False
        self.skipped_launches = 0  # launches resolved before the daemon ever observed the shuttle

    def _velocity_limits(self) -> np.ndarray:
        from hamletd.control.kinematics import ArmKinematics

        return ArmKinematics(self.config.resolve_path(self.config.arm.urdf)).limits.velocity.copy()

    # ------------------------------------------------------------------ the world
    def _world_config(self) -> HamletConfig:
        """The config's world with this world's noise seed and knobs drawn from the ranges."""
        sim = self.config.sim
        knobs: dict[str, Any] = {"seed": int(self._rng.integers(0, 2**31 - 1)), "serve_lead_in_s": _LEAD_IN_S}
        for name, (lo, hi) in sorted(self.randomisation.items()):
            knobs[name] = float(getattr(sim, name)) * float(self._rng.uniform(lo, hi))
        overrides: dict[str, Any] = {"sim": knobs}
        if self.chassis_profiles:
            overrides["chassis"] = {"profile": self.chassis_profiles[int(self._rng.integers(len(self.chassis_profiles)))]}
        return self.config.with_overrides(**overrides)

    def _open_world(self) -> None:
        self._close_world()
        config = self._world_config()
        backend = build_backend(config)
        channel = _Channel()
        stopping = threading.Event()
        teacher = _EnvTeacher(backend.world.truth, config.planner.H_b, channel, stopping, self.velocity_limit)
        watch = _OutcomeWatch(backend.world, teacher, channel, stopping)
        daemon = build_daemon(config, backend, NullTelemetry(), mode="run", teacher=teacher,
                              extra_loops=[Loop(watch.name, config.loops.control_hz, [watch])])
        teacher.executive = daemon.executive
        control = daemon.control
        # The stage's learned path, which the daemon gives an ONNX runtime: here the env's action.
        control.policy = _ActionPolicy(teacher)
        backend.open()
        world = _World(backend, daemon, control, teacher, channel, None, stopping)  # type: ignore[arg-type]

        def serve_forever() -> None:
            reply = channel.to_daemon.get()  # the first launch is queued before the daemon starts
            if reply is _STOP:
                return
            try:
                run_coroutine(daemon.executive.run(None))
            except BaseException as exc:  # handed to the env thread, which raises it
                world.errors.append(exc)
                channel.to_env.put(exc)

        world.thread = threading.Thread(target=serve_forever, name="hamlet-env-daemon", daemon=True)
        world.thread.start()
        self._world = world

    def _close_world(self) -> None:
        world, self._world = self._world, None
        if world is None:
            return
        world.stopping.set()
        world.teacher.episode_open = False
        world.daemon.executive.request_stop()
        while world.thread.is_alive():
            try:
                world.channel.to_daemon.put(_STOP, timeout=0.05)
            except queue.Full:
                pass
            try:  # the daemon may be handing something over right now
                world.channel.to_env.get_nowait()
            except queue.Empty:
                pass
            world.thread.join(timeout=0.05)
        world.backend.close()

    def _receive(self) -> _Handoff:
        assert self._world is not None
        item = self._world.channel.to_env.get()
        if isinstance(item, BaseException):
            raise RuntimeError(f"the simulated daemon failed: {item!r}") from item
        return item

    # ------------------------------------------------------------------ Gymnasium
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._open_world()
        elif self._world is None or self._world.episodes >= self.episodes_per_world:
            self._open_world()
        assert self._world is not None
        if self._state is not None and self._world.teacher.episode_open:
            self._finish_flight()  # the previous episode ended by a fallback: let its flight end
        self._teacher_drives = bool(options.get("teacher_drives", False))
        while True:
            handoff = self._launch()
            if handoff.kind == "obs":
                break
            self.skipped_launches += 1
        self._last = handoff
        self._state = StepState.start(self._world.backend.world, self._world.daemon.board)
        self._fallbacks_at_start = self._world.control.fallbacks
        self._handovers_at_start = self._world.control.off_rule_handovers
        return handoff.observation, self._info(handoff, RewardTerms())

    def _launch(self) -> _Handoff:
        """Queue the next launch and run the daemon to its first observation (or its outcome)."""
        world = self._world
        assert world is not None
        self._flight = self._draw_flight(self._rng)
        flight = self._flight
        request = ServeRequest(flight.name, world.episodes, tuple(flight.position), tuple(flight.velocity), flight.aero_length_m, True)
        world.backend.world.referee.queue_serves([request], home_before_each=True, lead_in_s=_LEAD_IN_S)
        world.episodes += 1
        world.teacher.teacher_drives = self._teacher_drives
        world.teacher.episode_open = True
        world.channel.to_daemon.put(None)
        return self._receive()

    def _finish_flight(self) -> None:
        assert self._world is not None
        self._world.teacher.episode_open = False
        self._world.channel.to_daemon.put(self._world.teacher.action)
        while (handoff := self._receive()).kind != "outcome":
            self._world.channel.to_daemon.put(self._world.teacher.action)

    def step(self, action):
        world, state = self._world, self._state
        assert world is not None and state is not None and self._last is not None, "reset() before step()"
        raw = np.asarray(action, dtype=float).reshape(NUM_JOINTS)
        sent = np.clip(raw, -self.velocity_limit, self.velocity_limit)
        executed = self._last.label.astype(float) if self._teacher_drives else sent
        world.channel.to_daemon.put(sent)
        handoff = self._receive()
        sim = world.backend.world
        terms = reward_terms_step(state, sim, world.daemon.board, world.control.safety, executed, self.weights)
        terminated = refused = handed_over = False
        if world.control.off_rule_handovers > self._handovers_at_start:
            # The hit left the paper's rule and the daemon gave the flight to pi_PM: not the policy's.
            terminated = handed_over = True
            observation = self._last.observation
        elif world.control.fallbacks > self._fallbacks_at_start:
            # The safety layer refused the output: pi_PM took this flight over; the episode is over.
            terms = terms + reward_terms_outcome(None, self.weights, refused=True)
            terminated = refused = True
            observation = self._last.observation
        elif handoff.kind == "outcome":
            terms = terms + reward_terms_outcome(handoff.outcome, self.weights, refused=False)
            terminated = True
            observation = self._last.observation
        else:
            observation = handoff.observation
        if terminated:
            self._state = None if handoff.kind == "outcome" else state
            info = self._info(handoff, terms)
            outcome = handoff.outcome if handoff.kind == "outcome" and not (refused or handed_over) else None
            info.update(hit=bool(outcome is not None and outcome.hit), success=bool(outcome is not None and outcome.success), refused=refused,
                        handed_over=handed_over)
        else:
            self._last = handoff
            info = self._info(handoff, terms)
        return observation, float(terms.total), terminated, False, info

    def _info(self, handoff: _Handoff, terms: RewardTerms) -> dict:
        label = handoff.label if handoff.label is not None else np.zeros(NUM_JOINTS, np.float32)
        return {
            "teacher_action": label,
            "label_valid": bool(handoff.label_valid),
            "teacher_drives": self._teacher_drives,
            "terms": terms.as_dict(),  # the step's weighted reward sub-terms (flat: vector envs stack them)
            "launch": self._flight.name if self._flight is not None else "",
        }

    def close(self) -> None:
        self._close_world()
        super().close()
