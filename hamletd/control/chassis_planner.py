"""The paper's model-based chassis strategy (Sec. III-A.2): t_avail, T_b, the trust factor sigma.

t_avail = t_h - t_cur. While t_avail > T_b, p_tar is the chassis position q_1:2 that IK gives for
the racket at p_h (recomputed as F^_o is updated); the chassis tracks the damped target
p^_tar = p_init + sigma (p_tar - p_init), sigma = min(t_cur / T_init, 1), t_cur counted from the
flight's start and p_init the chassis position then. Once t_avail <= T_b, p_tar is frozen.

``plan`` (IK, once per prediction update) and ``tick`` (every control tick: sigma, t_avail, the
freeze) are split so that the expensive part runs only when there is something new to plan for.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hamletd.core.devices import ChassisCommand, ChassisState
from hamletd.core.clock import NS_PER_S
from hamletd.config.planner import PlannerConfig
from hamletd.control.chassis_controller import ChassisController, ChassisMotion
from hamletd.control.hit_selection import HitBand, HitTarget, clamp_to_robot_half
from hamletd.control.kinematics import ArmKinematics, yaw_matrix
from hamletd.core.messages import ChassisPlan

_HOLD_AFTER_HIT_S = 0.3  # the plan outlives t_h by the follow-through, then the chassis goes home


def trust_factor(t_cur: float, T_init: float) -> float:
    """The paper's trust factor: sigma = min(t_cur / T_init, 1)."""
    return min(max(t_cur, 0.0) / T_init, 1.0)


def damped_target(p_init: np.ndarray, p_tar: np.ndarray, sigma: float) -> np.ndarray:
    """The paper's chassis target: p^_tar = p_init + sigma (p_tar - p_init)."""
    return p_init + sigma * (p_tar - p_init)


@dataclass(frozen=True)
class FlightPlanState:
    """What the planner keeps about the current incoming flight."""

    flight_id: int
    started_ns: int
    p_init: np.ndarray
    p_tar: np.ndarray
    frozen: bool
    hit: HitTarget
    arm_q: np.ndarray  # the hitting posture IK chose with p_tar (robot frame)
    face_offset: np.ndarray  # racket face centre in the robot frame in that posture
    p_base: np.ndarray
    alpha_base: float
    v_base: np.ndarray  # the chassis velocity at t_h (world xy): the racket's stroke is relative to it


class ChassisPlanner:
    def __init__(
        self,
        config: PlannerConfig,
        kinematics: ArmKinematics,
        hit_posture: np.ndarray,
        controller: ChassisController,
        band: HitBand | None = None,
    ):
        self.config = config
        self.kinematics = kinematics
        self.hit_posture = np.asarray(hit_posture, dtype=float)
        self.controller = controller
        self.band = band  # the postures of hits chosen from the reach band
        self.state: FlightPlanState | None = None

    def racket_at_base(self) -> np.ndarray | None:
        """Where the racket face will be (world) with the chassis at p_base, once p_tar is frozen."""
        s = self.state
        if s is None or not s.frozen:
            return None
        offset = yaw_matrix(s.alpha_base) @ s.face_offset
        return np.array((s.p_base[0] + offset[0], s.p_base[1] + offset[1], offset[2]))

    def plan(
        self,
        t_ns: int,
        flight_started_ns: int | None,
        chassis: ChassisState,
        last_command: ChassisCommand | None,
        hit: HitTarget,
        normal: np.ndarray,
    ) -> FlightPlanState:
        """A new F^_o: recompute p_tar by IK unless frozen, and p_base from the controller law."""
        s = self.state
        if s is None or s.flight_id != hit.flight_id:
            started = flight_started_ns if flight_started_ns is not None else t_ns
            p_init = np.array((chassis.x, chassis.y))
            s = None
        else:
            started, p_init = s.started_ns, s.p_init
        t_avail = (hit.t_h_ns - t_ns) / NS_PER_S
        frozen = s is not None and (s.frozen or t_avail <= self.config.T_b)
        if frozen and s is not None and hit.in_band != s.hit.in_band and t_avail > self.config.T_b:
            # The hit p_tar was frozen for is gone (a drive's first fit crossing H_b 0.17 s ahead
            # that the settled fit does not): the freeze is decided again on the new target.
            frozen = False
        if s is None or not frozen:
            alpha = self.controller.predict_heading(chassis.alpha, t_avail)
            posture = self.band.preferred_posture(float(hit.p[2]), hit.side) if hit.in_band and self.band is not None else self.hit_posture
            ik = self.kinematics.chassis_ik(hit.p, normal, alpha, posture, q_start=None if s is None else s.arm_q)
            p_tar = clamp_to_robot_half(ik.chassis_xy)
            arm_q, face_offset = ik.q, ik.face
            # A flight first seen this late is planned once, then frozen at once (the paper's rule).
            frozen = t_avail <= self.config.T_b
        else:
            p_tar, arm_q, face_offset = s.p_tar, s.arm_q, s.face_offset
        # The chassis tracks p^_tar, whose sigma ramp may still be rising: aim the prediction at
        # the damped target of t_h (p_tar itself as soon as T_init has passed by then).
        t_cur_at_hit = (hit.t_h_ns - started) / NS_PER_S
        goal = damped_target(p_init, p_tar, trust_factor(t_cur_at_hit, self.config.T_init))
        p_base, alpha_base, v_base = self._reach(chassis, last_command, goal, t_avail)
        self.state = FlightPlanState(
            flight_id=hit.flight_id, started_ns=started, p_init=p_init, p_tar=p_tar, frozen=frozen, hit=hit,
            arm_q=arm_q, face_offset=face_offset, p_base=p_base, alpha_base=alpha_base, v_base=v_base,
        )
        return self.state

    def _reach(
        self, chassis: ChassisState, last: ChassisCommand | None, goal: np.ndarray, t_avail: float
    ) -> tuple[np.ndarray, float, np.ndarray]:
        """p_base, alpha and the chassis velocity at t_h: the controller law run forward from the
        current motion."""
        vx, vy = (last.vx, last.vy) if last is not None else (chassis.vx, chassis.vy)
        end = self.controller.predict(
            ChassisMotion(chassis.x, chassis.y, vx, vy), (float(goal[0]), float(goal[1])), t_avail, measured=(chassis.vx, chassis.vy)
        )
        return np.array((end.x, end.y)), self.controller.predict_heading(chassis.alpha, t_avail), np.array((end.vx, end.vy))

    def tick(self, t_ns: int) -> ChassisPlan | None:
        """The planner state at this tick: sigma, t_avail, the freeze; None between flights."""
        s = self.state
        if s is None:
            return None
        t_avail = (s.hit.t_h_ns - t_ns) / NS_PER_S
        if t_avail < -_HOLD_AFTER_HIT_S:
            self.state = None
            return None
        if not s.frozen and t_avail <= self.config.T_b:
            s = self.state = replace(s, frozen=True)
        t_cur = (t_ns - s.started_ns) / NS_PER_S
        sigma = trust_factor(t_cur, self.config.T_init)
        return ChassisPlan(
            t_ns=t_ns,
            flight_id=s.flight_id,
            t_cur=t_cur,
            t_avail=t_avail,
            sigma=sigma,
            p_init=s.p_init,
            p_tar=s.p_tar,
            p_hat_tar=damped_target(s.p_init, s.p_tar, sigma),
            frozen=s.frozen,
            p_base=s.p_base,
            alpha_base=s.alpha_base,
            p_h=s.hit.p,
            t_h_ns=s.hit.t_h_ns,
        )
