"""The actuation law: the arm's velocity command turned into each motor's MIT-mode targets.

The strategies and the policy output joint velocities (cmd/arm ``qd``). Motors driven on that
alone (kp = 0, kd = 1.5) would follow a swing with a velocity time constant of 0.2-0.4 s and
droop under gravity, so every arm command goes through ``ArmActuation`` on its way to the device,
the CAN arm and the simulated arm alike:

* ``p_des``: the velocity command integrated into a position target, kept within the URDF range.
  It is anchored to the measured position when a hold (all-zero command) begins, so a stop does
  not spring back or on to where the integration had got, and it is kept within
  ``MAX_LEAD_RAD`` of the measured position: a joint held back (torque saturated, blocked)
  would otherwise wind the target up and release it as a jump when it frees.
* ``v_des``: the velocity command itself.
* ``tau_ff``: the torque the URDF's rigid-body model needs for this motion (inverse dynamics by
  RNEA at the measured position, the commanded velocity and the acceleration from the change of
  the commanded velocity over one control period): gravity, Coriolis and inertia, clipped to the
  URDF effort. The chassis is taken as still (its accelerations are not in the model).

The motors then run tau = kp (p_des - p) + kd (v_des - v) + tau_ff with the gains of
[drivers.arm] (``hamletd.core.mit_motor_model``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hamletd.control.kinematics import rpy_matrix
from hamletd.core.devices import ArmCommand
from hamletd.core.errors import InputError
from hamletd.core.robot_model import CHASSIS_JOINTS, JOINT_NAMES, NUM_JOINTS, ArmLimits, arm_limits, read_urdf_joints
from hamletd.core.input_files import read_bytes

# A target this far ahead of the measured position gives kp x 0.1 rad of spring at most (6 N m at
# the shoulder's kp = 60): enough to make up a lag, not to fling a released joint.
MAX_LEAD_RAD = 0.1
# Where the control stage logs each actuator command it writes (a raw input: not compared by
# replay --check, which recomputes it from the logged states).
GRAVITY_MPS2 = 9.81
_MOVABLE = ("revolute", "continuous")


@dataclass(frozen=True)
class _Body:
    """One link below the chassis: the joint into it and its inertia, in the parent's frame."""

    parent: int  # index into the body list, -1: the chassis (at rest)
    joint: int  # arm joint index (JOINT_NAMES), -1: fixed
    origin_r: np.ndarray  # parent -> joint frame rotation
    origin_p: np.ndarray
    axis: np.ndarray  # joint axis in the body frame
    mass: float
    com: np.ndarray  # centre of mass, body frame
    inertia: np.ndarray  # about the centre of mass, body frame


def _inertial(link: ET.Element | None, where: str) -> tuple[float, np.ndarray, np.ndarray]:
    node = link.find("inertial") if link is not None else None
    if node is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    mass = node.find("mass")
    origin = node.find("origin")
    inertia = node.find("inertia")
    try:
        m = float(mass.get("mass", mass.get("value", "0"))) if mass is not None else 0.0
        xyz = np.array([float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()])
        rpy = np.array([float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()])
        if inertia is None:
            tensor = np.zeros((3, 3))
        else:
            g = {k: float(inertia.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
            tensor = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
    except ValueError:
        raise InputError(f"{where}: inertial values are not numbers") from None
    r = rpy_matrix(rpy)
    return m, xyz, r @ tensor @ r.T


class ArmDynamics:
    """Inverse dynamics of the arm (everything the chassis carries) from the URDF, by RNEA."""

    def __init__(self, urdf: Path, gravity: float = GRAVITY_MPS2) -> None:
        joints = read_urdf_joints(urdf)
        root = ET.fromstring(read_bytes(Path(urdf), "URDF file"))
        links = {link.get("name", ""): link for link in root.iter("link")}
        base = joints[CHASSIS_JOINTS[-1]].child if CHASSIS_JOINTS[-1] in joints else None
        if base is None:
            raise InputError(f"{urdf}: joint {CHASSIS_JOINTS[-1]} missing")
        index: dict[str, int] = {base: -1}
        bodies: list[_Body] = []
        pending = list(joints.values())
        while pending:  # breadth first from the chassis: parents come before children
            grown = [j for j in pending if j.parent in index]
            if not grown:
                break
            for j in grown:
                pending.remove(j)
                movable = j.kind in _MOVABLE
                if movable and j.name not in JOINT_NAMES:
                    raise InputError(f"{urdf}: movable joint {j.name} on the arm is not one of {', '.join(JOINT_NAMES)}")
                if not movable and j.kind != "fixed":
                    raise InputError(f"{urdf}: joint {j.name}: {j.kind} joints are not supported on the arm")
                m, com, inertia = _inertial(links.get(j.child), f"{urdf}: link {j.child}")
                axis = np.asarray(j.axis, dtype=float)
                bodies.append(_Body(
                    parent=index[j.parent], joint=JOINT_NAMES.index(j.name) if movable else -1,
                    origin_r=rpy_matrix(j.origin_rpy), origin_p=np.asarray(j.origin_xyz, dtype=float),
                    axis=axis / np.linalg.norm(axis) if movable else axis, mass=m, com=com, inertia=inertia,
                ))
                index[j.child] = len(bodies) - 1
        # The base accelerates up at g: gravity, RNEA's way.
        self._g = (0.0, 0.0, gravity)
        self._plain = [
            (b.parent, b.joint, tuple(map(tuple, b.origin_r.tolist())), tuple(b.origin_p.tolist()), tuple(b.axis.tolist()),
             b.mass, tuple(b.com.tolist()), tuple(map(tuple, b.inertia.tolist())))
            for b in bodies
        ]

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torques (N m) for this motion, gravity included, in JOINT_NAMES order."""
        return np.array(self.torques(_floats(q), _floats(qd), _floats(qdd)))

    def torques(self, q_: list[float], qd_: list[float], qdd_: list[float]) -> list[float]:
        """``inverse_dynamics`` on plain floats (the actuation law's per-tick path)."""
        # Written out in one function: numpy's per-call overhead on 3-vectors is ten times the
        # arithmetic, and so is a Python call per cross product.
        rots: list[tuple] = []
        kinematic: list[tuple] = []  # per body: angular velocity, angular acceleration, linear acceleration
        force: list[tuple] = []
        moment: list[tuple] = []
        for parent, joint, r, (px, py, pz), (kx, ky, kz), m, (cx, cy, cz), inertia in self._plain:
            if joint >= 0:
                # r = origin rotation x Rodrigues(axis, q)
                angle = q_[joint]
                c, s = math.cos(angle), math.sin(angle)
                t = 1.0 - c
                s00, s01, s02 = c + kx * kx * t, kx * ky * t - kz * s, kx * kz * t + ky * s
                s10, s11, s12 = ky * kx * t + kz * s, c + ky * ky * t, ky * kz * t - kx * s
                s20, s21, s22 = kz * kx * t - ky * s, kz * ky * t + kx * s, c + kz * kz * t
                (a0, a1, a2), (b0, b1, b2), (d0, d1, d2) = r
                r = (
                    (a0 * s00 + a1 * s10 + a2 * s20, a0 * s01 + a1 * s11 + a2 * s21, a0 * s02 + a1 * s12 + a2 * s22),
                    (b0 * s00 + b1 * s10 + b2 * s20, b0 * s01 + b1 * s11 + b2 * s21, b0 * s02 + b1 * s12 + b2 * s22),
                    (d0 * s00 + d1 * s10 + d2 * s20, d0 * s01 + d1 * s11 + d2 * s21, d0 * s02 + d1 * s12 + d2 * s22),
                )
            if parent < 0:
                wx = wy = wz = dwx = dwy = dwz = 0.0
                ax, ay, az = self._g
            else:
                (wx, wy, wz), (dwx, dwy, dwz), (ax, ay, az) = kinematic[parent]
            # acceleration of this body's origin (parent frame): a_p + dw x p + w x (w x p)
            tx, ty, tz = wy * pz - wz * py, wz * px - wx * pz, wx * py - wy * px
            ux, uy, uz = dwy * pz - dwz * py, dwz * px - dwx * pz, dwx * py - dwy * px
            vx, vy, vz = wy * tz - wz * ty, wz * tx - wx * tz, wx * ty - wy * tx
            aox, aoy, aoz = ax + ux + vx, ay + uy + vy, az + uz + vz
            # into this body's frame: r transposed
            (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
            wix, wiy, wiz = r00 * wx + r10 * wy + r20 * wz, r01 * wx + r11 * wy + r21 * wz, r02 * wx + r12 * wy + r22 * wz
            dwix, dwiy, dwiz = r00 * dwx + r10 * dwy + r20 * dwz, r01 * dwx + r11 * dwy + r21 * dwz, r02 * dwx + r12 * dwy + r22 * dwz
            aix, aiy, aiz = r00 * aox + r10 * aoy + r20 * aoz, r01 * aox + r11 * aoy + r21 * aoz, r02 * aox + r12 * aoy + r22 * aoz
            if joint >= 0:
                vel, acc = qd_[joint], qdd_[joint]
                bx, by, bz = kx * vel, ky * vel, kz * vel
                dwix, dwiy, dwiz = (
                    dwix + kx * acc + (wiy * bz - wiz * by),
                    dwiy + ky * acc + (wiz * bx - wix * bz),
                    dwiz + kz * acc + (wix * by - wiy * bx),
                )
                wix, wiy, wiz = wix + bx, wiy + by, wiz + bz
            rots.append(r)
            kinematic.append(((wix, wiy, wiz), (dwix, dwiy, dwiz), (aix, aiy, aiz)))
            tx, ty, tz = wiy * cz - wiz * cy, wiz * cx - wix * cz, wix * cy - wiy * cx
            ux, uy, uz = dwiy * cz - dwiz * cy, dwiz * cx - dwix * cz, dwix * cy - dwiy * cx
            vx, vy, vz = wiy * tz - wiz * ty, wiz * tx - wix * tz, wix * ty - wiy * tx
            fx, fy, fz = m * (aix + ux + vx), m * (aiy + uy + vy), m * (aiz + uz + vz)
            (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = inertia
            iwx, iwy, iwz = i00 * wix + i01 * wiy + i02 * wiz, i10 * wix + i11 * wiy + i12 * wiz, i20 * wix + i21 * wiy + i22 * wiz
            idx, idy, idz = i00 * dwix + i01 * dwiy + i02 * dwiz, i10 * dwix + i11 * dwiy + i12 * dwiz, i20 * dwix + i21 * dwiy + i22 * dwiz
            force.append((fx, fy, fz))
            moment.append((
                idx + (wiy * iwz - wiz * iwy) + (cy * fz - cz * fy),
                idy + (wiz * iwx - wix * iwz) + (cz * fx - cx * fz),
                idz + (wix * iwy - wiy * iwx) + (cx * fy - cy * fx),
            ))
        torques = [0.0] * NUM_JOINTS
        for i in range(len(self._plain) - 1, -1, -1):
            parent, joint, _, (px, py, pz), (kx, ky, kz) = self._plain[i][:5]
            (mx, my, mz), (fx, fy, fz) = moment[i], force[i]
            if joint >= 0:
                torques[joint] = kx * mx + ky * my + kz * mz
            if parent >= 0:
                (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rots[i]
                fpx, fpy, fpz = r00 * fx + r01 * fy + r02 * fz, r10 * fx + r11 * fy + r12 * fz, r20 * fx + r21 * fy + r22 * fz
                mpx, mpy, mpz = r00 * mx + r01 * my + r02 * mz, r10 * mx + r11 * my + r12 * mz, r20 * mx + r21 * my + r22 * mz
                (f0x, f0y, f0z), (m0x, m0y, m0z) = force[parent], moment[parent]
                force[parent] = (f0x + fpx, f0y + fpy, f0z + fpz)
                moment[parent] = (
                    m0x + mpx + (py * fpz - pz * fpy),
                    m0y + mpy + (pz * fpx - px * fpz),
                    m0z + mpz + (px * fpy - py * fpx),
                )
        return torques


@dataclass(frozen=True)
class ActuatorCommandLog:
    """An actuator command as logged on RAW_ARM_COMMAND, stamped with the tick that wrote it."""

    t_ns: int
    qd: np.ndarray
    p_des: np.ndarray
    v_des: np.ndarray
    tau_ff: np.ndarray

    @classmethod
    def of(cls, t_ns: int, command: ArmCommand) -> "ActuatorCommandLog":
        assert command.p_des is not None and command.v_des is not None and command.tau_ff is not None
        return cls(t_ns, command.qd, command.p_des, command.v_des, command.tau_ff)

    def command(self) -> ArmCommand:
        return ArmCommand(qd=self.qd, p_des=self.p_des, v_des=self.v_des, tau_ff=self.tau_ff)


class ArmActuation:
    """Velocity commands -> (p_des, v_des, tau_ff) per joint, one control period at a time."""

    def __init__(self, urdf: Path, period_s: float, limits: ArmLimits | None = None) -> None:
        self.dynamics = ArmDynamics(urdf)
        self.period_s = period_s
        limits = limits if limits is not None else arm_limits(urdf)
        # Plain floats per joint: five-element numpy calls cost more than the arithmetic (every tick).
        self._lower, self._upper = limits.lower.tolist(), limits.upper.tolist()
        self._velocity, self._reverse_velocity = limits.velocity.tolist(), (-limits.velocity).tolist()
        self._effort, self._reverse_effort = limits.effort.tolist(), (-limits.effort).tolist()
        self._target: list[float] | None = None
        self._last_qd = [0.0] * NUM_JOINTS
        self._holding = False

    def reset(self, q: np.ndarray) -> None:
        """Start from the measured pose, at rest (start-up, after a stop)."""
        self._target = _clipped(_floats(q), self._lower, self._upper)
        self._last_qd = [0.0] * NUM_JOINTS
        self._holding = False

    def command(self, q: np.ndarray, qd: np.ndarray) -> ArmCommand:
        """The actuator command for the velocity command ``qd`` with the arm measured at ``q``."""
        q_ = _floats(q)
        qd_ = _clipped(_floats(qd), self._reverse_velocity, self._velocity)
        if self._target is None:
            self.reset(q)
        assert self._target is not None
        hold = not any(qd_)
        if hold and not self._holding:
            self._target = _clipped(q_, self._lower, self._upper)
        self._holding = hold
        period = self.period_s
        target = [
            min(max(min(max(p + v * period, m - MAX_LEAD_RAD), m + MAX_LEAD_RAD), lo), hi)
            for p, v, m, lo, hi in zip(self._target, qd_, q_, self._lower, self._upper)
        ]
        self._target = target
        accel = [(v - last) / period for v, last in zip(qd_, self._last_qd)]
        self._last_qd = qd_
        tau_ff = _clipped(self.dynamics.torques(q_, qd_, accel), self._reverse_effort, self._effort)
        qd_array = np.array(qd_)
        return ArmCommand(qd=qd_array, p_des=np.array(target), v_des=qd_array.copy(), tau_ff=np.array(tau_ff))


def _floats(values: np.ndarray) -> list[float]:
    return np.asarray(values, dtype=float).tolist()


def _clipped(values: list[float], lower: list[float], upper: list[float]) -> list[float]:
    return [min(max(v, lo), hi) for v, lo, hi in zip(values, lower, upper)]
