"""The robot in pybullet: the project's URDF (planar chassis chain + 5-DOF arm + racket), driven the
way the real motors are driven.

* Arm: joint velocity commands, as the MIT-mode drives take them: each drive tracks the commanded
  velocity and the position that command integrates to (so it holds a pose against gravity
  without creeping), up to the joint's torque limit. The drives are pybullet's implicit joint
  motors: stable however small the inertia a joint sees (a wrist roll with the racket in line sees
  almost none), which explicit high-gain loops at the robot rate are not. Commands are clipped to
  the URDF velocity limits; pybullet's joint-limit constraints hold the position limits; a lag
  behind the integrated command beyond ``arm_max_lag_rad`` (a blocked joint) is given up, not
  wound up. Deactivated, the drives only damp (velocity decays, gravity still pulls).
* Chassis: world-frame (vx, vy) and yaw rate through ``ChassisDrive`` (velocity loops, traction
  limit, noise, heading deflection; body-level or per wheel, the [chassis] profile's limits),
  applied as efforts on the chassis joints; pybullet integrates the whole multibody, so the arm's
  swing pushes the base. Under ``[sim] localisation = "fused"`` the pose the chassis device reports
  is wheel odometry fused with simulated vision fixes (``localisation.py``).
* Commands reach the motors ``actuation_delay_ms`` after they were written.
"""

from __future__ import annotations

import contextlib
import math
from collections import deque
from pathlib import Path

import numpy as np

from hamletd.core.devices import ArmCommand, ArmState, ChassisState
from hamletd.config import HamletConfig
from hamletd.core.errors import InputError
from hamletd.core.robot_model import CHASSIS_JOINTS, JOINT_NAMES, NUM_JOINTS, RACKET_FACE_LINK, arm_limits, read_urdf_joints
from sim_backend.bullet import link_state, pybullet as p
from sim_backend.chassis_drive import ChassisDrive
from sim_backend.kinematic_calibration import KinematicCalibration
from sim_backend.localisation import FusedLocaliser
from sim_backend.mit_arm_plant import MitArmPlant
from sim_backend.racket_contact import FacePose

# The yaw loop's feedforward inertia: the chassis plus the arm's links about the mast, roughly.
_ARM_YAW_RADIUS_M = 0.3
# The vision fixes' noise: a stream of the seed apart from the stepper's (so that their draws
# leave every other draw as it was).
_LOCALISATION_STREAM = 0x10CA
# A URDF's chassis link mass may differ from the profile's mass_kg by this (rounding in the file).
_MASS_TOLERANCE = 1e-3
# A robot holding still with zero commands is left asleep (no pybullet step): joints this slow.
_REST_SPEED = 1e-4
_SETTLING_STEPS = 5


class SimRobot:
    def __init__(self, client: int, urdf: Path, config: HamletConfig, rng: np.random.Generator) -> None:
        self._client = client
        self._sim = sim = config.sim
        # The robot as built: pybullet loads the URDF with this robot's calibration errors, the
        # runtime's kinematics the nominal file (None: the URDF itself).
        self.calibration = KinematicCalibration.draw(sim)
        try:
            with contextlib.nullcontext(urdf) if self.calibration is None else self.calibration.urdf_file(urdf) as loaded:
                self.body = p.loadURDF(
                    str(loaded), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
                )
        except p.error:
            raise InputError(f"{urdf}: pybullet cannot load this URDF") from None
        index = {}
        face_link = None
        n_joints = p.getNumJoints(self.body, physicsClientId=client)
        for i in range(n_joints):
            info = p.getJointInfo(self.body, i, physicsClientId=client)
            index[info[1].decode()] = i
            if info[12].decode() == RACKET_FACE_LINK:
                face_link = i
        missing = [n for n in CHASSIS_JOINTS + JOINT_NAMES if n not in index]
        if missing:
            raise InputError(f"{urdf}: joints missing: {', '.join(missing)}")
        if face_link is None:
            raise InputError(f"{urdf}: link {RACKET_FACE_LINK} missing")
        self.face_link = face_link
        self.racket_link = p.getJointInfo(self.body, face_link, physicsClientId=client)[16]  # the face's parent
        self._chassis_idx = [index[n] for n in CHASSIS_JOINTS]
        self._arm_idx = [index[n] for n in JOINT_NAMES]
        self._all_idx = self._chassis_idx + self._arm_idx
        limits = arm_limits(urdf)
        self._qd_limit_list = limits.velocity.tolist()
        self._q_lower, self._q_upper = limits.lower.tolist(), limits.upper.tolist()
        self._effort = limits.effort.tolist()
        urdf_joints = read_urdf_joints(urdf)
        masses = [p.getDynamicsInfo(self.body, i, physicsClientId=client)[0] for i in range(-1, n_joints)]
        chassis_izz = p.getDynamicsInfo(self.body, index[CHASSIS_JOINTS[2]], physicsClientId=client)[2][2]
        arm_mass = float(sum(masses[i + 1] for i in self._arm_idx))
        profile = config.chassis.active
        chassis_mass = p.getDynamicsInfo(self.body, index[CHASSIS_JOINTS[2]], physicsClientId=client)[0]
        if abs(chassis_mass - profile.mass_kg) > _MASS_TOLERANCE * profile.mass_kg:
            raise InputError(
                f"{urdf}: chassis link mass {chassis_mass:g} kg is not chassis.profiles.{config.chassis.profile}.mass_kg ({profile.mass_kg:g})"
            )
        self.drive = ChassisDrive(
            sim,
            profile,
            float(sum(masses)),
            chassis_izz + arm_mass * _ARM_YAW_RADIUS_M**2,
            min(urdf_joints[n].effort for n in CHASSIS_JOINTS[:2]),
            urdf_joints[CHASSIS_JOINTS[2]].effort,
            rng,
        )
        dt = 1.0 / sim.robot_hz
        self._hold_gains = [min(1.0, dt / sim.arm_hold_time_constant_s)] * NUM_JOINTS
        self._velocity_gains = [1.0] * NUM_JOINTS
        self._max_lag = sim.arm_max_lag_rad
        self._hold_tau = max(sim.arm_hold_time_constant_s, dt)
        self._lags: list[float] = []
        self._lags_for: list[float] | None = None  # the command the lags were computed for
        self._damping_gain = min(1.0, dt / sim.arm_damping_time_constant_s)
        # No air drag on the links (pybullet's default 0.04 would brake the chassis like a wall of
        # air); the URDF's joint damping stays.
        for link in range(-1, n_joints):
            p.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=client)
        # The chassis joints are effort-driven: switch off pybullet's default velocity motors there.
        p.setJointMotorControlArray(
            self.body, self._chassis_idx, p.VELOCITY_CONTROL, forces=[0.0] * 3, physicsClientId=client
        )
        self._delay_ns = int(round(sim.actuation_delay_ms * 1e6))
        self._arm_queue: deque[tuple[int, list[float]]] = deque()
        self._chassis_queue: deque[tuple[int, tuple[float, float, float]]] = deque()
        self._chassis_cmd = (0.0, 0.0, 0.0)
        self._arm_cmd = [0.0] * NUM_JOINTS
        self._q_ref = [0.0] * NUM_JOINTS  # where the velocity commands integrate to
        self._holding = False
        self._settling = _SETTLING_STEPS
        self.arm_mode = "velocity"
        self._impulse: tuple[np.ndarray, np.ndarray] | None = None
        # A step computes the state at its end; readers see it once the clock gets there.
        self.step_end_ns = 0
        self.state_ns = 0  # time of the state readers see
        self.simulated_ns = 0  # time of pybullet's state (the last step's end, or the last reset)
        self._raw: tuple = ()
        self._published: tuple = ()
        # [sim] arm_plant = "mit": the joints torque-driven by the MIT motor model instead.
        self._mit = MitArmPlant(client, self.body, self._all_idx, self._arm_idx, config, limits, rng) if sim.arm_plant == "mit" else None
        self._sensed: tuple | None = None  # mit: the motors' (q, tau) readings of _raw
        self._published_sensed: tuple | None = None
        self._refresh()
        self._published, self._published_sensed = self._raw, self._sensed
        self.localiser: FusedLocaliser | None = None
        if sim.localisation == "fused":
            self.localiser = FusedLocaliser(
                self.drive.jacobian, config.drivers.chassis.localisation.parameters(), sim.localisation_fix_sigma_m,
                math.radians(sim.localisation_fix_sigma_deg), sim.localisation_fix_age_ms, sim.localisation_fix_hz,
                np.random.default_rng(np.random.SeedSequence(sim.seed, spawn_key=(_LOCALISATION_STREAM,))),
            )
            self._restart_localiser(0)

    # -- commands ----------------------------------------------------------------------------------
    def command_arm(self, t_ns: int, qd: np.ndarray, actuator: ArmCommand | None = None) -> None:
        """``qd`` drives the "position" plant; the "mit" plant takes the whole actuator command
        (velocity only when it carries no MIT targets)."""
        if self._mit is not None:
            self._mit.submit(t_ns + self._delay_ns, actuator if actuator is not None else ArmCommand(qd))
            return
        # clipped in plain floats: np.clip's overhead exceeds five comparisons
        values = np.asarray(qd, dtype=float).tolist()
        clipped = [min(max(v, -limit), limit) for v, limit in zip(values, self._qd_limit_list, strict=True)]
        self._arm_queue.append((t_ns + self._delay_ns, clipped))

    def command_chassis(self, t_ns: int, vx: float, vy: float, omega: float) -> None:
        self._chassis_queue.append((t_ns + self._delay_ns, (float(vx), float(vy), float(omega))))

    def set_arm_mode(self, mode: str) -> None:
        """"velocity": the drives track commands; "damping": the safe state, joints only damped."""
        if mode not in ("velocity", "damping"):
            raise ValueError(f"unknown arm mode {mode!r}")
        if mode != self.arm_mode:
            self.arm_mode = mode
            self._arm_queue.clear()
            self._arm_cmd = [0.0] * NUM_JOINTS
            self._q_ref = [s[0] for s in self._raw[3:]]
            self._holding = False
            if self._mit is not None:
                if mode == "damping":
                    self._mit.damp()
                else:
                    self._mit.hold(self._raw)
            elif mode == "damping":
                p.setJointMotorControlArray(
                    self.body, self._arm_idx, p.VELOCITY_CONTROL, targetVelocities=[0.0] * NUM_JOINTS,
                    forces=self._effort, velocityGains=[self._damping_gain] * NUM_JOINTS, physicsClientId=self._client,
                )

    def apply_impulse(self, impulse: np.ndarray, point: np.ndarray) -> None:
        """An impulse (N s) on the racket face at a world point, spread over the next step."""
        self._impulse = (np.asarray(impulse, dtype=float), np.asarray(point, dtype=float))

    # -- simulation ----------------------------------------------------------------------------------
    def reset(self, xy: tuple[float, float], alpha: float, q: np.ndarray, t_ns: int) -> None:
        """Teleport at ``t_ns``: chassis pose and joint angles, everything at rest, pending commands
        dropped."""
        c = self._client
        for i, value in zip(self._all_idx, (xy[0], xy[1], alpha, *q)):
            p.resetJointState(self.body, i, float(value), 0.0, physicsClientId=c)
        self._arm_queue.clear()
        self._chassis_queue.clear()
        self._chassis_cmd = (0.0, 0.0, 0.0)
        self._arm_cmd = [0.0] * NUM_JOINTS
        self._impulse = None
        self._refresh()
        if self._mit is not None:
            self._mit.reset(self._raw)
            self._sensed = self._mit.sensed(self._raw)  # the gap closed by the reset
        self._published, self._published_sensed = self._raw, self._sensed
        self.state_ns = self.simulated_ns = t_ns
        self._q_ref = [s[0] for s in self._raw[3:]]
        self._holding = False
        self._settling = _SETTLING_STEPS
        self._restart_localiser(t_ns)

    def _restart_localiser(self, t_ns: int) -> None:
        if self.localiser is not None:
            (x, *_), (y, *_), (alpha, *_) = self._raw[:3]
            self.localiser.restart(t_ns, x, y, alpha)

    def step(self, t_ns: int, dt: float) -> None:
        """Advance the robot from ``t_ns`` by ``dt`` seconds."""
        queue = self._arm_queue
        while queue and queue[0][0] <= t_ns:
            self._arm_cmd = queue.popleft()[1]
        cq = self._chassis_queue
        while cq and cq[0][0] <= t_ns:
            self._chassis_cmd = cq.popleft()[1]
        self.step_end_ns = self.simulated_ns = t_ns + round(dt * 1e9)
        if self._at_rest():
            if self.localiser is not None:
                self.localiser.on_step(self.step_end_ns, dt, self._raw, {})
            return
        raw = self._raw
        c = self._client
        arm_torques = None
        if self._mit is not None:
            arm_torques = self._mit.torques(raw, t_ns, dt)
        elif self.arm_mode == "velocity":
            self._drive_arm(raw, dt)
        efforts = self.drive.efforts(self._chassis_cmd, raw[0][1], raw[1][1], raw[2][1], raw[2][0], dt)
        if arm_torques is None:
            p.setJointMotorControlArray(self.body, self._chassis_idx, p.TORQUE_CONTROL, forces=efforts, physicsClientId=c)
        else:  # chassis and arm torque-driven alike: one call sets them all
            p.setJointMotorControlArray(self.body, self._all_idx, p.TORQUE_CONTROL, forces=efforts + arm_torques, physicsClientId=c)
        if self._impulse is not None:
            impulse, point = self._impulse
            self._impulse = None
            p.applyExternalForce(self.body, self.face_link, (impulse / dt).tolist(), point.tolist(), p.WORLD_FRAME, physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        self._refresh()
        if self.localiser is not None:
            self.localiser.on_step(self.step_end_ns, dt, self._raw, self.drive.sliding)

    def _at_rest(self) -> bool:
        """Holding still under zero commands: stepping would change nothing, so it is skipped
        (once the drives have taken the load after a reset, so the torques they report hold)."""
        if self._settling > 0:
            self._settling -= 1
            return False
        if self._mit is not None:
            return False  # torque-driven: motors with latency, friction and a gap never rest exactly
        if self.arm_mode != "velocity" or self._impulse is not None or any(self._arm_cmd) or any(self._chassis_cmd):
            return False
        return all(-_REST_SPEED < s[1] < _REST_SPEED for s in self._raw)

    def _drive_arm(self, raw: tuple, dt: float) -> None:
        """MIT-style targets for this step: the commanded velocity and its integrated position."""
        cmd = self._arm_cmd
        if self._holding and not any(cmd):
            return  # holding still: the targets already sent stand
        if cmd is not self._lags_for:
            # The drive makes up a lag at lag / tau on top of the command: never past the limit.
            self._lags = [
                min(self._max_lag, (limit - abs(c)) * self._hold_tau) for limit, c in zip(self._qd_limit_list, cmd)
            ]
            self._lags_for = cmd
        q_ref = self._q_ref
        for j, (state, c, lag, lower, upper) in enumerate(zip(raw[3:], cmd, self._lags, self._q_lower, self._q_upper)):
            q = state[0]
            r = q_ref[j] + c * dt
            if r > q + lag:
                r = q + lag
            elif r < q - lag:
                r = q - lag
            q_ref[j] = upper if r > upper else (lower if r < lower else r)
        p.setJointMotorControlArray(
            self.body, self._arm_idx, p.POSITION_CONTROL, targetPositions=q_ref, targetVelocities=cmd,
            forces=self._effort, positionGains=self._hold_gains, velocityGains=self._velocity_gains,
            physicsClientId=self._client,
        )
        self._holding = not any(cmd)

    def _refresh(self) -> None:
        self._raw = tuple(p.getJointStates(self.body, self._all_idx, physicsClientId=self._client))
        if self._mit is not None:
            self._sensed = self._mit.sensed(self._raw)

    def publish_until(self, t_ns: int) -> None:
        """Let readers see the last step's state if the clock has reached its time."""
        if self.step_end_ns <= t_ns:
            self._published, self._published_sensed = self._raw, self._sensed
            self.state_ns = self.step_end_ns

    # -- state -------------------------------------------------------------------------------------
    def chassis_state(self) -> ChassisState:
        return _chassis_state(self._published, self.state_ns)

    def true_chassis_state(self) -> ChassisState:
        """pybullet's chassis now, which readers may not see yet (privileged truth)."""
        return _chassis_state(self._raw, self.simulated_ns)

    @property
    def chassis_xy(self) -> tuple[float, float]:
        """Where the chassis is in pybullet now (the simulator's own bookkeeping)."""
        return self._raw[0][0], self._raw[1][0]

    def arm_state(self) -> ArmState:
        if self._published_sensed is not None:  # mit: what the motors report, not pybullet's joint
            q, tau = self._published_sensed
            return ArmState(t_ns=self.state_ns, q=np.array(q), qd=np.array([s[1] for s in self._published[3:]]), tau=np.array(tau))
        return _arm_state(self._published, self.state_ns)

    def true_arm_state(self) -> ArmState:
        """pybullet's arm now, which readers may not see yet (privileged truth): the true angles in
        the nominal URDF's convention (the encoders' zero errors added)."""
        state = _arm_state(self._raw, self.simulated_ns)
        if self.calibration is not None:
            state = ArmState(t_ns=state.t_ns, q=state.q + np.array(self.calibration.joint_offsets), qd=state.qd, tau=state.tau)
        return state

    def face_pose(self) -> FacePose:
        """The racket face's pose at the last step."""
        link = link_state(self.body, self.face_link, self._client)
        return FacePose(link.frame_position, link.frame_orientation)

    def face_motion(self) -> tuple[FacePose, np.ndarray, np.ndarray]:
        """The racket face's pose and its linear and angular velocity (world frame) at the last step,
        from one query (``face_pose`` spares pybullet the velocities where only the pose is needed)."""
        link = link_state(self.body, self.face_link, self._client, velocity=True)
        return FacePose(link.frame_position, link.frame_orientation), np.array(link.linear_velocity), np.array(link.angular_velocity)


def _chassis_state(joints: tuple, t_ns: int) -> ChassisState:
    (x, vx, *_), (y, vy, *_), (alpha, omega, *_) = joints[:3]
    return ChassisState(t_ns=t_ns, x=x, y=y, alpha=alpha, vx=vx, vy=vy, omega=omega)


def _arm_state(joints: tuple, t_ns: int) -> ArmState:
    q, qd, _, tau = zip(*joints[3:])  # (position, velocity, reaction wrench, motor torque) per joint
    return ArmState(t_ns=t_ns, q=np.array(q), qd=np.array(qd), tau=np.array(tau))
