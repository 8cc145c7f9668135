"""The safety layer clamps every limit and guard, judges the envelope, and a learned output that
leaves it hands the swing to pi_PM (logged as a fallback)."""

import math

import numpy as np
import pytest
from control_fakes import RecordingArm, arm_at, drifting_predictions
from onnx_models import constant_policy

from hamletd.core.devices import ChassisState
from hamletd.core.blackboard import Blackboard, NullTelemetry
from hamletd.config import load_config
from hamletd.control.kinematics import ArmKinematics
from hamletd.control.safety import SafetyLayer
from hamletd.control.stage import ControlStage
from hamletd.core.messages import BallEstimate
from hamletd.core.robot_model import JOINT_NAMES

CONFIG = load_config(None)
DT = 1.0 / CONFIG.loops.control_hz
READY = np.array(CONFIG.arm.ready_pose)


@pytest.fixture()
def layer():
    return SafetyLayer(ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf)), CONFIG.arm, DT)


def test_velocity_is_clamped_and_far_beyond_is_out_of_envelope(layer):
    vmax = layer.velocity
    layer.reset(vmax * 0.9)
    r = layer.filter(READY, vmax * 1.1)
    assert np.all(r.qd <= vmax + 1e-12) and "velocity" in r.clamped and r.safe
    r = layer.filter(READY, vmax * 3.0)
    assert "beyond the envelope" in str(r.violation)


def test_acceleration_and_jerk_are_clamped(layer):
    layer.reset()
    a_step = CONFIG.arm.max_accel_radps2 * DT
    j_step = CONFIG.arm.max_jerk_radps3 * DT * DT
    r1 = layer.filter(READY, np.full(5, 5.0))
    # from rest the first change is bounded by the jerk (the acceleration starts at zero)
    assert np.allclose(r1.qd, j_step) and "acceleration" in r1.clamped
    r2 = layer.filter(READY, np.full(5, 5.0))
    assert np.allclose(r2.qd - r1.qd, min(2 * j_step, a_step))
    qd = r2.qd
    for _ in range(10):
        prev = qd
        qd = layer.filter(READY, np.full(5, 5.0)).qd
        assert np.all(qd - prev <= a_step + 1e-12)


def test_joint_limits_and_base_guard_brake_in_time(layer):
    lim = layer.kinematics.limits
    q = READY.copy()
    q[2] = lim.upper[2] - 0.01  # elbow 1 cm of angle from its limit
    layer.reset(np.array([0, 0, 5.0, 0, 0]))
    r = layer.filter(q, np.array([0, 0, 5.0, 0, 0]))
    assert r.qd[2] <= 0.01 / DT + 1e-9 and r.qd[2] <= math.sqrt(2 * CONFIG.arm.max_accel_radps2 * 0.01) + 1e-9
    assert "joint guard" in r.clamped and r.safe  # a motor's range: clamped, not judged
    # shoulder may not lean back past the base-joint guard, even inside its URDF range
    q = READY.copy()
    q[1] = CONFIG.arm.shoulder_back_limit_rad
    layer.reset()
    r = layer.filter(q, np.array([0, -1.0, 0, 0, 0]))
    assert r.qd[1] >= -1e-12
    assert "shoulder_pitch past its back guard" in str(r.violation)
    i = JOINT_NAMES.index("arm_yaw")
    q = READY.copy()
    q[i] = CONFIG.arm.yaw_guard_rad
    layer.reset()
    assert layer.filter(q, np.array([1.0, 0, 0, 0, 0])).qd[i] <= 1e-12


def _pose_at_depth(layer, reason, target_depth):
    """A pose on a straight joint-space path from READY into the guard named ``reason``, that
    far from it (the path's first guard is that one)."""
    rng = np.random.default_rng(5)
    lim = layer.kinematics.limits
    for _ in range(20000):
        q_in = rng.uniform(np.maximum(lim.lower, layer.lower), np.minimum(lim.upper, layer.upper))
        depth, why = layer.guard_depth(q_in)
        if not (depth > 0.02 and reason in why):
            continue
        lo, hi = 0.0, 1.0  # bisect for the pose at the target depth along the path
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            if layer.guard_depth(READY + mid * (q_in - READY))[0] < target_depth:
                lo = mid
            else:
                hi = mid
        if reason in layer.guard_depth(READY + hi * (q_in - READY) * 1.001)[1]:
            return READY + lo * (q_in - READY), (q_in - READY) / np.linalg.norm(q_in - READY)
    raise AssertionError(f"no path into the {reason} found")


@pytest.mark.parametrize("reason", ["racket below the height guard", "self-collision zone"])
def test_cartesian_guards_stop_the_arm_short_of_the_zone(layer, reason):
    q, toward = _pose_at_depth(layer, reason, -0.005)
    qd_in = 2.0 * toward  # rad/s into the zone: reaches it within the look-ahead
    layer.reset(qd_in)
    r = layer.filter(q, qd_in)
    assert layer.guard_depth(q + r.qd * 2 * DT)[0] <= 1e-6
    assert str(r.violation).startswith("output steers the") and reason.split()[-1] in str(r.violation)
    # moving away from the zone is allowed
    layer.reset(-qd_in)
    away = layer.filter(q, -qd_in)
    assert np.allclose(away.qd, -qd_in) and away.safe


def test_non_finite_output_is_refused(layer):
    layer.reset()
    r = layer.filter(READY, np.array([np.nan, 0, 0, 0, 0]))
    assert str(r.violation) == "non-finite output" and np.all(np.isfinite(r.qd))


def _run_learned(tmp_path, value, ticks=120, hit_height=CONFIG.planner.H_b, scope="paper_rule", frozen=None,
                 chassis_xy=(-3.6, 0.0), chassis_vy=0.0, t_avail=None):
    model = constant_policy(tmp_path / "policy.onnx", value)
    config = CONFIG.with_overrides(arm={"strategy": "learned"}, policy={"model": str(model), "warmup_runs": 1, "scope": scope})
    board = Blackboard(mode="run")
    board.chassis = ChassisState(0, *chassis_xy, 0.0, 0.0, chassis_vy, 0.0)
    arm = RecordingArm()
    stage = ControlStage(config, board, NullTelemetry(), arm)
    preds = list(drifting_predictions(hit_height))
    messages = []
    for k in range(ticks):
        t_ns = 60_000_000 + k * 5_000_000
        while preds and preds[0][0] <= t_ns:
            board.prediction = preds.pop(0)[1]
            board.flight_started_ns = 0
        p = board.prediction.state0[:3]
        board.ball = BallEstimate(t_ns, 1, p, board.prediction.state0[3:], np.full(3, 0.01), 10, True)
        board.arm = arm_at(t_ns, READY)
        stage.step(t_ns)
        messages.append(board.arm_command)
        if frozen is not None:
            frozen.append(board.plan is not None and board.plan.frozen)
        if t_avail is not None:
            t_avail.append(math.inf if board.plan is None else board.plan.t_avail)
    return stage, messages


@pytest.mark.parametrize("value, note", [(float("nan"), "non-finite output"), (100.0, "beyond the envelope")])
def test_a_bad_learned_output_hands_the_swing_to_pi_pm(tmp_path, value, note):
    stage, messages = _run_learned(tmp_path, value)
    sources = [m.source for m in messages]
    first = sources.index("fallback")
    assert note in messages[first].note
    assert "learned" not in sources[first:]  # the rest of the swing is pi_PM's
    assert stage.fallbacks == 1
    assert all(np.all(np.isfinite(m.qd)) for m in messages)


def test_a_sane_learned_output_drives_the_arm(tmp_path):
    _, messages = _run_learned(tmp_path, 0.0)
    sources = {m.source for m in messages}
    assert "learned" in sources and "fallback" not in sources


def test_a_hit_off_the_paper_rule_is_pi_pms_once_the_plan_is_frozen(tmp_path):
    # F^_o's hit 0.4 m under H_b (as the frozen target's refinement toward a chassis left short
    # makes it): the stroke the policy never learned. It keeps the arm while early fits can still
    # move the hit, and pi_PM swings from the freeze on, for the rest of the flight.
    frozen = []
    stage, messages = _run_learned(tmp_path, 0.0, ticks=300, hit_height=CONFIG.planner.H_b - 0.4, frozen=frozen)
    sources = [m.source for m in messages]
    assert "learned" in sources and any(frozen)
    first_frozen = frozen.index(True)
    assert "learned" not in sources[first_frozen:] and "learned" in sources[:first_frozen]
    assert stage.off_rule_handovers == 1 and stage.fallbacks == 1


def test_an_H_b_hit_met_by_a_chassis_still_running_is_pi_pms_half_a_second_ahead(tmp_path):
    # The chassis stands where the planner sends it, measured at rest or still running sideways
    # at 4 m/s: from 4 m/s the planner's law cannot stop it in time, so the plan has it passing
    # p_base at speed, and the policy, which sees no chassis state, would return the shuttle with
    # that velocity added. pi_PM takes such a flight once the hit is under 0.5 s away, before the
    # freeze, so that it prepares its own swing; at rest the policy keeps it.
    planned, _ = _run_learned(tmp_path, 0.0, ticks=100)
    p_tar = tuple(float(v) for v in planned.planner.state.p_tar)
    handed_at = {}
    for vy in (0.0, 4.0):
        frozen, t_avail = [], []
        stage, messages = _run_learned(tmp_path, 0.0, ticks=200, frozen=frozen, chassis_xy=p_tar, chassis_vy=vy, t_avail=t_avail)
        sources = [m.source for m in messages]
        first_frozen = frozen.index(True)
        assert "learned" in sources[:first_frozen]
        handed = [k for k in range(first_frozen + 1) if sources[k] == "model" and "learned" in sources[:k]]
        handed_at[vy] = None if not handed else t_avail[handed[0]]
    assert handed_at[0.0] is None
    assert handed_at[4.0] is not None and CONFIG.planner.T_b < handed_at[4.0] <= 0.5


def test_every_hit_scope_leaves_the_same_flight_to_the_policy(tmp_path):
    stage, messages = _run_learned(tmp_path, 0.0, hit_height=CONFIG.planner.H_b - 0.4, scope="every_hit")
    assert "learned" in {m.source for m in messages}
    assert stage.off_rule_handovers == 0 and stage.fallbacks == 0
