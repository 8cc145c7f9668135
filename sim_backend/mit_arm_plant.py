"""The simulated arm's "mit" plant: each joint torque-driven by the MIT motor model.

Every joint runs ``hamletd.core.mit_motor_model.MitMotor`` on the actuator command the daemon
wrote (p_des, v_des, tau_ff with the [drivers.arm] gains kp, kd; a velocity-only command as
kp = 0 with the velocity kd), as pybullet TORQUE_CONTROL with its default velocity motors off.

Integration: an explicit torque law sampled once per robot step (2 ms) is unstable on the light
wrist joints (a wrist roll with the racket in line sees 3e-4 kg m^2: kd dt / J = 0.3 x 2 ms /
3e-4 = 2, past the explicit limit), so within each robot step the law runs in substeps of
``[sim] mit_substep_s`` on each joint as one rigid body: its diagonal of the arm's mass matrix
(pybullet's, at the step's start) under the bias torque the rest of the arm puts on it (pybullet's
inverse dynamics at zero acceleration, plus the URDF joint damping), the stiff part implicit. The
mean torque the gearbox passed on over those substeps is what pybullet applies for the step, so
the multibody follows the motor's own prediction, coupled through pybullet's full dynamics.
The reflected rotor inertia lives inside the motor model (pybullet never sees it: the output only
gets what the gearbox passes on), and so do friction, backlash, quantisation and latency.
"""

from __future__ import annotations

import numpy as np

from hamletd.config import HamletConfig
from hamletd.core.devices import ArmCommand
from hamletd.core.mit_motor_model import MitCommand, MitMotor, MitMotorParams
from hamletd.core.robot_model import NUM_JOINTS, ArmLimits
from sim_backend.bullet import pybullet as p


def motor_params(config: HamletConfig, limits: ArmLimits) -> list[MitMotorParams]:
    """Each joint's motor model from [sim] (the imperfections) and the URDF (torque, speed)."""
    sim = config.sim
    out = []
    for j, joint in enumerate(config.drivers.arm.joints):
        effort, speed = float(limits.effort[j]), float(limits.velocity[j])
        curve = sim.mit_no_load_speed_factor > 0.0
        out.append(MitMotorParams(
            torque_min=-effort, torque_max=effort,
            rated_speed_radps=sim.mit_rated_speed_factor * speed if curve else float("inf"),
            no_load_speed_radps=sim.mit_no_load_speed_factor * speed if curve else float("inf"),
            coulomb_friction_nm=sim.mit_coulomb_friction_nm[j], viscous_friction_nms=sim.mit_viscous_friction_nms[j],
            backlash_rad=sim.mit_backlash_rad, rotor_inertia_kgm2=sim.mit_rotor_inertia_kgm2[j],
            encoder_bits=sim.mit_encoder_bits, position_range=joint.position_range,
            latency_s=sim.mit_latency_ms * 1e-3, latency_jitter_s=sim.mit_latency_jitter_ms * 1e-3,
            substep_s=sim.mit_substep_s,
        ))
    return out


class MitArmPlant:
    def __init__(self, client: int, body: int, all_idx: list[int], arm_idx: list[int], config: HamletConfig,
                 limits: ArmLimits, rng: np.random.Generator) -> None:
        self._client, self._body = client, body
        self._all_idx, self._arm_idx = all_idx, arm_idx
        self._n_chassis = len(all_idx) - len(arm_idx)
        self._mass_rows = range(self._n_chassis, len(all_idx))  # the arm joints' rows of the mass matrix
        joints = config.drivers.arm.joints
        self._gains = [(j.kp, j.kd) for j in joints]
        self._velocity_kd = [j.velocity_kd for j in joints]
        self._damping_kd = [j.damping_kd for j in joints]
        self.motors = [MitMotor(params, rng) for params in motor_params(config, limits)]
        self._damping = [p.getJointInfo(body, i, physicsClientId=client)[6] for i in arm_idx]
        # The joints are torque-driven: pybullet's default velocity motors would brake them.
        p.setJointMotorControlArray(body, arm_idx, p.VELOCITY_CONTROL, forces=[0.0] * NUM_JOINTS, physicsClientId=client)
        self._zeros = [0.0] * len(all_idx)

    # -- commands ----------------------------------------------------------------------------------
    def submit(self, due_ns: int, command: ArmCommand) -> None:
        """The command as the motors' firmware gets it, ``due_ns`` after the bus delay."""
        if command.p_des is not None and command.v_des is not None and command.tau_ff is not None:
            rows = zip(command.p_des.tolist(), command.v_des.tolist(), command.tau_ff.tolist(), self._gains)
            commands = [MitCommand(pd, vd, kp, kd, tf) for pd, vd, tf, (kp, kd) in rows]
        else:  # velocity only: kp = 0 (the real driver's velocity frame)
            commands = [MitCommand(0.0, v, 0.0, kd, 0.0) for v, kd in zip(np.asarray(command.qd, dtype=float).tolist(), self._velocity_kd)]
        for motor, c in zip(self.motors, commands):
            motor.submit(due_ns, c)

    def hold(self, raw: tuple) -> None:
        """Hold the pose the arm is in, against gravity (activation, after a teleport)."""
        gravity = self._bias(raw, with_velocity=False)
        for motor, state, g, (kp, kd) in zip(self.motors, raw[self._n_chassis:], gravity, self._gains):
            motor.apply_now(MitCommand(state[0], 0.0, kp, kd, g))

    def damp(self) -> None:
        """The safe state: kp = 0, v = 0, the damping kd (gravity still pulls)."""
        for motor, kd in zip(self.motors, self._damping_kd):
            motor.apply_now(MitCommand(0.0, 0.0, 0.0, kd, 0.0))

    def reset(self, raw: tuple) -> None:
        for motor in self.motors:
            motor.reset()
        self.hold(raw)

    # -- simulation ----------------------------------------------------------------------------------
    def _bias(self, raw: tuple, with_velocity: bool = True, q: list[float] | None = None) -> list[float]:
        q = [s[0] for s in raw] if q is None else q
        v = [s[1] for s in raw] if with_velocity else self._zeros
        tau = p.calculateInverseDynamics(self._body, q, v, self._zeros, physicsClientId=self._client)
        return list(tau[self._n_chassis:])

    def torques(self, raw: tuple, t_ns: int, dt: float) -> list[float]:
        """This robot step's joint torques, for pybullet to apply over the step."""
        q = [s[0] for s in raw]
        mass = p.calculateMassMatrix(self._body, q, physicsClientId=self._client)
        bias = self._bias(raw, q=q)
        n = self._n_chassis
        return [
            motor.advance(t_ns, dt, position, velocity, mass[i][i], g + damping * velocity)[2]
            for motor, (position, velocity, _, _), i, g, damping in zip(self.motors, raw[n:], self._mass_rows, bias, self._damping)
        ]

    def sensed(self, raw: tuple) -> tuple[list[float], list[float]]:
        """What the motors report: position through the gear's gap and encoder, their torque
        (plain floats: taken every robot step, read as arrays only at the arm device's rate)."""
        n = self._n_chassis
        return [m.encoder(s[0]) for m, s in zip(self.motors, raw[n:])], [m.torque for m in self.motors]
