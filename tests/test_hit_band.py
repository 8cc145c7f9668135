"""Hit selection beyond one height (issue #13): the reach band where the flight does not come down
through H_b within reach, the paper's H_b rule where it does."""

import dataclasses

import numpy as np
import pytest

from control_fakes import prediction_at
from hamletd.config import load_config
from hamletd.control.chassis_controller import ChassisController
from hamletd.control.chassis_planner import ChassisPlanner
from hamletd.control.hit_selection import ChassisLimits, HitBand, HitSelector, select_hit
from hamletd.control.kinematics import ArmKinematics
from hamletd.core.clock import NS_PER_S
from hamletd.core.devices import ChassisState
from hamletd.core.reach import reach_band
from hamletd.perception.drag_law import sample_states

H_B = 1.75
L = 4.6
# From the shipped scenario files: a drive flat at chest height, and a clear.
DRIVE = np.array([2.81, 0.13, 1.47, -28.4, 0.81, 2.24])
CLEAR = np.array([4.62, -0.25, 2.71, -28.6, 0.9, 21.4])
HOME = ChassisState(t_ns=0, x=-3.6, y=0.0, alpha=0.0, vx=0.0, vy=0.0, omega=0.0)


@pytest.fixture(scope="module")
def setup():
    config = load_config(None)
    urdf = config.resolve_path(config.arm.urdf)
    kinematics = ArmKinematics(urdf)
    band = HitBand(kinematics, np.asarray(config.arm.hit_posture), np.asarray(config.arm.low_hit_posture), H_B, reach_band(str(urdf)).z_max)
    profile = config.chassis.active
    selector = HitSelector(band, ChassisLimits(profile.planner_max_speed_mps, profile.planner_max_accel_mps2), config.planner.T_b, config.arm.swing_time_s)
    return config, kinematics, band, selector


def test_a_drive_that_never_comes_down_through_H_b_gets_a_point_at_its_own_height_in_the_band(setup):
    _, _, band, selector = setup
    prediction = prediction_at(0, 1, DRIVE, L, H_B)
    assert prediction.hit is None  # the predictor has no H_b crossing to offer: pi_PM used to do nothing
    target = selector.select(prediction, 0, None, HOME, None)
    assert target is not None and target.in_band and not target.at_fixed_height
    assert band.z_low <= target.p[2] <= band.z_high and target.p[0] < 0.0
    # The point lies on the flight itself, at the flight's own height then (well below H_b).
    on_flight = sample_states(DRIVE, L, target.t_h_ns / NS_PER_S / 100, 100)[-1]
    np.testing.assert_allclose(target.p, on_flight[:3], atol=0.02)
    assert target.p[2] < H_B - 0.1
    assert target.side in band.sides


def test_a_clear_keeps_the_paper_rule(setup):
    _, _, _, selector = setup
    prediction = prediction_at(0, 1, CLEAR, L, H_B)
    target = selector.select(prediction, 0, None, HOME, None)
    paper = select_hit(prediction, 0, 0.3, None)
    assert target is not None and target.at_fixed_height and not target.in_band
    assert target == paper and abs(target.p[2] - H_B) < 1e-9


def test_an_H_b_crossing_the_chassis_cannot_reach_in_time_goes_to_the_band(setup):
    _, _, _, selector = setup
    prediction = prediction_at(0, 1, CLEAR, L, H_B)
    # The same clear with the chassis far away on the other side of the court and little time left.
    t_ns = prediction.hit.t_ns - int(0.4 * NS_PER_S)
    far = ChassisState(t_ns=t_ns, x=-1.0, y=3.4, alpha=0.0, vx=0.0, vy=0.0, omega=0.0)
    later = prediction_at(t_ns, 1, sample_states(CLEAR, L, t_ns / NS_PER_S / 200, 200)[-1], L, H_B)
    target = selector.select(later, t_ns, None, far, None)
    assert target is None or target.in_band


def test_the_chassis_ik_meets_every_height_of_the_band_on_every_side(setup):
    _, kinematics, band, _ = setup
    normal = np.array([1.0, 0.0, 0.3])
    for z in np.linspace(band.z_low, band.z_high, 8):
        for side in band.sides:
            ik = kinematics.chassis_ik(np.array([-3.0, 0.5, z]), normal, 0.0, band.preferred_posture(z, side))
            assert ik.height_error_m < 0.01 and ik.normal_error_rad < 0.05, (z, side)


def test_the_preferred_posture_is_the_paper_one_from_H_b_up(setup):
    config, _, band, _ = setup
    np.testing.assert_array_equal(band.preferred_posture(H_B, 0.0), np.asarray(config.arm.hit_posture))
    assert band.preferred_posture(H_B, band.sides[1])[0] == pytest.approx(config.arm.hit_posture[0] + band.sides[1])


def test_the_chassis_target_follows_a_band_hit(setup):
    config, kinematics, band, selector = setup
    prediction = prediction_at(0, 1, DRIVE, L, H_B)
    target = selector.select(prediction, 0, None, HOME, None)
    controller = ChassisController(config.planner, config.chassis.active, 1.0 / config.loops.chassis_hz)
    planner = ChassisPlanner(config.planner, kinematics, np.asarray(config.arm.hit_posture), controller, band)
    state = planner.plan(0, 0, HOME, None, target, np.array([1.0, 0.0, 0.3]))
    # The racket in the planned posture with the chassis at p_tar is at the band point.
    face = np.array([state.p_tar[0] + state.face_offset[0], state.p_tar[1] + state.face_offset[1], state.face_offset[2]])
    np.testing.assert_allclose(face, target.p, atol=0.02)


def test_a_flight_planned_on_the_band_returns_to_the_paper_rule_once_its_H_b_crossing_is_in_reach(setup):
    """An early F^_o that puts a deep clear's H_b crossing out of reach plans it on the band; the
    band's best point then moves from plan to plan (heights, sides), so once the settled fit comes
    down through H_b within reach the paper's rule takes the flight over, and keeps it."""
    _, _, _, selector = setup
    prediction = prediction_at(0, 1, CLEAR, L, H_B)
    t_ns = int(0.3 * NS_PER_S)
    later = prediction_at(t_ns, 1, sample_states(CLEAR, L, 0.3 / 60, 60)[-1], L, H_B)
    paper = select_hit(later, t_ns, 0.3, None)
    assert paper is not None and paper.at_fixed_height
    # What the first plan chose: a band point of this flight (from an early, wrong fit).
    on_band = selector.select(prediction_at(0, 1, DRIVE, L, H_B), 0, None, HOME, None)
    assert on_band is not None and on_band.in_band
    # planned for the same flight (id 1) and not frozen yet (its time well ahead)
    planned = dataclasses.replace(on_band, t_h_ns=paper.t_h_ns)
    target = selector.select(later, t_ns, None, HOME, planned)
    assert target == paper
    # Kept from then on: the next plan holds the paper's target as planned.
    assert selector.select(later, t_ns, None, HOME, target) == paper
    # An H_b crossing the chassis cannot reach stays on the band.
    far = ChassisState(t_ns=t_ns, x=-1.0, y=3.4, alpha=0.0, vx=0.0, vy=0.0, omega=0.0)
    late_ns = paper.t_h_ns - int(0.4 * NS_PER_S)
    late = prediction_at(late_ns, 1, sample_states(CLEAR, L, late_ns / NS_PER_S / 200, 200)[-1], L, H_B)
    kept = selector.select(late, late_ns, None, far, planned)
    assert kept is None or kept.in_band


def test_a_band_point_planned_is_kept_while_no_other_scores_clearly_better(setup):
    """Re-planning a drive must not move its point along the flight for a little more margin."""
    _, _, band, selector = setup
    prediction = prediction_at(0, 1, DRIVE, L, H_B)
    fresh = selector.select(prediction, 0, None, HOME, None)
    assert fresh is not None and fresh.in_band
    # A plan that had chosen a point 60 ms later on the same flight and side.
    dt = fresh.t_h_ns / NS_PER_S + 0.06
    later_point = sample_states(DRIVE, L, dt / 100, 100)[-1]
    assert band.z_low <= later_point[2] <= band.z_high
    planned = dataclasses.replace(fresh, t_h_ns=fresh.t_h_ns + int(0.06 * NS_PER_S), p=later_point[:3].copy(), v=later_point[3:].copy())
    kept = selector.select(prediction, 0, None, HOME, planned)
    assert kept is not None and kept.in_band and kept.side == planned.side
    assert abs(kept.t_h_ns - planned.t_h_ns) <= 0.03 * NS_PER_S


def test_a_freeze_decided_on_an_H_b_crossing_is_decided_again_when_the_flight_goes_to_the_band(setup):
    """A drive's first fit crossed H_b 0.17 s ahead (planned once, frozen at once); the settled
    fit has no crossing and a band point further ahead: p_tar follows the new target."""
    config, kinematics, band, selector = setup
    controller = ChassisController(config.planner, config.chassis.active, 1.0 / config.loops.chassis_hz)
    planner = ChassisPlanner(config.planner, kinematics, np.asarray(config.arm.hit_posture), controller, band)
    normal = np.array([1.0, 0.0, 0.3])
    early = select_hit(prediction_at(0, 1, CLEAR, L, H_B), 0, 0.3, None)
    soon = dataclasses.replace(early, t_h_ns=int(0.17 * NS_PER_S), p=np.array([-1.4, -0.25, H_B]))
    first = planner.plan(0, 0, HOME, None, soon, normal)
    assert first.frozen
    band_hit = selector.select(prediction_at(0, 1, DRIVE, L, H_B), 0, None, HOME, None)
    assert band_hit.in_band and band_hit.t_h_ns > int(0.3 * NS_PER_S)
    second = planner.plan(0, 0, HOME, None, band_hit, normal)
    assert not second.frozen
    face = np.array([second.p_tar[0] + second.face_offset[0], second.p_tar[1] + second.face_offset[1], second.face_offset[2]])
    np.testing.assert_allclose(face, band_hit.p, atol=0.02)
    # A band target already frozen for stays frozen.
    t_late = band_hit.t_h_ns - int(0.2 * NS_PER_S)
    assert planner.plan(t_late, 0, HOME, None, band_hit, normal).frozen
