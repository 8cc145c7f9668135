"""The chassis's low-level position controller, and where it will have taken the chassis by t_h.

The paper's planner hands the arm side p_base, "estimated from the low-level controller's
parameters and the current motion", so the law that drives the wheels and the law that predicts
p_base are one and the same code here: ``command`` for the chassis loop, ``predict`` for the
planner, which runs the same steps forward without touching the hardware.

Law (world frame): toward the target at the speed v = min(v_max, v_brake(d), k_p d) (d the distance
left: cruise, brake in time, settle proportionally), the change of the commanded velocity limited
to a_max per second (v_max, a_max: the [chassis] profile's planner limits); the heading is held at
0 by a proportional yaw rate. v_brake is the speed from which a plant that follows the command
tau late (``[planner] brake_lag_s``) still stops within d: v tau + v^2 / (2 a_brake) = d (tau = 0:
sqrt(2 a_brake d), the paper's law). The hall's velocity loop lags 1/15 s, and on the paper's law
the chassis ran past its target (serving machine, pi_PM: p90 0.12 m, up to 0.3 m; with tau = 0.07 s
p90 0.03 m); where it arrived at the last moment the arm met the shuttle 0.35 m ahead of the base
instead of its usual 0.25 (the learned policy, which sees no chassis state, missed). ``predict``
models the same lag: the command leads the plant while braking, and a p_base that took the command
for the plant fell short of where the chassis gets to (README, "The reality gap", has both).

The plant may fall short of the profile's acceleration (load, floor, battery: the hall preset's
chassis runs at 0.7 of it). Commanding a_max and braking on it, the chassis then arrives late and
overshoots, and the p_base handed to the arm is where it will not be. So the controller measures
what the plant achieves (``PlantAcceleration``: the measured velocity's change over windows in
which every command was acceleration-limited) and brakes on, and predicts with, that; it keeps
commanding a_max, so a plant that can do more shows it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from hamletd.core.devices import ChassisCommand, ChassisState
from hamletd.config.chassis import ChassisProfile
from hamletd.config.planner import PlannerConfig

# Braking uses part of the acceleration limit: the rest absorbs velocity noise and latency.
_BRAKE_SHARE = 0.8
# The command leads the measured velocity by at most this much: enough that the plant's velocity
# loop (gain about 1/brake_lag_s) is saturated, so a plant slower than a_max accelerates at its
# own limit instead of the command running away from it (and after an e-stop or a collision the
# command starts again from what the chassis does). Re-basing the command to the measured
# velocity instead left the loop unsaturated after every re-base: 3.7 m/s after 0.6 s from rest
# where the hall's 7 m/s^2 plant gives 4.0.
_LEAD_MPS = 0.75

MAX_YAW_RATE = 4.0  # rad/s; the URDF's chassis_yaw allows 8, half of it keeps the arm base steady


def _within_lead(cvx: float, cvy: float, vx: float, vy: float) -> tuple[float, float]:
    """The commanded velocity (cvx, cvy) moved to within _LEAD_MPS of the measured (vx, vy)."""
    gx, gy = cvx - vx, cvy - vy
    gap = math.hypot(gx, gy)
    if gap <= _LEAD_MPS:
        return cvx, cvy
    return vx + gx * _LEAD_MPS / gap, vy + gy * _LEAD_MPS / gap


@dataclass(frozen=True)
class ChassisMotion:
    """Planar position and velocity (world), what the controller law evolves."""

    x: float
    y: float
    vx: float
    vy: float


@dataclass(frozen=True)
class ChassisCommandLog:
    """A chassis command as logged on raw/chassis_command, stamped with the tick that wrote it
    (what `hamletd sim2real` plays open-loop into the simulator)."""

    t_ns: int
    vx: float
    vy: float
    omega: float


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class PlantAcceleration:
    """The acceleration (m/s^2) the chassis plant achieves when the commands ask for more.

    Per control period the measured velocity and whether the command was acceleration-limited,
    and in which direction it pushed. Over every ``WINDOW_S`` of limited commands pushing one way
    (after ``SETTLE_S`` of them, the plant's lag), the measured velocity's change along the push
    per second is one observation; the estimate moves toward it by ``GAIN``, between
    ``FLOOR_SHARE`` of the profile's limit and the limit itself. Until the first observation it
    is the profile's (the model is trusted until the plant says otherwise).
    """

    WINDOW_S = 0.2  # long enough that the velocity noise (a few cm/s) averages out
    SETTLE_S = 0.05
    GAIN = 0.3
    FLOOR_SHARE = 0.4
    _SAME_WAY = 0.9  # cosine between the window's first and last pushes

    def __init__(self, limit_mps2: float, period_s: float) -> None:
        self.limit = limit_mps2
        self.value = limit_mps2
        self.observations = 0
        self._window = max(2, round(self.WINDOW_S / period_s))
        self._settle = round(self.SETTLE_S / period_s)
        self._period_s = period_s
        self._limited = 0  # consecutive limited periods
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=self._window + 1)  # vx, vy, push x, y

    def observe(self, vx: float, vy: float, push: tuple[float, float] | None) -> None:
        """This period's measured velocity, and the unit direction the command's change was
        acceleration-limited in (None: it was not)."""
        if push is None:
            self._limited = 0
            self._history.clear()
            return
        push_x, push_y = push
        self._limited += 1
        if self._limited <= self._settle:
            return
        history = self._history
        history.append((vx, vy, push_x, push_y))
        if len(history) < history.maxlen:
            return
        v0x, v0y, p0x, p0y = history[0]
        if p0x * push_x + p0y * push_y >= self._SAME_WAY:
            achieved = ((vx - v0x) * push_x + (vy - v0y) * push_y) / (self._window * self._period_s)
            bounded = min(max(achieved, self.FLOOR_SHARE * self.limit), self.limit)
            self.value += self.GAIN * (bounded - self.value)
            self.observations += 1
        history.clear()
        history.append((vx, vy, push_x, push_y))


class ChassisController:
    def __init__(self, config: PlannerConfig, chassis: ChassisProfile, period_s: float) -> None:
        # The limits the planner assumes for this chassis (the plant may fall short of them).
        self.max_speed = chassis.planner_max_speed_mps
        self.max_accel = chassis.planner_max_accel_mps2
        self.gain = config.position_gain
        self.brake_lag = config.brake_lag_s
        self.heading_gain = config.heading_gain
        self.period_s = period_s
        # What the plant achieves: measured by ``command``; ``predict`` reads it too (the
        # planner's controller is handed the chassis stage's figure through the blackboard).
        self.plant = PlantAcceleration(self.max_accel, period_s)
        self.learns_plant = config.learn_plant_accel

    def _step(
        self, x: float, y: float, vx: float, vy: float, tx: float, ty: float, dt: float, accel: float, brake_accel: float
    ) -> tuple[float, float, float, float, bool]:
        """One controller period: the new commanded velocity, the position it leads to, and
        whether ``accel`` limited the change.

        Plain floats in and out: ``predict`` runs a hundred of these per plan.
        """
        dx, dy = tx - x, ty - y
        dist = math.hypot(dx, dy)
        if dist > 1e-9:
            # min(cruise, brake, settle) without the builtin's call overhead
            speed = self.max_speed
            decel = _BRAKE_SHARE * brake_accel
            lag = self.brake_lag
            if lag == 0.0:  # the paper's law, to the bit as before the lag (replays and trained runs)
                brake = math.sqrt(2.0 * decel * dist)
            else:
                brake = decel * (math.sqrt(lag * lag + 2.0 * dist / decel) - lag)
            if brake < speed:
                speed = brake
            settle = self.gain * dist
            if settle < speed:
                speed = settle
            wx, wy = speed * dx / dist, speed * dy / dist
        else:
            wx = wy = 0.0
        ax, ay = wx - vx, wy - vy
        dv = math.hypot(ax, ay)
        limit = accel * dt
        limited = dv > limit
        if limited:
            ax, ay = ax * limit / dv, ay * limit / dv
        vx, vy = vx + ax, vy + ay
        return x + vx * dt, y + vy * dt, vx, vy, limited

    def command(self, state: ChassisState, last: ChassisCommand | None, target: tuple[float, float]) -> ChassisCommand:
        """Velocity command of this period toward ``target``, continuing from the last command."""
        vx0, vy0 = (state.vx, state.vy) if last is None else _within_lead(last.vx, last.vy, state.vx, state.vy)
        _, _, vx, vy, limited = self._step(state.x, state.y, vx0, vy0, target[0], target[1], self.period_s, self.max_accel, self.plant.value)
        if self.learns_plant:
            push = None
            if limited:  # the change is then the limit's length, never zero
                size = math.hypot(vx - vx0, vy - vy0)
                push = ((vx - vx0) / size, (vy - vy0) / size)
            self.plant.observe(state.vx, state.vy, push)
        omega = min(max(-self.heading_gain * wrap_angle(state.alpha), -MAX_YAW_RATE), MAX_YAW_RATE)
        return ChassisCommand(vx, vy, omega)

    def predict(
        self, start: ChassisMotion, target: tuple[float, float], duration_s: float, measured: tuple[float, float] | None = None
    ) -> ChassisMotion:
        """Where the law takes the chassis in ``duration_s`` (p_base when the duration is t_avail),
        at the acceleration the plant achieves; ``start`` carries the last commanded velocity.

        With ``brake_lag_s`` and the plant's ``measured`` velocity, the plant is modelled as
        following the command through a first-order lag of that length (its change limited to
        the acceleration it achieves): while braking the command leads the plant (which keeps to
        about the paper's braking curve), and a p_base that took the command for the plant fell
        short of where the chassis got to. Without them, the law's own commanded trajectory.
        """
        x, y, cvx, cvy = start.x, start.y, start.vx, start.vy
        lag = self.brake_lag if measured is not None else 0.0
        vx, vy = measured if lag > 0.0 else (cvx, cvy)
        t = 0.0
        tx, ty = target
        period, step = self.period_s, self._step
        accel = self.plant.value
        command_accel = self.max_accel if lag > 0.0 else accel
        while t < duration_s - 1e-9:
            left = duration_s - t
            dt = left if left < period else period  # min() without the builtin's call overhead
            if lag > 0.0:  # the command as ``command`` makes it: a_max, at most _LEAD_MPS ahead of the plant
                cvx, cvy = _within_lead(cvx, cvy, vx, vy)
            cx, cy, cvx, cvy, _ = step(x, y, cvx, cvy, tx, ty, dt, command_accel, accel)
            if lag > 0.0:
                share = dt / lag if dt < lag else 1.0
                ax, ay = (cvx - vx) * share, (cvy - vy) * share
                dv = math.hypot(ax, ay)
                if dv > accel * dt:
                    ax, ay = ax * accel * dt / dv, ay * accel * dt / dv
                vx, vy = vx + ax, vy + ay
                x, y = x + vx * dt, y + vy * dt
            else:
                x, y, vx, vy = cx, cy, cvx, cvy
            t += dt
            if abs(x - tx) < 1e-4 and abs(y - ty) < 1e-4 and abs(vx) < 1e-3 and abs(vy) < 1e-3 and abs(cvx) < 1e-3 and abs(cvy) < 1e-3:
                return ChassisMotion(tx, ty, 0.0, 0.0)
        return ChassisMotion(x, y, vx, vy)

    def predict_heading(self, alpha: float, duration_s: float) -> float:
        """The heading after ``duration_s`` of the proportional yaw law (alpha at t_h)."""
        return wrap_angle(alpha) * math.exp(-self.heading_gain * max(duration_s, 0.0))
