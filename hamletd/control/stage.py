"""The daemon's control stages: whole-body control at 200 Hz and the chassis controller.

``ControlStage`` (control loop, after the arm is read): hit selection and the chassis planner on
F^_o (board.prediction) -> board.plan ("plan/chassis"); the arm strategy's velocities ->
board.arm_command ("cmd/arm"), and through the actuation law (``actuation.py``: p_des, v_des,
tau_ff per joint, logged as raw/arm_command) -> arm.write. Planning (IK, the return shot, p_base) runs when there is a usable
prediction and the re-plan interval has passed, not on every tick; the tick itself only evaluates
trajectories, the planner state and the safety layer.

Strategies: "model" runs pi_PM; "learned" runs the ONNX policy through the safety layer with pi_PM
planning alongside, ready to take a swing over the moment an output leaves the envelope, or
(``[policy] scope = "paper_rule"``) once the flight's settled hit is off the paper's rule
(``_hand_over_off_rule``): the policy only ever learned the H_b stroke (README "Training": it
returns none of the reach-band and lower hits, pi_PM about 0.6 of them), so those go to pi_PM for
the rest of the flight. With a
``teacher`` (simulation) pi_PM becomes pi^_PM: it plans the arm on the true flight.

``ChassisControlStage`` (chassis loop): the low-level position controller toward p^_tar during a
flight, toward home between flights.

Neither stage reads a clock or raises on odd input: no prediction, NaNs, a hit out of reach all
end in holding or going home, and the same inputs always give the same commands (replay).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from hamletd.core.devices import ArmInterface, ArmState, ChassisCommand, ChassisInterface, ChassisState
from hamletd.core.blackboard import Blackboard, Telemetry
from hamletd.core.clock import NS_PER_S
from hamletd.config import HamletConfig
from hamletd.control.actuation import ActuatorCommandLog, ArmActuation
from hamletd.control.ball_frame import ball_in_robot_frame
from hamletd.control.chassis_controller import ChassisCommandLog, ChassisController
from hamletd.control.chassis_planner import ChassisPlanner, FlightPlanState
from hamletd.control.hit_selection import ChassisLimits, HitBand, HitSelector, HitTarget, hit_at
from hamletd.control.kinematics import ArmKinematics
from hamletd.control.model_arm import ModelArm
from hamletd.control.policy_observation import ObservationHistory
from hamletd.control.policy_runtime import ArmPolicyRuntime
from hamletd.control.return_shot import ReturnShot, range_table
from hamletd.control.safety import SafetyLayer
from hamletd.control.stroke import Stroke, impact_model_of, plan_stroke, stroke_for_shot
from hamletd.control.teacher import PrivilegedTeacher
from hamletd.core.errors import ConfigError
from hamletd.core.messages import ArmCommandMsg, FlightPrediction
from hamletd.core.reach import reach_band
from hamletd.core.robot_model import JOINT_NAMES, NUM_JOINTS
from hamletd.core.stage import Stage
from hamletd.core.topics import CMD_ARM, PLAN_CHASSIS, RAW_ARM_COMMAND, RAW_CHASSIS_COMMAND

log = logging.getLogger(__name__)

_ZERO = np.zeros(NUM_JOINTS)
_EARLY_T_AVAIL_S = 0.5  # before this much time is left, re-plan at a third of the rate
_SHOT_REUSE_M = 0.05  # a hit point this close to the last one keeps its return shot
# A hit kept on the paper's rule stays at H_b exactly; a lower point is the frozen target's
# refinement toward a racket the chassis left short, which the policy has never returned.
_RULE_HEIGHT_TOL_M = 0.05
# The chassis walks home this long after t_h: past the contact (a committed t_h is within tens of
# ms of it), while the arm's plan still holds for its follow-through (the planner's
# _HOLD_AFTER_HIT_S, 0.3 s). In a rally the opponent strikes within a second of the robot's
# stroke: time spent standing is ground the next shot must make up.
_RECOVER_AFTER_HIT_S = 0.1


def _same_shot_inputs(a: HitTarget, b: HitTarget) -> bool:
    return float(np.max(np.abs(a.p - b.p))) < _SHOT_REUSE_M and abs(a.aero_length - b.aero_length) < 0.01 * b.aero_length


class _StrokeCache:
    """The stroke for a hit, the return shot (the expensive part) re-used while the hit point
    stays within a few centimetres: that moves the landing by as much, well inside the area."""

    def __init__(self, config: HamletConfig) -> None:
        self._config = config.arm
        self._impact = impact_model_of(config.arm)
        range_table(config.arm.return_elevation_deg)  # built here, not in the first plan's tick
        self._last: tuple[HitTarget, ReturnShot] | None = None
        self._latest: tuple[HitTarget, Stroke] | None = None  # the last answer, for the same hit asked again

    def stroke(self, hit: HitTarget) -> Stroke:
        latest = self._latest
        if latest is not None and latest[0] is hit:
            return latest[1]  # the arm's phase of a plan asks for the hit the shot's phase did
        last = self._last
        if last is not None and last[0].flight_id == hit.flight_id and _same_shot_inputs(hit, last[0]):
            stroke = stroke_for_shot(hit, last[1], self._impact)
        else:
            guess = last[1].speed if last is not None else 15.0
            stroke = plan_stroke(hit, self._config, self._impact, speed_guess=guess)
            self._last = (hit, stroke.shot)
        self._latest = (hit, stroke)
        return stroke


def _check_poses(config: HamletConfig, kinematics: ArmKinematics) -> None:
    """The configured poses must lie inside the URDF's joint ranges (one line naming the field)."""
    lim = kinematics.limits
    label = config.source or "config"
    for key in ("ready_pose", "hit_posture", "low_hit_posture"):
        pose = np.asarray(getattr(config.arm, key), dtype=float)
        for name, value, lo, hi in zip(JOINT_NAMES, pose, lim.lower, lim.upper):
            if not lo <= value <= hi:
                raise ConfigError(f"{label}: arm.{key}: {name} {value:g} outside the URDF range [{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class _PlanInProgress:
    """A plan between its phases: after the hit (only ``hit``), after the shot (``stroke`` set),
    after the chassis (``chassis`` set: the planner's p_base, heading and velocity at t_h, and
    the IK seed)."""

    hit: HitTarget
    stroke: Stroke | None = None
    chassis: FlightPlanState | None = None


class ControlStage(Stage):
    name = "control"

    def __init__(
        self,
        config: HamletConfig,
        board: Blackboard,
        telemetry: Telemetry,
        arm: ArmInterface,
        teacher: PrivilegedTeacher | None = None,
    ) -> None:
        self.config = config
        self.board = board
        self.telemetry = telemetry
        self.arm = arm
        self.teacher = teacher
        self.period_s = 1.0 / config.loops.control_hz
        urdf = config.resolve_path(config.arm.urdf)
        kinematics = ArmKinematics(urdf)
        _check_poses(config, kinematics)
        self.actuation = ArmActuation(urdf, self.period_s, kinematics.limits)
        self.safety = SafetyLayer(kinematics, config.arm, self.period_s)
        # Plans stay inside the safety layer's joint guards, so it never has to cut a swing short.
        self.kinematics = kinematics.with_limits(self.safety.lower, self.safety.upper)
        controller = ChassisController(config.planner, config.chassis.active, 1.0 / config.loops.chassis_hz)
        band = HitBand(
            self.kinematics, np.asarray(config.arm.hit_posture), np.asarray(config.arm.low_hit_posture), config.planner.H_b,
            reach_band(str(urdf)).z_max,
        )
        profile = config.chassis.active
        self.hit_selector = HitSelector(
            band, ChassisLimits(profile.planner_max_speed_mps, profile.planner_max_accel_mps2), config.planner.T_b, config.arm.swing_time_s
        )
        self.planner = ChassisPlanner(config.planner, self.kinematics, np.asarray(config.arm.hit_posture), controller, band)
        self.model = ModelArm(self.kinematics, config.arm)
        self.policy: ArmPolicyRuntime | None = None
        if config.arm.strategy == "learned":
            pc = config.policy
            self.policy = ArmPolicyRuntime(config.resolve_path(pc.model), pc.history, pc.intra_op_threads, pc.warmup_runs)
        self.history = ObservationHistory(config.policy.history)
        self._chassis_strokes = _StrokeCache(config)
        self._arm_strokes = _StrokeCache(config) if teacher is not None else self._chassis_strokes
        self._last_plan_ns: int | None = None
        self._pending: _PlanInProgress | None = None
        self._flight_id: int | None = None
        self._fallback_flight: int | None = None
        self._off_rule_flight: int | None = None  # handed to pi_PM because its hit left the paper's rule
        self._driver = "model"  # who produced the last command: "model" or "learned"
        self._was_running = False
        self.fallbacks = 0  # flights handed to pi_PM, for either reason
        self.off_rule_handovers = 0  # of which because the hit left the paper's rule
        self.moving_base_handovers = 0  # of those, because the chassis was still running at the hit
        self.swings = 0  # swings started: flights the arm was first aimed into

    # ------------------------------------------------------------------ the tick
    def step(self, t_ns: int) -> None:
        board = self.board
        arm_state = board.arm
        if arm_state is None or not np.isfinite(arm_state.q).all():
            return
        if board.chassis_plant_accel_mps2 is not None:
            self.planner.controller.plant.value = board.chassis_plant_accel_mps2  # p_base at what the plant achieves
        self._plan_if_due(t_ns)
        plan = self.planner.tick(t_ns)
        board.plan = plan
        if plan is not None:
            self.telemetry.publish(PLAN_CHASSIS, plan)
        elif self._flight_id is not None and self._pending is None:
            self._end_flight()  # the planner let the flight go (after the hit)
        running = board.mode == "run" and not board.estop and board.hold is None
        if not running:
            source = "estop" if board.estop else "hold"
            qd, note = _ZERO, ""
            self._was_running = False
        else:
            model_q = self._model_q(arm_state)
            if not self._was_running:
                # From a standstill (start-up, after an e-stop): the reference starts where the arm is.
                self.model.rebase(t_ns, model_q)
                self.safety.reset()
                self.actuation.reset(arm_state.q)
                self._was_running = True
            qd, source, note = self._arm_command(t_ns, arm_state, model_q)
        command = self.actuation.command(arm_state.q, qd)
        self.arm.write(t_ns, command)
        self.telemetry.record(RAW_ARM_COMMAND, ActuatorCommandLog.of(t_ns, command))
        msg = ArmCommandMsg(t_ns=t_ns, qd=qd, source=source, note=note)
        board.arm_command = msg
        self.telemetry.publish(CMD_ARM, msg)

    # ------------------------------------------------------------------ planning
    def _arm_prediction(self, t_ns: int) -> FlightPrediction | None:
        if self.teacher is not None:
            return self.teacher.true_prediction(t_ns)
        return self.board.prediction

    def _chassis_prediction(self, t_ns: int) -> FlightPrediction | None:
        if self.teacher is not None and self.teacher.plans_chassis:
            return self.teacher.true_prediction(t_ns)
        return self.board.prediction

    def _planning_chassis(self) -> ChassisState | None:
        """Where the chassis is for planning: the true pose for pi^_PM, the robot's estimate else."""
        if self.teacher is not None:
            return self.teacher.truth.robot_truth().chassis
        return self.board.chassis

    def _model_q(self, arm_state: ArmState) -> np.ndarray:
        """The joint angles pi_PM swings from: the true ones for pi^_PM (the encoders' zero errors
        are not its), the measured ones else."""
        if self.teacher is not None:
            return self.teacher.truth.robot_truth().arm.q
        return arm_state.q

    def _plan_if_due(self, t_ns: int) -> None:
        """One phase of planning per tick: the hit, the return shot, the chassis, the arm.

        Each phase can take a millisecond or two on a cold start (a new flight); run back to back
        they could take a whole 5 ms period, and the hit and the shot in one tick were still its
        longest (2-2.4 ms, against a 5 ms period shared with perception and, under --sim, the
        simulator), so a plan is spread over four consecutive ticks. The hit chosen in the first
        phase is planned through, at most 15 ms later than it was chosen.
        """
        pending = self._pending
        if pending is not None:
            self._pending = None
            if pending.chassis is not None:
                self._plan_arm(t_ns, pending)
            elif pending.stroke is not None:
                self._plan_chassis(t_ns, pending)
            elif pending.hit.flight_id == self._flight_id:
                self._pending = replace(pending, stroke=self._chassis_strokes.stroke(pending.hit))
            return
        board = self.board
        prediction = self._chassis_prediction(t_ns)
        chassis = self._planning_chassis()
        if chassis is None or prediction is None:
            return
        planned = self._planned_hit(prediction.flight_id)
        t_h_ns = prediction.hit.t_ns if prediction.hit is not None else (planned.t_h_ns if planned is not None else t_ns)
        t_avail = (t_h_ns - t_ns) / NS_PER_S
        interval = self.config.arm.replan_interval_s * (3.0 if t_avail > _EARLY_T_AVAIL_S else 1.0)
        new_flight = prediction.flight_id != self._flight_id
        if not new_flight and self._last_plan_ns is not None and t_ns - self._last_plan_ns < interval * NS_PER_S:
            return
        hit = self.hit_selector.select(prediction, t_ns, self.planner.racket_at_base(), chassis, planned)  # None if unusable
        if hit is None:
            return
        if new_flight:
            self._start_flight(hit.flight_id)
        self._pending = _PlanInProgress(hit=hit)

    def _planned_hit(self, flight_id: int) -> HitTarget | None:
        state = self.planner.state
        return state.hit if state is not None and state.flight_id == flight_id else None

    def _plan_chassis(self, t_ns: int, pending: "_PlanInProgress") -> None:
        board = self.board
        chassis = self._planning_chassis()
        if chassis is None or pending.stroke is None or pending.hit.flight_id != self._flight_id:
            return
        state = self.planner.plan(t_ns, board.flight_started_ns, chassis, board.chassis_command, pending.hit, pending.stroke.normal)
        self._last_plan_ns = t_ns
        self._pending = replace(pending, chassis=state)

    def _plan_arm(self, t_ns: int, pending: "_PlanInProgress") -> None:
        if pending.hit.flight_id != self._flight_id:
            return
        arm_hit = self._arm_hit(t_ns, pending.hit)
        if arm_hit is None or (arm_hit.t_h_ns - t_ns) / NS_PER_S < self.config.arm.last_replan_s:
            return
        arm_stroke = self._arm_strokes.stroke(arm_hit)
        if self.model.goal is None or self.model.goal.flight_id != arm_hit.flight_id:
            self.swings += 1
        plan = pending.chassis
        assert plan is not None
        goal = self.model.aim(arm_hit, arm_stroke, plan.p_base, plan.alpha_base, plan.arm_q, plan.v_base)
        if self.model.trajectory is not None:
            self.model.plan_swing(t_ns, goal)

    def _arm_hit(self, t_ns: int, chassis_hit: HitTarget) -> HitTarget | None:
        """The arm's hit: the chassis's one (pi^_PM: from the true flight), at the hit time already
        chosen once the swing is under way."""
        goal = self.model.goal
        if self.model.committed(t_ns, chassis_hit.flight_id) and goal is not None:
            hit = hit_at(self._arm_prediction(t_ns), t_ns, goal.t_h_ns)
        elif self.teacher is None:
            return chassis_hit
        else:
            true = self._arm_prediction(t_ns)
            planned = None if true is None else replace(chassis_hit, flight_id=true.flight_id)
            hit = self.hit_selector.select(true, t_ns, self.planner.racket_at_base(), self._planning_chassis(), planned)
        # The true flight has the simulator's numbering: the arm's plan goes by the daemon's.
        return None if hit is None else replace(hit, flight_id=chassis_hit.flight_id)

    def _start_flight(self, flight_id: int) -> None:
        self._flight_id = flight_id
        self.history.reset()
        self.model.goal = None

    def _end_flight(self) -> None:
        self._flight_id = None
        self._last_plan_ns = None
        self._pending = None
        self.history.reset()

    # ------------------------------------------------------------------ the arm command
    def _arm_command(self, t_ns: int, arm_state: ArmState, model_q: np.ndarray) -> tuple[np.ndarray, str, str]:
        """``arm_state`` is what the robot measures (the policy's input, the safety layer's);
        ``model_q`` the angles pi_PM swings from (``_model_q``)."""
        q = arm_state.q
        plan = self.board.plan
        observation = self._observe(plan, q)
        model_qd = self.model.command(t_ns, model_q)
        eligible = self.policy is not None and plan is not None and self._fallback_flight != plan.flight_id
        # Judged whoever drives, so that pi^_PM's DAgger labels stop where the policy's flight would.
        off_rule = eligible and self._hand_over_off_rule(t_ns, plan.flight_id)
        if observation is not None and self.teacher is not None and plan is not None and not off_rule:
            self.teacher.observe(t_ns, plan.flight_id, observation, model_qd)
        learned = (
            eligible
            and observation is not None
            and not off_rule
            and (self.teacher is None or not self.teacher.drives(plan.flight_id))
        )
        if not learned:
            if self._driver == "learned":
                self._take_over(t_ns, model_q, arm_state.qd)
                model_qd = self.model.command(t_ns, model_q)
            result = self.safety.filter(q, model_qd)
            self._driver = "model"
            return result.qd, "model", result.clamped
        assert self.policy is not None and observation is not None and plan is not None
        raw = self.policy.infer(observation)
        trial = self.safety.trial(q, raw)
        if trial.safe:
            self.safety.commit(trial)
            self._driver = "learned"
            return trial.qd, "learned", trial.clamped
        # Out of the envelope: pi_PM takes the rest of this swing over from the measured state.
        self._fallback_flight = plan.flight_id
        self.fallbacks += 1
        log.warning("learned arm policy output out of envelope (%s): pi_PM takes flight %d over", trial.violation, plan.flight_id)
        self._take_over(t_ns, model_q, arm_state.qd)
        result = self.safety.filter(q, self.model.command(t_ns, model_q))
        self._driver = "model"
        return result.qd, "fallback", str(trial.violation)

    def _hand_over_off_rule(self, t_ns: int, flight_id: int) -> bool:
        """Whether the flight is pi_PM's because its hit left the paper's rule (``[policy] scope``);
        once handed over it stays pi_PM's, as after an envelope fallback."""
        if self._off_rule_flight == flight_id:
            return True
        state = self.planner.state
        if self.config.policy.scope == "every_hit" or state is None or state.flight_id != flight_id:
            return False
        hit = state.hit
        at_h_b = not hit.in_band and abs(float(hit.p[2]) - self.config.planner.H_b) <= _RULE_HEIGHT_TOL_M
        # The paper moves the flight rigidly into the frame of p_base: a chassis at rest there. The
        # policy sees no chassis state, so a base still travelling at the hit adds its velocity to
        # the return unseen (tri's pushes went 2 m wide at 1.1-1.4 m/s); pi_PM aims relative to it.
        base_speed = float(np.hypot(state.v_base[0], state.v_base[1]))
        moving = base_speed > self.config.policy.max_base_speed_mps
        if at_h_b and not moving:
            return False
        # Decided once p_tar is frozen (t_avail <= T_b), as early fits put deep serves on the band and
        # take them off it again; but a band hit of a flight whose F^_o never comes down through H_b
        # (a drive, a net shot), and an H_b hit met by a running base, go as soon as the hit is under
        # _EARLY_T_AVAIL_S away, where serves' fits have settled: pi_PM's swing needs the time (taken
        # over at the freeze, it started from the policy's raised racket and missed tri's deep drives).
        # An H_b hit refined, or met by a running base, in the last swing time stays the policy's: its
        # swing is under way.
        left_s = (hit.t_h_ns - t_ns) / NS_PER_S
        prediction = self.board.prediction
        never_at_h_b = hit.in_band and prediction is not None and prediction.flight_id == flight_id and prediction.hit is None
        swing_ahead = left_s >= self.config.arm.swing_time_s
        early = never_at_h_b or (at_h_b and swing_ahead)
        if not ((early and left_s <= _EARLY_T_AVAIL_S) or (state.frozen and swing_ahead)):
            return False
        self._off_rule_flight = flight_id
        self.fallbacks += 1
        self.off_rule_handovers += 1
        if at_h_b:
            self.moving_base_handovers += 1
            log.info("flight %d: chassis still at %.2f m/s at the hit, off the paper's rule: pi_PM swings", flight_id, base_speed)
        else:
            log.info("flight %d: hit %s at %.2f m, off the paper's rule: pi_PM swings", flight_id,
                     "in the reach band" if hit.in_band else "refined", float(hit.p[2]))
        return True

    def _observe(self, plan, q: np.ndarray) -> np.ndarray | None:
        """Push this tick's policy input row (during a flight with a ball estimate) and return the input."""
        ball = self.board.ball
        if plan is None or ball is None or (self.policy is None and self.teacher is None):
            return None
        if not np.all(np.isfinite(ball.p)):
            return None
        self.history.push(q, ball_in_robot_frame(ball.p, plan.p_base, plan.alpha_base))
        return self.history.array()

    def _take_over(self, t_ns: int, q: np.ndarray, qd: np.ndarray) -> None:
        """pi_PM continues from the arm's motion: its swing re-planned from there, else ready."""
        self.model.rebase(t_ns, q, qd)
        goal = self.model.goal
        if goal is not None and goal.t_h_ns > t_ns:
            self.model.plan_swing(t_ns, goal)
        else:
            self.model.plan_ready(t_ns)


class ChassisControlStage(Stage):
    name = "chassis_control"

    def __init__(
        self, config: HamletConfig, board: Blackboard, telemetry: Telemetry, chassis: ChassisInterface,
        teacher: PrivilegedTeacher | None = None,
    ) -> None:
        self.board = board
        self.telemetry = telemetry
        self.chassis = chassis
        # pi^_PM steering the chassis (bench serve --strategy teacher) steers it on the true pose.
        self.truth = teacher.truth if teacher is not None and teacher.plans_chassis else None
        self.controller = ChassisController(config.planner, config.chassis.active, 1.0 / config.loops.chassis_hz)
        self.home = (float(config.planner.home[0]), float(config.planner.home[1]))
        self._last: ChassisCommand | None = None

    def step(self, t_ns: int) -> None:
        board = self.board
        state = board.chassis if self.truth is None else self.truth.robot_truth().chassis
        if state is None or not all(map(math.isfinite, (state.x, state.y, state.alpha, state.vx, state.vy))):
            return
        if board.estop or board.mode != "run":
            command = ChassisCommand(0.0, 0.0, 0.0)
            self._last = None
        else:
            plan = board.plan
            recovering = plan is None or plan.t_avail < -_RECOVER_AFTER_HIT_S
            target = self.home if recovering else (float(plan.p_hat_tar[0]), float(plan.p_hat_tar[1]))
            command = self.controller.command(state, self._last, target)
            self._last = command
            board.chassis_plant_accel_mps2 = self.controller.plant.value
        self.chassis.write(t_ns, command)
        self.telemetry.record(RAW_CHASSIS_COMMAND, ChassisCommandLog(t_ns, command.vx, command.vy, command.omega))
        board.chassis_command = command
