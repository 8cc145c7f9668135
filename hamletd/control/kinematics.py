"""Kinematics of the robot read from the URDF: FK of racket_face, the arm's IK, the chassis IK.

The arm chain runs from the ``chassis`` link (the robot frame R: origin at the chassis centre on
the floor) through the five joints of ``JOINT_NAMES`` to ``racket_face``, whose +z is the face
normal. Five joints meet five constraints: the face centre's position (3) and the face normal's
direction (2; a rotation about the normal leaves the stroke unchanged). Either side of the face
may hit, so the normal constraint is on the axis, not its sign.

The paper's IK(p_r, R_r, v_r) = (q, q_dot) is ``ArmKinematics.ik`` followed by ``joint_velocity``;
"compute q_1:2 as p_tar using IK" is ``ArmKinematics.chassis_ik``, which solves the whole body
(chassis x, y and the arm) for a racket at p_h with the arm close to a preferred hitting posture.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hamletd.core.errors import InputError
from hamletd.core.robot_model import (
    JOINT_NAMES, NUM_JOINTS, RACKET_FACE_LINK, ROBOT_LINK, ArmLimits, joint_chain, read_urdf_joints,
)

_MOVABLE = ("revolute", "continuous")
_PHI_SAMPLES = 120  # racket shaft angles sampled to bracket the closed-form IK's roots
_POLISHED_CANDIDATES = 3  # closed-form solutions (nearest the seed first) tried before giving up
_PREFERENCE_GAIN = 0.5  # share of the way to the preferred posture taken per chassis IK step
_VELOCITY_REGULARISER = 1e-9 * np.eye(3)
_CHASSIS_IK_REGULARISER = 1e-6 * np.eye(3)


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def clip_to(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """np.clip(x, lower, upper), the same result at a third of its cost on joint vectors."""
    return np.minimum(np.maximum(x, lower), upper)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def yaw_matrix(alpha: float) -> np.ndarray:
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pitch_matrix(beta: float) -> np.ndarray:
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _perpendicular_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit vector n to a right-handed orthonormal frame."""
    # Scalar arithmetic (a = n x z, or n x x near the poles; b = n x a): numpy costs 5x on 3-vectors.
    nx, ny, nz = np.asarray(n, dtype=float).tolist()
    ax, ay, az = (ny, -nx, 0.0) if abs(nz) < 0.9 else (0.0, nz, -ny)
    length = math.sqrt(ax * ax + ay * ay + az * az)
    ax, ay, az = ax / length, ay / length, az / length
    return np.array((ax, ay, az)), np.array((ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax))


@dataclass(frozen=True)
class _ChainJoint:
    name: str
    origin_p: np.ndarray
    origin_r: np.ndarray
    movable: bool
    # R_origin @ Rodrigues(axis, q) = R_origin + sin q * RK + (1 - cos q) * RK2
    rk: np.ndarray
    rk2: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class _ArmGeometry:
    """The arm structure the closed-form IK knows: yaw, two pitches, roll along the forearm, pitch."""

    shoulder: np.ndarray  # shoulder pitch centre in the robot frame
    l1: float  # shoulder to elbow
    l2: float  # elbow to wrist pitch (through the forearm roll)
    l3: float  # wrist pitch to the face centre, along the racket shaft
    yaw_height: float  # arm_yaw joint origin above the robot frame
    roll_offset: float  # elbow to the forearm roll joint origin
    mount: np.ndarray  # racket link -> racket_face rotation


_STRUCTURE_AXES = ((0, 0, 1), (0, 1, 0), (0, 1, 0), (0, 0, 1), (0, 1, 0))


def _closed_form_geometry(chain: list[_ChainJoint]) -> _ArmGeometry | None:
    """Link lengths when the chain has the structure of the closed-form IK, else None."""
    movable = [j for j in chain if j.movable]
    if [tuple(np.round(j.axis, 9)) for j in movable] != [tuple(float(v) for v in a) for a in _STRUCTURE_AXES]:
        return None
    if chain[0] is not movable[0] or any(not j.movable for j in chain[:5]) or len(chain) != 6:
        return None
    mount = chain[5]
    along_z = all(abs(j.origin_p[0]) < 1e-9 and abs(j.origin_p[1]) < 1e-9 for j in chain)
    straight = all(np.allclose(j.origin_r, np.eye(3)) for j in movable)
    face_normal_is_racket_x = np.allclose(mount.origin_r[:, 2], (1.0, 0.0, 0.0), atol=1e-9)
    if not (along_z and straight and face_normal_is_racket_x):
        return None
    z = [float(j.origin_p[2]) for j in chain]
    return _ArmGeometry(
        shoulder=np.array((0.0, 0.0, z[0] + z[1])), l1=z[2], l2=z[3] + z[4], l3=z[5],
        yaw_height=z[0], roll_offset=z[3], mount=mount.origin_r,
    )


@dataclass(frozen=True)
class ArmFrames:
    """Every joint's origin and world axis along the chain, and the racket face pose (robot frame)."""

    joint_origins: np.ndarray  # (5, 3)
    joint_axes: np.ndarray  # (5, 3)
    p: np.ndarray  # racket face centre
    R: np.ndarray  # racket face orientation; column 2 is the face normal

    @property
    def normal(self) -> np.ndarray:
        return self.R[:, 2]

    def jacobian(self) -> np.ndarray:
        """(6, 5): rows 0-2 linear velocity of the face centre, rows 3-5 angular velocity."""
        # axis x (p - origin) per joint in scalar arithmetic: a third of the column-wise numpy cost.
        px, py, pz = self.p.tolist()
        columns = []
        for (ax, ay, az), (ox, oy, oz) in zip(self.joint_axes.tolist(), self.joint_origins.tolist()):
            rx, ry, rz = px - ox, py - oy, pz - oz
            columns.append((ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx, ax, ay, az))
        return np.array(columns).T


@dataclass(frozen=True)
class IKSolution:
    q: np.ndarray
    position_error_m: float
    normal_error_rad: float
    iterations: int

    def converged(self, position_tol_m: float = 2e-3, normal_tol_rad: float = 1e-2) -> bool:
        return self.position_error_m <= position_tol_m and self.normal_error_rad <= normal_tol_rad


@dataclass(frozen=True)
class ChassisIKSolution:
    """Chassis position q_1:2 (world x, y) and arm posture putting the racket face at the hit point."""

    chassis_xy: np.ndarray
    q: np.ndarray
    face: np.ndarray  # racket face centre in the robot frame in that posture
    height_error_m: float
    normal_error_rad: float


def _normal_error(normal: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation vector (small-angle) turning the face axis onto the target axis, either side."""
    nx, ny, nz = normal.tolist()
    tx, ty, tz = target.tolist() if float(normal @ target) >= 0.0 else (-target).tolist()
    return np.array((ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx))


def _angle_between_axes(a: np.ndarray, b: np.ndarray) -> float:
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    lengths = math.sqrt((ax * ax + ay * ay + az * az) * (bx * bx + by * by + bz * bz))
    return math.acos(min(1.0, abs(ax * bx + ay * by + az * bz) / lengths))


# ik_dls, the damped least squares (Levenberg-Marquardt) IK:
# The face normal's error weighs like this many metres per radian: a degree (17 mrad) counts as
# about 5 mm of position, the accuracy a racket face needs in both.
_IK_NORMAL_WEIGHT_M = 0.3
# Converged: a weighted residual of 10 um (its square, m^2), far below what the swing can tell.
_IK_CONVERGED_COST = 1e-10
# Damping schedule (squared damping, m^2): shrink after a kept step, grow after a refused one.
# Marquardt (1963) used one factor of 10 both ways; these grow faster than they shrink, so a refused
# direction is not retried at nearly the same damping. The exact values are this code's own choice.
_IK_DAMPING_SHRINK = 9.0
_IK_DAMPING_GROW = 16.0
_IK_MIN_DAMPING2 = 1e-8  # keeps J^T J + lambda^2 I well conditioned at a singular pose
_IK_MAX_DAMPING2 = 1e4  # steps this damped are ~1e-4 of the gradient's: no progress left, stop
# An unreachable target's nearest pose lies down a shallow valley: a step gaining less than this
# share of the error is the end of it (sub-millimetre from where 40 more steps end, measured on the
# hall serves' unreachable targets), and 40 steps at ~60 us were the control tick's longest burst.
_IK_STALL_GAIN = 1e-3
_IK_FALLBACK_ITERATIONS = 20


class ArmKinematics:
    """FK, Jacobian and IK of the 5-DOF arm as described by the URDF (robot frame R)."""

    def __init__(self, urdf_path: str | Path) -> None:
        path = Path(urdf_path)
        joints = read_urdf_joints(path)
        chain = joint_chain(joints, ROBOT_LINK, RACKET_FACE_LINK, path)
        movable = tuple(j.name for j in chain if j.kind in _MOVABLE)
        if movable != JOINT_NAMES:
            raise InputError(f"{path}: arm chain joints {movable} differ from the joint order {JOINT_NAMES}")
        for j in chain:
            if j.kind not in _MOVABLE and j.kind != "fixed":
                raise InputError(f"{path}: joint {j.name}: type {j.kind} not supported in the arm chain")
        self._chain: list[_ChainJoint] = []
        for j in chain:
            r0 = rpy_matrix(j.origin_rpy)
            axis = j.axis / np.linalg.norm(j.axis) if j.kind in _MOVABLE else np.zeros(3)
            k = _skew(axis)
            self._chain.append(
                _ChainJoint(j.name, j.origin_xyz.astype(float), r0, j.kind in _MOVABLE, r0 @ k, r0 @ k @ k, axis)
            )
        sel = [joints[n] for n in JOINT_NAMES]
        self.limits = ArmLimits(
            lower=np.array([j.lower for j in sel]),
            upper=np.array([j.upper for j in sel]),
            velocity=np.array([j.velocity for j in sel]),
            effort=np.array([j.effort for j in sel]),
        )
        self.urdf_path = path
        self._speed_weights = np.diag(1.0 / self.limits.velocity**2)  # joint_velocity's effort term
        self._geometry = _closed_form_geometry(self._chain)
        self._phi_step = 2.0 * math.pi / _PHI_SAMPLES
        self._phi_grid = np.arange(_PHI_SAMPLES) * self._phi_step
        # The closed form's four branches: (yaw toward the wrist or away) x (elbow sign).
        self._yaw_offsets = np.array([[0.0], [0.0], [math.pi], [math.pi]])
        self._horizontal_signs = np.array([[1.0], [1.0], [-1.0], [-1.0]])
        self._elbow_signs = np.array([[1.0], [-1.0], [1.0], [-1.0]])

    def with_limits(self, lower: np.ndarray, upper: np.ndarray) -> "ArmKinematics":
        """The same arm with narrower joint ranges (the safety layer's guards) for planning."""
        narrowed = copy.copy(self)
        lim = self.limits
        narrowed.limits = ArmLimits(
            lower=np.maximum(lim.lower, lower), upper=np.minimum(lim.upper, upper), velocity=lim.velocity, effort=lim.effort
        )
        return narrowed

    # ------------------------------------------------------------------ forward kinematics
    def frames(self, q: np.ndarray) -> ArmFrames:
        """Joint origins and axes and the racket face pose at joint angles q (robot frame)."""
        if self._geometry is not None:
            return self._frames_closed_form(q)
        return self._frames_chain(q)

    def _frames_closed_form(self, q: np.ndarray) -> ArmFrames:
        """``frames`` for the structure the closed-form IK knows, in scalar arithmetic (the chain
        product of small numpy matrices costs several times as much, and this is the IK's loop)."""
        g = self._geometry
        assert g is not None
        q0, q1, q2, q3, q4 = np.asarray(q, dtype=float).tolist()
        c0, s0 = math.cos(q0), math.sin(q0)
        c1, s1 = math.cos(q1), math.sin(q1)
        c12, s12 = math.cos(q1 + q2), math.sin(q1 + q2)
        c3, s3 = math.cos(q3), math.sin(q3)
        c4, s4 = math.cos(q4), math.sin(q4)
        # forearm frame Rz(q0) Ry(q1 + q2): columns x2, y2, z2
        x2 = (c0 * c12, s0 * c12, -s12)
        y2 = (-s0, c0, 0.0)
        z2 = (c0 * s12, s0 * s12, c12)
        # after the roll (about z2) and the wrist pitch (about the rolled y)
        x3 = (c3 * x2[0] + s3 * y2[0], c3 * x2[1] + s3 * y2[1], c3 * x2[2])
        y3 = (c3 * y2[0] - s3 * x2[0], c3 * y2[1] - s3 * x2[1], -s3 * x2[2])
        x4 = (c4 * x3[0] - s4 * z2[0], c4 * x3[1] - s4 * z2[1], c4 * x3[2] - s4 * z2[2])
        z4 = (s4 * x3[0] + c4 * z2[0], s4 * x3[1] + c4 * z2[1], s4 * x3[2] + c4 * z2[2])
        sh = g.shoulder[2]
        ex, ey, ez = g.l1 * c0 * s1, g.l1 * s0 * s1, sh + g.l1 * c1
        wx, wy, wz = ex + g.l2 * z2[0], ey + g.l2 * z2[1], ez + g.l2 * z2[2]
        a = g.roll_offset
        # One array for all of it (rows: origins, axes, racket axes, face centre), the fields views.
        rows = np.array(
            (
                (0.0, 0.0, g.yaw_height),
                (0.0, 0.0, sh),
                (ex, ey, ez),
                (ex + a * z2[0], ey + a * z2[1], ez + a * z2[2]),
                (wx, wy, wz),
                (0.0, 0.0, 1.0),
                y2,
                y2,
                z2,
                y3,
                x4,
                y3,
                z4,
                (wx + g.l3 * z4[0], wy + g.l3 * z4[1], wz + g.l3 * z4[2]),
            )
        )
        return ArmFrames(rows[:5], rows[5:10], rows[13], rows[10:13].T @ g.mount)

    def _frames_chain(self, q: np.ndarray) -> ArmFrames:
        """``frames`` by the product of the URDF's joint transforms, for any serial chain."""
        p = np.zeros(3)
        rot = np.eye(3)
        origins = np.empty((NUM_JOINTS, 3))
        axes = np.empty((NUM_JOINTS, 3))
        i = 0
        for joint in self._chain:
            p = p + rot @ joint.origin_p
            if joint.movable:
                qi = float(q[i])
                local = joint.origin_r + math.sin(qi) * joint.rk + (1.0 - math.cos(qi)) * joint.rk2
                rot = rot @ local
                origins[i] = p
                axes[i] = rot @ joint.axis
                i += 1
            else:
                rot = rot @ joint.origin_r
        return ArmFrames(origins, axes, p, rot)

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Racket face centre and orientation (column 2: normal) in the robot frame."""
        f = self.frames(q)
        return f.p, f.R

    # ------------------------------------------------------------------ inverse kinematics
    def ik(self, p_target: np.ndarray, normal_target: np.ndarray, q_seed: np.ndarray) -> IKSolution:
        """IK(p_r, R_r): joint angles placing the face centre at ``p_target``, normal along ``normal_target``.

        A warm start (``q_seed`` the solution for a nearby target) converges in a few damped least
        squares steps; otherwise every closed-form solution within the joint limits is found
        (``_closed_form``), the one nearest ``q_seed`` is kept and polished; without one (target
        out of reach, or a URDF of another structure) damped least squares runs from ``q_seed``
        and returns the nearest reachable pose. Check ``converged`` on the result.
        """
        n_t = np.asarray(normal_target, dtype=float)
        n_t = n_t / np.linalg.norm(n_t)
        p_t = np.asarray(p_target, dtype=float)
        seed = clip_to(np.asarray(q_seed, dtype=float), self.limits.lower, self.limits.upper)
        # A warm start from the last solution of a nearby target needs a few steps only.
        warm = self.ik_dls(p_t, n_t, seed, max_iterations=3)
        if warm.converged():
            return warm
        candidates = self._closed_form(p_t, n_t) if self._geometry is not None else np.empty((0, NUM_JOINTS))
        scale = self.limits.upper - self.limits.lower
        order = np.argsort(np.sum(((candidates - seed) / scale) ** 2, axis=1))
        best: IKSolution | None = None
        for start in [*candidates[order[:_POLISHED_CANDIDATES]], seed]:
            solution = self.ik_dls(p_t, n_t, start, max_iterations=8 if start is not seed else _IK_FALLBACK_ITERATIONS)
            if solution.converged():
                return solution
            if best is None or solution.position_error_m < best.position_error_m:
                best = solution
        assert best is not None
        return best

    def ik_dls(
        self,
        p_target: np.ndarray,
        normal_target: np.ndarray,
        q_seed: np.ndarray,
        max_iterations: int = 40,
        damping: float = 0.02,
    ) -> IKSolution:
        """Damped least squares (Levenberg-Marquardt) from the warm start ``q_seed``.

        A step is kept only if it lowers the error (else the damping grows and the step shrinks),
        joint limits are enforced at every step, so an unreachable target ends at the nearest
        reachable pose; a kept step that gains less than ``_IK_STALL_GAIN`` of the error ends it.
        """
        lower, upper = self.limits.lower, self.limits.upper
        n_t = np.asarray(normal_target, dtype=float)
        n_t = n_t / np.linalg.norm(n_t)
        q = clip_to(np.asarray(q_seed, dtype=float), lower, upper)
        lam2 = damping * damping
        eye = np.eye(NUM_JOINTS)

        def residual(frames: ArmFrames) -> tuple[np.ndarray, float]:
            e = np.concatenate((p_target - frames.p, _IK_NORMAL_WEIGHT_M * _normal_error(frames.normal, n_t)))
            return e, float(e @ e)

        f = self.frames(q)
        e, cost = residual(f)
        it = 0
        while it < max_iterations and cost > _IK_CONVERGED_COST:
            it += 1
            jac = f.jacobian()
            jac[3:] *= _IK_NORMAL_WEIGHT_M
            step = np.linalg.solve(jac.T @ jac + lam2 * eye, jac.T @ e)
            q_try = clip_to(q + step, lower, upper)
            f_try = self.frames(q_try)
            e_try, cost_try = residual(f_try)
            if cost_try < cost:
                stalled = cost - cost_try < _IK_STALL_GAIN * cost
                q, f, e, cost = q_try, f_try, e_try, cost_try
                lam2 = max(lam2 / _IK_DAMPING_SHRINK, _IK_MIN_DAMPING2)
                if stalled:
                    break
            else:
                lam2 *= _IK_DAMPING_GROW
                if lam2 > _IK_MAX_DAMPING2:
                    break
        return IKSolution(
            q=q,
            position_error_m=float(np.linalg.norm(p_target - f.p)),
            normal_error_rad=_angle_between_axes(f.normal, n_t),
            iterations=it,
        )

    def _closed_form(self, p_target: np.ndarray, n_t: np.ndarray) -> np.ndarray:
        """IK solutions within the joint limits for the arm structure of our URDF (to be polished).

        The racket shaft d is perpendicular to the normal, so it is one angle phi on a circle; the
        wrist sits at p - l3 d, which fixes yaw, shoulder and elbow (two elbow branches, two yaw
        branches); the wrist axis d x n must then be perpendicular to the forearm's roll axis, a
        scalar condition g(phi) = 0 whose roots are bracketed on a grid of phi. Roll and wrist
        pitch follow (two mirror solutions: either side of the face hits). All of it is evaluated
        on the whole grid at once and the joint angles are interpolated at each root, so the
        solutions are a few milliradians off; ``ik`` polishes the one it keeps.
        """
        geo = self._geometry
        a, b = _perpendicular_basis(n_t)
        phis = self._phi_grid
        d = np.outer(np.cos(phis), a) + np.outer(np.sin(phis), b)
        rel = p_target - geo.l3 * d - geo.shoulder
        hxy = np.hypot(rel[:, 0], rel[:, 1])
        cos_e = (hxy * hxy + rel[:, 2] * rel[:, 2] - geo.l1 * geo.l1 - geo.l2 * geo.l2) / (2.0 * geo.l1 * geo.l2)
        # A little beyond full stretch still brackets the root of a nearly straight arm.
        reachable = np.abs(cos_e) <= 1.02
        if not reachable.any():
            return np.empty((0, NUM_JOINTS))
        w = _cross_rows(d, np.broadcast_to(n_t, d.shape))
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        # Rows: the four (yaw, elbow) branches; columns: the phi grid.
        e = self._elbow_signs * np.arccos(np.clip(cos_e, -1.0, 1.0))
        yaw = np.arctan2(rel[:, 1], rel[:, 0]) + self._yaw_offsets
        cy, sy = np.cos(yaw), np.sin(yaw)
        h = self._horizontal_signs * hxy
        sh = np.arctan2(h, rel[:, 2]) - np.arctan2(geo.l2 * np.sin(e), geo.l1 + geo.l2 * np.cos(e))
        t = sh + e
        ct, st = np.cos(t), np.sin(t)
        # The forearm frame Rz(yaw) Ry(t) has columns fx, fy, fz; d and the wrist axis w seen from it.
        d_f0 = ct * (cy * d[:, 0] + sy * d[:, 1]) - st * d[:, 2]
        d_f1 = -sy * d[:, 0] + cy * d[:, 1]
        d_f2 = st * (cy * d[:, 0] + sy * d[:, 1]) + ct * d[:, 2]
        w_f0 = ct * (cy * w[:, 0] + sy * w[:, 1]) - st * w[:, 2]
        w_f1 = -sy * w[:, 0] + cy * w[:, 1]
        g = st * (cy * w[:, 0] + sy * w[:, 1]) + ct * w[:, 2]
        g_next = np.roll(g, -1, axis=1)
        bracket = reachable & np.roll(reachable, -1)
        rows, cols = np.nonzero(bracket & (g * g_next <= 0.0) & (g != g_next))
        if rows.size == 0:
            return np.empty((0, NUM_JOINTS))
        nxt = (cols + 1) % len(phis)
        frac = (g[rows, cols] / (g[rows, cols] - g[rows, nxt]))[:, None]
        out = []
        for sign in (1.0, -1.0):
            roll = np.arctan2(-sign * w_f0, sign * w_f1)
            wrist = np.arctan2(np.cos(roll) * d_f0 + np.sin(roll) * d_f1, d_f2)
            joints = np.stack((np.arctan2(sy, cy), sh, e, roll, wrist), axis=2)
            j0, j1 = joints[rows, cols], joints[rows, nxt]
            delta = j1 - j0
            out.append(j0 + frac * np.arctan2(np.sin(delta), np.cos(delta)))
        q = np.concatenate(out)
        q[:, 0] = np.arctan2(np.sin(q[:, 0]), np.cos(q[:, 0]))
        # Interpolated roots a hair beyond a limit are kept (clipped): the polish fixes them.
        tol = 5e-3
        lower, upper = self.limits.lower, self.limits.upper
        inside = np.all((q >= lower - tol) & (q <= upper + tol), axis=1)
        return np.clip(q[inside], lower, upper)

    def joint_velocity(self, q: np.ndarray, v_target: np.ndarray, tilt_weight: float) -> np.ndarray:
        """IK's q_dot: the face centre moves at ``v_target`` with the least joint effort.

        Minimises sum (q_dot_i / v_max_i)^2 + tilt_weight |omega_perp|^2 subject to J_v q_dot = v,
        where omega_perp is the rate at which the face normal tilts: a face that tilts less during
        contact makes the return less sensitive to timing errors, but holding it perfectly still
        costs joint speed that the motors may not have (tilt_weight, s^2/rad^2, sets the trade).
        """
        f = self.frames(q)
        jac = f.jacobian()
        tilt = np.array(_perpendicular_basis(f.normal)) @ jac[3:]
        cost = self._speed_weights + tilt_weight * (tilt.T @ tilt)
        cost_inv = np.linalg.inv(cost)
        jv = jac[:3]
        v = np.asarray(v_target, dtype=float)
        return cost_inv @ jv.T @ np.linalg.solve(jv @ cost_inv @ jv.T + _VELOCITY_REGULARISER, v)

    def chassis_ik(
        self,
        p_hit: np.ndarray,
        normal_world: np.ndarray,
        alpha: float,
        q_preferred: np.ndarray,
        q_start: np.ndarray | None = None,
        max_iterations: int = 30,
    ) -> ChassisIKSolution:
        """Chassis position q_1:2 (world) and arm angles putting the face centre at ``p_hit``.

        The chassis translation takes up the horizontal placement, so the arm meets the height and
        the normal (3 constraints) and spends its two spare degrees of freedom staying near the
        preferred hitting posture: ``q_preferred`` describes a stroke toward +x of the robot, so it
        is first turned by the arm yaw to the normal's azimuth, then Gauss-Newton steps on the
        constraints with the preference projected into their null space. ``q_start`` (the last
        solution for a nearby hit) saves most of the iterations.
        """
        lower, upper = self.limits.lower, self.limits.upper
        rot = yaw_matrix(alpha)
        n_r = rot.T @ (np.asarray(normal_world, dtype=float) / np.linalg.norm(normal_world))
        preferred = np.asarray(q_preferred, dtype=float).copy()
        preferred[0] += math.atan2(n_r[1], n_r[0]) if math.hypot(n_r[0], n_r[1]) > 1e-6 else 0.0
        preferred = clip_to(preferred, lower, upper)
        q = preferred.copy() if q_start is None else clip_to(np.asarray(q_start, dtype=float), lower, upper)
        z_hit = float(p_hit[2])
        tilt_basis = np.array(_perpendicular_basis(n_r))  # (2, 3): the normal's two tilt directions
        at_lower, at_upper = lower + 1e-9, upper - 1e-9
        task = np.empty((3, NUM_JOINTS))
        res = np.empty(3)
        free = np.ones(NUM_JOINTS)
        for _ in range(max_iterations):
            f = self.frames(q)
            jac = f.jacobian()
            res[0] = z_hit - f.p[2]
            res[1:] = tilt_basis @ _normal_error(f.normal, n_r)
            task[0] = jac[2]
            task[1:] = tilt_basis @ jac[3:]
            toward_preferred = _PREFERENCE_GAIN * (preferred - q)
            held_low, held_high = q <= at_lower, q >= at_upper
            # Active set: a joint held at a limit by the last step leaves the problem to the others.
            for _ in range(2):
                masked = task * free
                pinv = masked.T @ np.linalg.inv(masked @ masked.T + _CHASSIS_IK_REGULARISER)
                step = pinv @ res + (np.diag(free) - pinv @ masked) @ toward_preferred
                blocked = (held_low & (step < 0.0)) | (held_high & (step > 0.0))
                if not blocked.any():
                    break
                free = np.where(blocked, 0.0, free)
            q = clip_to(q + step, lower, upper)
            if float(step @ step) < 1e-8:
                break
        f = self.frames(q)
        face_world = rot @ f.p
        chassis_xy = np.asarray(p_hit[:2], dtype=float) - face_world[:2]
        return ChassisIKSolution(
            chassis_xy=chassis_xy,
            q=q,
            face=f.p,
            height_error_m=abs(z_hit - float(f.p[2])),
            normal_error_rad=_angle_between_axes(f.normal, n_r),
        )
