"""pi_PM's stroke: the impact model inverted (against the simulator's contact law), the return
shot through the drag model (against the shared integrator), and the swing that delivers it
(q^(t_h), q^_dot(t_h) met at t_h, within the joint limits, smooth across re-plans)."""

import numpy as np
import pytest

from hamletd.core.clock import NS_PER_S
from hamletd.config import load_config
from hamletd.control.hit_selection import HitTarget
from hamletd.control.impact_model import ImpactModel
from hamletd.control.kinematics import ArmKinematics
from hamletd.control.model_arm import ModelArm
from hamletd.control import return_shot
from hamletd.control.return_shot import RangeTable, plan_return, range_table
from hamletd.control.stroke import impact_model_of, plan_stroke
from hamletd.core.court import net_height
from hamletd.perception.drag_law import propagate_fixed_step
from hamletd.perception.flight_events import landing

# The inverse stroke against the simulator's law with the strings pi_PM assumes (ideal: no spread).
CONFIG = load_config(None).with_overrides(sim={"preset": "ideal"})


def test_the_inverse_stroke_reproduces_the_return_under_the_simulators_law():
    contact = pytest.importorskip("sim_backend.racket_contact")
    model = ImpactModel(CONFIG.arm.restitution, CONFIG.arm.friction)
    rng = np.random.default_rng(2)
    for _ in range(20):
        v_in = np.array([-2.5, 0.0, -5.0]) + rng.normal(0, 1.0, 3)
        v_out = np.array([13.0, 0.0, 7.0]) + rng.normal(0, 3.0, 3)
        n, v_r = model.stroke_for(v_in, v_out)
        assert np.allclose(np.cross(n, v_r), 0.0, atol=1e-9)  # the face moves along its normal
        out = contact.stroke_velocity(v_in, v_r, n, CONFIG.sim.racket_restitution, CONFIG.sim.racket_friction)
        assert np.allclose(out, v_out, atol=1e-6)
        assert np.allclose(model.outgoing(v_in, v_r, n), v_out, atol=1e-6)


@pytest.mark.parametrize("p_hit", [(-1.5, 0.5, 1.75), (-3.0, -1.0, 1.6), (-5.5, 1.8, 1.9)])
def test_the_return_lands_on_the_aim_point_over_the_net(p_hit):
    p_hit = np.array(p_hit)
    shot = plan_return(p_hit, 4.6, (4.3, 0.0), 0.3, 28.0)
    assert shot.feasible
    flight = landing(np.concatenate((p_hit, shot.velocity)), 4.6, dt=1e-3)
    assert np.allclose(flight.state[:2], [4.3, 0.0], atol=0.05)
    # where it crosses x = 0 it is at least 0.3 m above the tape
    t_net = 0.0
    state = np.concatenate((p_hit, shot.velocity))
    while state[0] < 0.0:
        state = propagate_fixed_step(state, 0.005, 4.6)
        t_net += 0.005
    assert state[2] >= net_height(state[1]) + 0.3 - 0.02


@pytest.mark.parametrize("aero_length", [2.5, 3.6, 4.6, 5.4])
@pytest.mark.parametrize("h0", [0.6, 1.2, 1.75, 2.6])
def test_the_range_tables_first_guess_is_within_a_percent_for_any_aerodynamic_length(h0, aero_length):
    table = RangeTable(28.0)
    for distance in (4.0, 7.0, 10.0, 13.0):
        guess = table.speed_for(h0, distance, aero_length)
        exact, shot = return_shot._speed_for_range(h0, np.radians(28.0), aero_length, distance, 0.0, guess)
        if abs(shot.range_m - distance) > 0.01:
            continue  # beyond the longest return this shuttle allows: the guess is only clamped
        assert guess == pytest.approx(exact, rel=0.01)


def test_the_table_changes_the_flights_flown_not_the_return(monkeypatch):
    table = range_table(28.0)  # built before the flights are counted
    flown = []
    real = return_shot.planar_flight
    monkeypatch.setattr(return_shot, "planar_flight", lambda *a: flown.append(a) or real(*a))
    for p_hit in ([-1.5, 0.5, 1.75], [-3.0, -1.0, 1.3], [-5.5, 1.8, 1.9]):
        flown.clear()
        with_table = plan_return(np.array(p_hit), 4.6, (4.3, 0.0), 0.3, 28.0, speed_guess=40.0, table=table)
        assert len(flown) <= 3
        without = plan_return(np.array(p_hit), 4.6, (4.3, 0.0), 0.3, 28.0, speed_guess=40.0)
        assert with_table.feasible and without.feasible
        assert np.allclose(with_table.landing_xy, without.landing_xy, atol=0.02)


def test_a_hit_at_the_net_under_the_tape_is_infeasible_without_flying_every_elevation(monkeypatch):
    table = range_table(28.0)
    flown = []
    real = return_shot.planar_flight
    monkeypatch.setattr(return_shot, "planar_flight", lambda *a: flown.append(a) or real(*a))
    shot = plan_return(np.array([-0.05, -1.9, 1.24]), 4.6, (4.3, 0.0), 0.3, 28.0, table=table)
    assert not shot.feasible and shot.elevation_rad == pytest.approx(np.radians(28.0))
    assert len(flown) <= 3  # every elevation's launch line passes under the tape: only the first is flown


def _goal(kin, arm):
    hit = HitTarget(1, int(1.0 * NS_PER_S), np.array([-2.5, 0.2, 1.75]), np.array([-2.5, 0.1, -5.0]), 4.6, True)
    stroke = plan_stroke(hit, CONFIG.arm, impact_model_of(CONFIG.arm))
    chassis = kin.chassis_ik(hit.p, stroke.normal, 0.0, np.array(CONFIG.arm.hit_posture))
    return hit, stroke, chassis


def test_the_swing_meets_the_hit_state_at_t_h_within_the_limits():
    kin = ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf))
    arm = ModelArm(kin, CONFIG.arm)
    hit, stroke, chassis = _goal(kin, arm)
    goal = arm.aim(hit, stroke, chassis.chassis_xy, 0.0, chassis.q)
    assert goal.position_error_m < 1e-3 and goal.speed_scale == 1.0
    # the racket velocity the joint rates give is the stroke's v_h
    assert np.allclose(kin.frames(goal.q).jacobian()[:3] @ goal.qd, stroke.v_racket, atol=1e-6)
    arm.rebase(0, np.array(CONFIG.arm.ready_pose))
    arm.plan_swing(int(0.2 * NS_PER_S), goal)
    at_hit = arm.trajectory.state_at(hit.t_h_ns)
    assert np.allclose(at_hit.q, goal.q, atol=1e-9) and np.allclose(at_hit.qd, goal.qd, atol=1e-9)
    for seg in arm.trajectory.segments:
        assert seg.within(arm.limits, slack=1.0 + 1e-6)


def test_re_planning_keeps_the_reference_smooth():
    kin = ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf))
    arm = ModelArm(kin, CONFIG.arm)
    hit, stroke, chassis = _goal(kin, arm)
    arm.rebase(0, np.array(CONFIG.arm.ready_pose))
    goal = arm.aim(hit, stroke, chassis.chassis_xy, 0.0, chassis.q)
    arm.plan_swing(int(0.2 * NS_PER_S), goal)
    t_replan = int(0.93 * NS_PER_S)  # inside the swing
    before = arm.trajectory.state_at(t_replan)
    moved = HitTarget(1, hit.t_h_ns + 4_000_000, hit.p + np.array([0.03, -0.02, 0.0]), hit.v, 4.6, False)
    arm.plan_swing(t_replan, arm.aim(moved, plan_stroke(moved, CONFIG.arm, impact_model_of(CONFIG.arm)), chassis.chassis_xy, 0.0, chassis.q))
    after = arm.trajectory.state_at(t_replan)
    assert np.allclose(before.q, after.q) and np.allclose(before.qd, after.qd) and np.allclose(before.qdd, after.qdd)
    assert arm.committed(t_replan, 1)


def test_a_swing_into_a_point_the_arm_cannot_reach_commits_to_nothing():
    """A hit time chosen on a drive's first fit put the shuttle 1.5 m from the racket; the swing
    must not hold on to it (the hit is chosen again on the settled fit)."""
    kin = ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf))
    arm = ModelArm(kin, CONFIG.arm)
    hit, stroke, chassis = _goal(kin, arm)
    arm.rebase(0, np.array(CONFIG.arm.ready_pose))
    far = HitTarget(1, hit.t_h_ns, hit.p + np.array([1.5, 0.0, 0.0]), hit.v, 4.6, True)
    goal = arm.aim(far, stroke, chassis.chassis_xy, 0.0, chassis.q)
    assert goal.position_error_m > 0.5
    arm.plan_swing(int(0.2 * NS_PER_S), goal)
    inside = int(0.93 * NS_PER_S)
    assert arm.swing_start_ns is not None and inside >= arm.swing_start_ns
    assert not arm.committed(inside, 1)
    # The reachable goal at the same time binds.
    arm.plan_swing(inside, arm.aim(hit, stroke, chassis.chassis_xy, 0.0, chassis.q))
    assert arm.committed(inside, 1)


def test_a_swing_planned_too_late_for_a_full_one_commits_only_where_its_acceleration_begins():
    """A drive first seen 0.2 s before its hit is swung into at once, on its first fits (tens of
    milliseconds off in time): its hit time is chosen again until the acceleration into the hit
    would begin, as a full swing's is (and 0.08 s before t_h at the latest), and kept from there."""
    kin = ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf))
    arm = ModelArm(kin, CONFIG.arm)
    hit, stroke, chassis = _goal(kin, arm)
    arm.rebase(0, np.array(CONFIG.arm.ready_pose))
    goal = arm.aim(hit, stroke, chassis.chassis_xy, 0.0, chassis.q)
    planned = hit.t_h_ns - int(0.2 * NS_PER_S)
    arm.plan_swing(planned, goal)
    assert arm.trajectory.segments[0].t0_ns == planned  # no preparation: straight into the hit
    commit = arm.swing_start_ns
    assert planned < commit <= hit.t_h_ns - int(0.08 * NS_PER_S)
    assert not arm.committed(planned, 1) and not arm.committed(commit - 1, 1)
    assert arm.committed(commit, 1)
    # A re-plan after the commitment does not move it later.
    arm.plan_swing(commit + 1_000_000, arm.aim(hit, stroke, chassis.chassis_xy, 0.0, chassis.q))
    assert arm.swing_start_ns == commit and arm.committed(commit + 1_000_000, 1)


def test_a_late_swing_after_an_earlier_flights_swing_is_not_committed_at_once():
    """The commitment of one flight's swing binds nothing in the next: a drive swung into 0.2 s
    out after a full swing at another flight commits where its own acceleration begins."""
    kin = ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf))
    arm = ModelArm(kin, CONFIG.arm)
    hit, stroke, chassis = _goal(kin, arm)
    arm.rebase(0, np.array(CONFIG.arm.ready_pose))
    arm.plan_swing(int(0.2 * NS_PER_S), arm.aim(hit, stroke, chassis.chassis_xy, 0.0, chassis.q))
    assert arm.committed(hit.t_h_ns, 1)
    later = 3 * NS_PER_S
    drive = HitTarget(2, hit.t_h_ns + later, hit.p, hit.v, 4.6, False)
    goal = arm.aim(drive, stroke, chassis.chassis_xy, 0.0, chassis.q)
    planned = drive.t_h_ns - int(0.2 * NS_PER_S)
    arm.plan_swing(planned, goal)
    assert not arm.committed(planned, 2)
    assert planned < arm.swing_start_ns <= drive.t_h_ns - int(0.08 * NS_PER_S)


def test_the_stroke_is_swung_relative_to_a_chassis_still_moving_at_t_h():
    """A chassis that cannot stop in time (a net shot: 3-4 m/s at t_h) carries the racket with it:
    the arm swings the stroke's racket velocity less the chassis's, seen in the robot frame."""
    kin = ArmKinematics(CONFIG.resolve_path(CONFIG.arm.urdf))
    arm = ModelArm(kin, CONFIG.arm)
    hit, stroke, chassis = _goal(kin, arm)
    alpha = 0.3
    still = arm.aim(hit, stroke, chassis.chassis_xy, alpha, chassis.q)
    arm.goal = None
    moving = arm.aim(hit, stroke, chassis.chassis_xy, alpha, chassis.q, v_base=np.array((3.0, -1.5)))
    c, s = np.cos(alpha), np.sin(alpha)
    chassis_in_robot = np.array((c * 3.0 + s * -1.5, -s * 3.0 + c * -1.5, 0.0))
    assert np.allclose(still.v - moving.v, chassis_in_robot)
    assert np.allclose(still.p, moving.p) and np.allclose(still.normal, moving.normal)
