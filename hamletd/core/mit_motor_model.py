"""The MIT-mode motor firmware's law and the geared actuator behind it, as one model.

The firmware (Ben Katz's mini-cheetah motor controller, which T-Motor AK, CubeMars and Damiao
motors follow) runs, at its own tens of kHz, the law

    tau = kp (p_des - p) + kd (v_des - v) + tau_ff

on the command last received, saturated at the motor's torque range. Around that law this model
puts the actuator's imperfections, each one a parameter that is off at its default (so with all of
them off it is the exact law on a rigid rotor):

* a torque-speed curve: full torque up to ``rated_speed``, falling linearly to zero at
  ``no_load_speed`` for torque that drives along the motion (braking torque stays available);
* Coulomb and viscous friction of the gearbox, on the motor side;
* backlash: the rotor turns freely inside a dead band of ``backlash`` rad before it meets the
  output again (an inelastic contact), which needs a rotor inertia of its own;
* the reflected rotor inertia (rotor inertia times the gear ratio squared), on the motor side;
* encoder quantisation: the position the law sees and reports, on ``encoder_bits`` over the
  protocol's position range;
* command latency with jitter: a command takes effect ``latency_s`` plus a uniform draw in
  ``[0, latency_jitter_s]`` after it was given (seeded RNG), never before an earlier one.

``MitMotor.advance`` integrates the actuator and the load it drives (a rigid inertia with a bias
torque held over the call: gravity, Coriolis) in substeps of ``substep_s``; the stiff linear part
(kp, kd, viscous) is implicit, so a substep is stable for any inertia, however light. It returns
the mean torque the gearbox passed to the load, which is what a multibody simulator applies.
The emulator (drivers) and the simulator's arm (sim_backend) both run their joints on it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class MitCommand:
    """One MIT-mode command as the firmware applies it (joint side units)."""

    p_des: float = 0.0
    v_des: float = 0.0
    kp: float = 0.0
    kd: float = 0.0
    tau_ff: float = 0.0


OFF = MitCommand()


@dataclass(frozen=True)
class MitMotorParams:
    torque_min: float
    torque_max: float
    rated_speed_radps: float = math.inf
    no_load_speed_radps: float = math.inf
    coulomb_friction_nm: float = 0.0
    viscous_friction_nms: float = 0.0
    backlash_rad: float = 0.0
    rotor_inertia_kgm2: float = 0.0
    encoder_bits: int = 0  # 0: exact position
    position_range: tuple[float, float] = (-12.5, 12.5)
    latency_s: float = 0.0
    latency_jitter_s: float = 0.0
    substep_s: float = 0.0005

    def __post_init__(self) -> None:
        if not self.torque_min <= 0.0 <= self.torque_max:
            raise ValueError(f"torque range [{self.torque_min}, {self.torque_max}] must hold 0")
        if not 0.0 < self.rated_speed_radps <= self.no_load_speed_radps:
            raise ValueError("need 0 < rated_speed_radps <= no_load_speed_radps")
        for name in ("coulomb_friction_nm", "viscous_friction_nms", "backlash_rad", "rotor_inertia_kgm2", "latency_s", "latency_jitter_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0")
        if self.backlash_rad > 0.0 and self.rotor_inertia_kgm2 <= 0.0:
            raise ValueError("backlash needs a rotor inertia (the rotor moves on its own inside the dead band)")
        if not 0 <= self.encoder_bits <= 32:
            raise ValueError("encoder_bits must be 0 (exact) to 32")
        if not self.substep_s > 0.0:
            raise ValueError("substep_s must be > 0")


class MitMotor:
    """One joint's motor: its command queue, the law, the backlash state; the load is the caller's."""

    def __init__(self, params: MitMotorParams, rng: np.random.Generator | None = None) -> None:
        self.params = params
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.command = OFF
        self._pending: deque[tuple[int, MitCommand]] = deque()
        self._last_due_ns = -(1 << 62)
        self.gap = 0.0  # rotor minus output position, inside [-backlash/2, backlash/2]
        self.rotor_velocity = 0.0  # differs from the output's only while the rotor floats in the gap
        self.engaged = params.backlash_rad == 0.0
        self.torque = 0.0  # the motor's torque at the last substep (what it reports)

    @property
    def params(self) -> MitMotorParams:
        return self._params

    @params.setter
    def params(self, params: MitMotorParams) -> None:
        """New parameters (the emulator sets its friction, for one) re-derive what advance uses."""
        self._params = params
        low, high = params.position_range
        self._quantum = (high - low) / ((1 << params.encoder_bits) - 1) if params.encoder_bits else 0.0
        self._p_low = low
        self._half_gap = 0.5 * params.backlash_rad
        self._grid: tuple[float, int, float, int] = (math.nan, 1, 0.0, 0)  # (dt, substeps, their h, in ns) of the last advance
        # advance's parameters, unpacked at once
        self._constants = (
            params.rotor_inertia_kgm2, params.viscous_friction_nms, params.coulomb_friction_nm, params.torque_min, params.torque_max,
            params.rated_speed_radps, params.no_load_speed_radps, params.no_load_speed_radps - params.rated_speed_radps,
            self._quantum, self._p_low, self._half_gap,
        )

    # ------------------------------------------------------------------ commands
    def submit(self, t_ns: int, command: MitCommand) -> None:
        p = self.params
        delay = p.latency_s + (p.latency_jitter_s * self._rng.random() if p.latency_jitter_s > 0.0 else 0.0)
        due = max(t_ns + int(round(delay * NS_PER_S)), self._last_due_ns)  # the bus keeps the order
        self._last_due_ns = due
        self._pending.append((due, command))
        self._take_due(t_ns)  # without latency it applies at once

    def apply_now(self, command: MitCommand) -> None:
        """Take ``command`` at once, dropping those still in flight (disable, safe state)."""
        self._pending.clear()
        self.command = command

    def _take_due(self, t_ns: int) -> None:
        pending = self._pending
        while pending and pending[0][0] <= t_ns:
            self.command = pending.popleft()[1]

    # ------------------------------------------------------------------ sensing
    def encoder(self, output_position: float) -> float:
        """The motor's position reading (rotor side, through the gap), quantised."""
        p = output_position + self.gap
        q = self._quantum
        return p if q == 0.0 else self._p_low + round((p - self._p_low) / q) * q

    def reset(self) -> None:
        """The output was moved by hand (teleport): the rotor sits in the middle of the gap at rest."""
        self.gap = 0.0
        self.rotor_velocity = 0.0
        self.engaged = self.params.backlash_rad == 0.0
        self.torque = 0.0

    # ------------------------------------------------------------------ the law
    def available(self, velocity: float, tau: float) -> float:
        """``tau`` saturated at the torque range and, along the motion, at the torque-speed curve."""
        p = self.params
        tau = min(max(tau, p.torque_min), p.torque_max)
        speed = abs(velocity)
        if speed > p.rated_speed_radps and tau * velocity > 0.0:
            span = p.no_load_speed_radps - p.rated_speed_radps
            scale = 0.0 if speed >= p.no_load_speed_radps else (1.0 if span == math.inf else (p.no_load_speed_radps - speed) / span)
            tau *= scale
        return tau

    # ------------------------------------------------------------------ integration
    def advance(self, t_ns: int, dt: float, position: float, velocity: float, inertia: float, bias: float) -> tuple[float, float, float]:
        """Integrate ``dt`` s from ``t_ns``: the output at (position, velocity) with ``inertia``
        (kg m^2, output side, without the rotor) and ``bias`` (N m the output needs at zero
        acceleration: gravity and the like). Returns (position, velocity, mean torque on the output).

        Engaged, rotor and output move as one body under ``_law_implicit``, then the gearbox passes
        on the output's share; inside the backlash gap the rotor runs under ``_law_implicit`` alone
        and the output under its bias alone, until they meet again (an inelastic impact). Both are
        written out here on plain floats, in ``_law_implicit``'s operations, with the motor's state
        in locals and what stays fixed over the call (the command's terms, h / inertia) computed
        once: the simulator runs this for every joint at every substep."""
        if dt != self._grid[0]:
            steps = max(1, int(math.ceil(dt / self.params.substep_s - 1e-9)))
            h = dt / steps
            self._grid = (dt, steps, h, int(round(h * NS_PER_S)))
        _, steps, h, step_ns = self._grid
        j_rotor, b, coulomb, torque_min, torque_max, rated, no_load, span, quantum, p_low, half = self._constants
        g = h / (inertia + j_rotor)
        stick = coulomb * g
        viscous_den = 1.0 + g * b
        if j_rotor > 0.0:  # the rotor on its own, for substeps inside the gap
            g_rotor = h / j_rotor
            stick_rotor = coulomb * g_rotor
            viscous_den_rotor = 1.0 + g_rotor * b
            bias_drop = h * bias / inertia  # the output's velocity change under its bias alone
        gap, rotor_velocity, engaged, torque = self.gap, self.rotor_velocity, self.engaged, self.torque
        pending = self._pending
        command = None
        transmitted = 0.0
        for k in range(steps):
            if pending and pending[0][0] <= t_ns + k * step_ns:
                self._take_due(t_ns + k * step_ns)
            if self.command is not command:
                command = self.command
                kp, kd, p_des, v_des, tau_ff = command.kp, command.kd, command.p_des, command.v_des, command.tau_ff
                feed = kd * v_des
                kph = kp * h
                den = 1.0 + g * (kd + b + kph)
                if j_rotor > 0.0:
                    den_rotor = 1.0 + g_rotor * (kd + b + kph)
            p_meas = position + gap  # the encoder's reading
            if quantum != 0.0:
                p_meas = p_low + round((p_meas - p_low) / quantum) * quantum
            v = velocity
            if engaged:
                v_new = (v + g * (kp * (p_des - p_meas) + feed + tau_ff - bias)) / den
                tau = kp * (p_des - p_meas - h * v_new) + kd * (v_des - v_new) + tau_ff
                limited = torque_min if tau < torque_min else (torque_max if tau > torque_max else tau)  # available()
                speed = abs(v)
                if speed > rated and limited * v > 0.0:
                    limited *= 0.0 if speed >= no_load else (1.0 if span == math.inf else (no_load - speed) / span)
                if limited != tau:
                    tau = limited
                    v_new = (v + g * (tau - bias)) / viscous_den
                if stick > 0.0:  # Coulomb friction removes at most its impulse; a body it can stop, it holds
                    v_new = 0.0 if abs(v_new) <= stick else v_new - math.copysign(stick, v_new)
                # What the gearbox passes on: the output's own acceleration plus its bias.
                tau_out = inertia * (v_new - v) / h + bias
                if half == 0.0 or tau_out * gap > 0.0:
                    torque = tau
                    rotor_velocity = v_new
                    position, velocity = position + h * v_new, v_new
                    transmitted += tau_out
                    continue
                engaged = False  # the rotor would pull away from the tooth it pushes: it floats
                rotor_velocity = v
            # In the gap: _law_implicit on the rotor alone (no bias: the "- 0.0"s left out change nothing).
            w = rotor_velocity
            w_new = (w + g_rotor * (kp * (p_des - p_meas) + feed + tau_ff)) / den_rotor
            tau = kp * (p_des - p_meas - h * w_new) + kd * (v_des - w_new) + tau_ff
            limited = torque_min if tau < torque_min else (torque_max if tau > torque_max else tau)
            speed = abs(w)
            if speed > rated and limited * w > 0.0:
                limited *= 0.0 if speed >= no_load else (1.0 if span == math.inf else (no_load - speed) / span)
            if limited != tau:
                tau = limited
                w_new = (w + g_rotor * tau) / viscous_den_rotor
            if stick_rotor > 0.0:
                w_new = 0.0 if abs(w_new) <= stick_rotor else w_new - math.copysign(stick_rotor, w_new)
            v_out = v - bias_drop
            gap += h * (w_new - v_out)
            if abs(gap) >= half:
                # Contact: a perfectly inelastic impact of rotor and output.
                gap = math.copysign(half, gap)
                v_out = w_new = (j_rotor * w_new + inertia * v_out) / (j_rotor + inertia)
                engaged = True
            rotor_velocity = w_new
            torque = tau
            transmitted += inertia * (v_out - v) / h + bias
            position, velocity = position + h * v_out, v_out
        self.gap, self.rotor_velocity, self.engaged, self.torque = gap, rotor_velocity, engaged, torque
        if pending:
            self._take_due(t_ns + steps * step_ns)
        return position, velocity, transmitted / steps

    def _law_implicit(self, h: float, p_meas: float, v: float, inertia: float, bias: float) -> tuple[float, float]:
        """One implicit-Euler substep of a rigid body (inertia) under the law, viscous friction and
        bias: (new velocity, motor torque). Saturated torque is applied explicitly."""
        c = self.command
        b = self.params.viscous_friction_nms
        g = h / inertia
        v_new = (v + g * (c.kp * (c.p_des - p_meas) + c.kd * c.v_des + c.tau_ff - bias)) / (1.0 + g * (c.kd + b + c.kp * h))
        tau = c.kp * (c.p_des - p_meas - h * v_new) + c.kd * (c.v_des - v_new) + c.tau_ff
        limited = self.available(v, tau)
        if limited != tau:
            tau = limited
            v_new = (v + g * (tau - bias)) / (1.0 + g * b)
        # Coulomb friction removes at most its impulse; a body it can stop, it holds.
        stick = self.params.coulomb_friction_nm * g
        if stick > 0.0:
            v_new = 0.0 if abs(v_new) <= stick else v_new - math.copysign(stick, v_new)
        return v_new, tau
