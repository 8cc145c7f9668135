"""Hit selection: from F^_o, the hit point p_h = p^_o(t_h; theta), its time t_h and v^_o(t_h).

While t_avail > T_b the paper's rule holds: p_h is where the descending predicted flight passes the
fixed hitting height H_b (the predictor reports that crossing as ``FlightPrediction.hit``). Once
t_avail <= T_b the chassis target is frozen and the chassis can no longer follow a drifting
prediction, so the arm, which still can, gets the point of the latest F^_o that passes closest to
where the racket face will be when the chassis has reached p_base (when the H_b crossing has
drifted away from it); the time of that point is t_h. Once the swing has begun, t_h stays put.

Beyond one height (``HitSelector``, issue #13): a flight that never comes down through H_b inside
the reachable workspace (a drive flat at chest height, a net shot under it, a smash through it too
soon) is played anyway. The hit point is then chosen from the reach band (``HitBand``: the face
heights the arm meets with a forward stroke, between the low posture and just below full
extension), forehand, front or backhand (the arm yaw turned either side of the stroke), early or
late along the flight, by its time margin: the time until the shuttle gets there minus the time
the chassis (time-optimal within the planner's limits, ``hamletd.core.reach``) and the swing need
to get the racket there. Margin up to ``_COMFORT_S`` counts; past it the point nearer H_b wins, so
a flight with time to spare keeps one point instead of drifting to whichever sample has the most
margin at each plan. The point and the side chosen are kept unless another scores better by
``_POINT_SWITCH_S`` / ``_SIDE_SWITCH_S``. Once t_avail <= T_b such a target is refined like the
H_b one, toward the racket at p_base. Clears, lifts and drops that descend through H_b within
reach keep the paper's rule untouched, and a flight an early fit put on the band goes back to it
once its H_b crossing comes within reach.

Odd predictions (none, non-finite numbers, a hit already past) give no target, never an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from hamletd.control.kinematics import ArmKinematics
from hamletd.core.clock import NS_PER_S
from hamletd.core.court import HALF_LENGTH, HALF_WIDTH_DOUBLES
from hamletd.core.devices import ChassisState
from hamletd.core.messages import FlightPrediction
from hamletd.core.reach import chassis_times
from hamletd.perception.drag_law import sample_states

_SAMPLE_DT = 0.005  # s between the points of F^_o searched once p_tar is frozen
_FROZEN_LEAD_S = 0.03  # the arm needs at least this long to move onto a new point
_FROZEN_AFTER_S = 0.25  # how far past the H_b crossing the search goes (a lower hit)
_MIN_HIT_HEIGHT = 0.9  # m; below, the racket would sweep the floor or the chassis
_FROZEN_REACH_M = 0.12  # the H_b crossing is kept while it stays this close to the racket at p_base
# The reach band (tests/test_hit_band.py checks the chassis IK meets it on every side): below
# BAND_BOTTOM_M the wrist's range cannot keep the face toward the net; the top stays this far
# under the face's full extension (URDF), room for the swing's travel.
BAND_BOTTOM_M = 1.2
BAND_TOP_CLEARANCE_M = 0.1
SIDE_YAW_RAD = 0.6  # forehand / backhand: the arm yaw turned this far either side of the stroke's azimuth
_BAND_STEP_M = 0.1  # heights at which the hitting posture's face offset is tabulated
_BAND_DT = 0.01  # s between the candidate points of F^_o in the band search
_SIDE_SWITCH_S = 0.1  # another side must give this much more margin to replace the one planned
_POINT_SWITCH_S = 0.1  # and so must a point more than _SAME_POINT_S from the planned one's time
_SAME_POINT_S = 0.03
_COMFORT_S = 0.25  # a time margin past this is worth no more...
_HEIGHT_COST_S_PER_M = 0.2  # ...than a point this much nearer H_b (s per metre), the stroke the arm is shaped for
_STRAY_M = 0.05  # a chassis goal moved further than this by the court's bounds cannot serve the point
_STROKE_NORMAL = np.array((1.0, 0.0, 0.3)) / math.hypot(1.0, 0.3)  # a forward stroke, slightly upward


NET_KEEPOUT_M = 0.5  # the chassis centre stays this far behind the net
OUTSIDE_COURT_M = 0.6  # and may run this far past the court's lines


def clamp_to_robot_half(p: np.ndarray) -> np.ndarray:
    """Keep a chassis target on the robot's half, off the net and near the court."""
    return np.array(
        (
            min(max(float(p[0]), -HALF_LENGTH - OUTSIDE_COURT_M), -NET_KEEPOUT_M),
            min(max(float(p[1]), -HALF_WIDTH_DOUBLES - OUTSIDE_COURT_M), HALF_WIDTH_DOUBLES + OUTSIDE_COURT_M),
        )
    )


def _on_robot_half(xy: np.ndarray) -> np.ndarray:
    """Row-wise: inside the bounds ``clamp_to_robot_half`` keeps chassis targets in."""
    x, y = xy[:, 0], xy[:, 1]
    return (x >= -HALF_LENGTH - OUTSIDE_COURT_M) & (x <= -NET_KEEPOUT_M) & (np.abs(y) <= HALF_WIDTH_DOUBLES + OUTSIDE_COURT_M)


@dataclass(frozen=True)
class HitTarget:
    flight_id: int
    t_h_ns: int
    p: np.ndarray  # p_h, world frame
    v: np.ndarray  # v^_o(t_h), world frame
    aero_length: float
    at_fixed_height: bool  # chosen at H_b (t_avail > T_b), else nearest the racket at p_base
    in_band: bool = False  # chosen from the reach band: the flight does not come down through H_b within reach
    side: float = 0.0  # arm yaw offset of the hitting posture (rad): 0 front, +-SIDE_YAW_RAD fore- or backhand


def _finite(*arrays: object) -> bool:
    return all(np.isfinite(np.asarray(a, dtype=float)).all() for a in arrays)


def prediction_is_usable(prediction: FlightPrediction | None, t_ns: int) -> bool:
    """A prediction with finite numbers, a positive aerodynamic length and a hit still ahead, of
    a shuttle coming toward the robot."""
    if prediction is None or prediction.hit is None:
        return False
    hit = prediction.hit
    try:
        ok = _finite(prediction.state0, hit.p, hit.v, prediction.aero_length_m)
    except (TypeError, ValueError):
        return False
    if not (ok and np.shape(hit.p) == (3,) and np.shape(hit.v) == (3,)):
        return False
    # A shuttle moving toward the opponent (the robot's own return falling short) is no target.
    return prediction.aero_length_m > 0.0 and hit.t_ns > t_ns and float(hit.v[0]) < 0.0


def select_hit(
    prediction: FlightPrediction | None,
    t_ns: int,
    T_b: float,
    racket_at_base: np.ndarray | None,
) -> HitTarget | None:
    """p_h and t_h from F^_o at time ``t_ns``.

    ``racket_at_base`` is where the racket face centre sits (world) in the hitting posture with the
    chassis at p_base; it is known once p_tar is frozen and is None before.
    """
    if not prediction_is_usable(prediction, t_ns):
        return None
    assert prediction is not None and prediction.hit is not None
    hit = prediction.hit
    t_avail = (hit.t_ns - t_ns) / NS_PER_S
    fixed = HitTarget(
        flight_id=prediction.flight_id,
        t_h_ns=hit.t_ns,
        p=np.asarray(hit.p, dtype=float),
        v=np.asarray(hit.v, dtype=float),
        aero_length=float(prediction.aero_length_m),
        at_fixed_height=True,
    )
    if t_avail > T_b or racket_at_base is None or float(np.linalg.norm(fixed.p - racket_at_base)) <= _FROZEN_REACH_M:
        return fixed
    return _nearest_to_racket(prediction, t_ns, racket_at_base, hit.t_ns) or fixed


def hit_at(prediction: FlightPrediction | None, t_ns: int, t_h_ns: int) -> HitTarget | None:
    """F^_o at a hit time already chosen: once the swing is under way its timing stays put and
    only the point moves with the prediction."""
    if not prediction_is_usable(prediction, t_ns) or t_h_ns <= t_ns:
        return None
    assert prediction is not None
    dt = (t_h_ns - prediction.t0_ns) / NS_PER_S
    if dt < 0.0:
        return None
    steps = max(1, int(math.ceil(dt / _SAMPLE_DT)))
    state = sample_states(prediction.state0, prediction.aero_length_m, dt / steps, steps)[-1]
    return HitTarget(
        flight_id=prediction.flight_id,
        t_h_ns=t_h_ns,
        p=state[:3].copy(),
        v=state[3:].copy(),
        aero_length=float(prediction.aero_length_m),
        at_fixed_height=False,
    )


def _nearest_to_racket(
    prediction: FlightPrediction, t_ns: int, racket: np.ndarray, anchor_ns: int, lowest: float = _MIN_HIT_HEIGHT, descending: bool = True
) -> HitTarget | None:
    """The point of F^_o closest to the racket face, among those the arm still has time to reach,
    up to ``_FROZEN_AFTER_S`` past ``anchor_ns`` (the hit time planned) and no lower than ``lowest``."""
    t0 = prediction.t0_ns
    first = max(t_ns + int(_FROZEN_LEAD_S * NS_PER_S), t0)
    last = anchor_ns + int(_FROZEN_AFTER_S * NS_PER_S)
    if last <= first:
        return None
    steps = int(math.ceil((last - t0) / NS_PER_S / _SAMPLE_DT))
    states = sample_states(prediction.state0, prediction.aero_length_m, _SAMPLE_DT, steps, until_floor=True)
    times = t0 + np.round(np.arange(len(states)) * _SAMPLE_DT * NS_PER_S).astype(np.int64)
    usable = (times >= first) & (states[:, 2] >= lowest) & ((states[:, 5] < 0.0) | (not descending))
    if not usable.any():
        return None
    dist2 = np.sum((states[:, :3] - racket) ** 2, axis=1)
    dist2[~usable] = np.inf
    i = int(np.argmin(dist2))
    # The closest approach between samples: vertex of the parabola through the three around i.
    frac = 0.0
    if 0 < i < len(states) - 1 and np.isfinite(dist2[i - 1]) and np.isfinite(dist2[i + 1]):
        curvature = dist2[i - 1] - 2.0 * dist2[i] + dist2[i + 1]
        if curvature > 0.0:
            frac = float(np.clip(0.5 * (dist2[i - 1] - dist2[i + 1]) / curvature, -0.5, 0.5))
    state = states[i]
    if frac != 0.0:  # the vertex lies between i and a neighbour; at either end of the samples it cannot
        j = i + 1 if frac > 0.0 else i - 1
        state = state + abs(frac) * (states[j] - state)
    return HitTarget(
        flight_id=prediction.flight_id,
        t_h_ns=int(times[i]) + int(round(frac * _SAMPLE_DT * NS_PER_S)),
        p=state[:3].copy(),
        v=state[3:].copy(),
        aero_length=float(prediction.aero_length_m),
        at_fixed_height=False,
    )


class HitBand:
    """The reach band: the face heights hit selection may use beyond H_b, the hitting posture at
    each (``preferred_posture``) and where it puts the face relative to the chassis.

    The posture is ``hit_posture`` from H_b up and blends linearly down to ``low_hit_posture`` at
    that posture's own face height, its arm yaw turned by the side. The face offsets (robot frame,
    a forward stroke) are the whole-body IK's for a point at each tabulated height.
    """

    def __init__(self, kinematics: ArmKinematics, hit_posture: np.ndarray, low_posture: np.ndarray, H_b: float, face_top_m: float) -> None:
        self.hit_posture = np.asarray(hit_posture, dtype=float)
        self.low_posture = np.asarray(low_posture, dtype=float)
        self.H_b = H_b
        self.low_height = min(float(kinematics.fk(self.low_posture)[0][2]), H_b - _BAND_STEP_M)
        self.z_low = BAND_BOTTOM_M
        self.z_high = face_top_m - BAND_TOP_CLEARANCE_M
        self.sides = (0.0, SIDE_YAW_RAD, -SIDE_YAW_RAD)
        self.heights = np.arange(self.z_low, self.z_high + 1e-9, _BAND_STEP_M)
        self.offsets = np.array(
            [
                [kinematics.chassis_ik(np.array((0.0, 0.0, z)), _STROKE_NORMAL, 0.0, self.preferred_posture(z, side)).face[:2] for z in self.heights]
                for side in self.sides
            ]
        )  # (sides, heights, 2)

    def preferred_posture(self, z: float, side: float) -> np.ndarray:
        w = (z - self.low_height) / (self.H_b - self.low_height)
        posture = self.hit_posture.copy() if w >= 1.0 else self.low_posture + max(w, 0.0) * (self.hit_posture - self.low_posture)
        posture[0] += side
        return posture

    def face_offset(self, z: np.ndarray, side_index: int) -> np.ndarray:
        """(k, 2) face offsets from the chassis centre at heights ``z`` (robot frame, forward stroke)."""
        table = self.offsets[side_index]
        return np.stack([np.interp(z, self.heights, table[:, 0]), np.interp(z, self.heights, table[:, 1])], axis=1)


@dataclass(frozen=True)
class ChassisLimits:
    max_speed: float
    max_accel: float


class HitSelector:
    """The paper's H_b rule where it applies, the reach band where it does not (module docstring)."""

    def __init__(self, band: HitBand, limits: ChassisLimits, T_b: float, swing_time_s: float) -> None:
        self.band = band
        self.limits = limits
        self.T_b = T_b
        self.swing_time_s = swing_time_s

    def select(
        self,
        prediction: FlightPrediction | None,
        t_ns: int,
        racket_at_base: np.ndarray | None,
        chassis: ChassisState | None,
        planned: HitTarget | None,
    ) -> HitTarget | None:
        """p_h and t_h at ``t_ns``; ``planned`` is the target the chassis plan holds for this
        flight (None before its first plan)."""
        if prediction is None or chassis is None or not _flight_is_usable(prediction):
            return None
        planned = planned if planned is not None and planned.flight_id == prediction.flight_id else None
        p0, v0 = np.array((chassis.x, chassis.y)), np.array((chassis.vx, chassis.vy))
        if planned is None or not planned.in_band:
            # The rule is chosen at a flight's first plan and kept while there is an H_b crossing:
            # a chassis on its way (the controller is no time-optimal mover) must not flip it.
            fixed = select_hit(prediction, t_ns, self.T_b, racket_at_base)
            # A flight first seen with t_avail <= T_b is the paper's too: planned once, frozen at once.
            if fixed is not None and (
                planned is not None
                or not fixed.at_fixed_height
                or (fixed.t_h_ns - t_ns) / NS_PER_S <= self.T_b
                or self._reaches(fixed, t_ns, p0, v0)
            ):
                return fixed
        elif (planned.t_h_ns - t_ns) / NS_PER_S > self.T_b:
            # Planned on the band, p_tar not frozen yet: an early F^_o may have put the H_b
            # crossing out of reach (past the baseline, too soon). Once the flight comes down
            # through H_b within reach after all, the paper's rule takes over for good (the band's
            # best point moves as its margins change; the H_b crossing of a settled fit does not).
            fixed = select_hit(prediction, t_ns, self.T_b, racket_at_base)
            if (
                fixed is not None
                and fixed.at_fixed_height
                and (fixed.t_h_ns - t_ns) / NS_PER_S > self.T_b
                and self._reaches(fixed, t_ns, p0, v0)
            ):
                return fixed
        if prediction.hit is not None and not _finite(prediction.hit.p, prediction.hit.v):
            return None  # a broken prediction, not a flight without a crossing
        if planned is not None and planned.in_band and (planned.t_h_ns - t_ns) / NS_PER_S <= self.T_b:
            # p_tar is frozen: the arm takes the point of the latest F^_o nearest the racket at p_base.
            if racket_at_base is not None:
                near = _nearest_to_racket(prediction, t_ns, racket_at_base, planned.t_h_ns, self.band.z_low - 0.1, descending=False)
                if near is not None:
                    return replace(near, in_band=True, side=planned.side)
            at = hit_at(prediction, t_ns, planned.t_h_ns)
            return None if at is None else replace(at, in_band=True, side=planned.side)
        return self._band_hit(prediction, t_ns, p0, v0, planned)

    def _reaches(self, fixed: HitTarget, t_ns: int, p0: np.ndarray, v0: np.ndarray) -> bool:
        """The H_b crossing is inside the reachable workspace: the chassis can be under it in time."""
        goal = fixed.p[:2] - self.band.face_offset(np.array([fixed.p[2]]), 0)[0]
        if not _on_robot_half(goal[None, :])[0]:
            return False
        need = chassis_times(p0, v0, goal, self.limits.max_speed, self.limits.max_accel)[0]
        return need <= (fixed.t_h_ns - t_ns) / NS_PER_S

    def _band_hit(self, prediction: FlightPrediction, t_ns: int, p0: np.ndarray, v0: np.ndarray, planned: HitTarget | None) -> HitTarget | None:
        band = self.band
        t0 = prediction.t0_ns
        start = (t_ns - t0) / NS_PER_S + _FROZEN_LEAD_S
        horizon = max(start, 0.0) + 3.0
        steps = int(math.ceil(horizon / _BAND_DT))
        states = sample_states(prediction.state0, prediction.aero_length_m, _BAND_DT, steps, until_floor=True)
        times = np.arange(len(states)) * _BAND_DT
        landed = np.flatnonzero(states[:, 2] <= 0.0)
        usable = (times >= start) & (states[:, 0] < 0.0) & (states[:, 3] < 0.0)
        usable &= (states[:, 2] >= band.z_low) & (states[:, 2] <= band.z_high)
        if landed.size:
            usable[landed[0]:] = False
        index = np.flatnonzero(usable)
        if not index.size:
            return None
        lead = times[index] - (t_ns - t0) / NS_PER_S  # seconds from now until the shuttle is there
        best: tuple[float, int, int] | None = None  # (score, sample, side)
        in_band = planned is not None and planned.in_band
        planned_side = planned.side if in_band else None
        # Margin beyond the comfortable buys nothing; the height then decides, so a flight with
        # time to spare keeps one point from plan to plan instead of the latest of its margins.
        height_cost = _HEIGHT_COST_S_PER_M * np.abs(states[index, 2] - band.H_b)
        if in_band:
            moved = np.abs(t0 + times[index] * NS_PER_S - planned.t_h_ns) > _SAME_POINT_S * NS_PER_S
            height_cost = height_cost + _POINT_SWITCH_S * moved
        for side_index, side in enumerate(band.sides):
            goals = states[index, :2] - band.face_offset(states[index, 2], side_index)
            need = chassis_times(p0, v0, goals, self.limits.max_speed, self.limits.max_accel)
            score = np.minimum(lead - np.maximum(need, self.swing_time_s), _COMFORT_S) - height_cost
            score[~_on_robot_half(goals)] = -np.inf
            if planned_side is not None and side != planned_side:
                score = score - _SIDE_SWITCH_S
            i = int(np.argmax(score))
            if np.isfinite(score[i]) and (best is None or score[i] > best[0]):
                best = (float(score[i]), int(index[i]), side_index)
        if best is None:
            return None
        _, i, side_index = best
        return HitTarget(
            flight_id=prediction.flight_id,
            t_h_ns=t0 + int(round(times[i] * NS_PER_S)),
            p=states[i, :3].copy(),
            v=states[i, 3:].copy(),
            aero_length=float(prediction.aero_length_m),
            at_fixed_height=False,
            in_band=True,
            side=band.sides[side_index],
        )


def _flight_is_usable(prediction: FlightPrediction) -> bool:
    """Finite numbers, a positive aerodynamic length, a shuttle coming toward the robot."""
    try:
        ok = _finite(prediction.state0, prediction.aero_length_m) and np.shape(prediction.state0) == (6,)
    except (TypeError, ValueError):
        return False
    return ok and prediction.aero_length_m > 0.0 and float(prediction.state0[3]) < 0.0
