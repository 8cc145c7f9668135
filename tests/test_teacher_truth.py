"""The privileged teacher plans on the true future flight (issue #12 item 10), not on the drag law."""

import json

import numpy as np

from hamletd.cli.main import main
from hamletd.config import HamletConfig
from hamletd.control.hit_selection import hit_at
from hamletd.control.teacher import PrivilegedTeacher, descending_crossing
from hamletd.perception.drag_law import sample_states
from sim_backend.scenarios import ServeRequest
from sim_backend.world import SimWorld

CLEAR = ServeRequest("clear", 0, (5.6, 0.0, 2.4), (-35.43, 0.0, 31.9), None, False)


def _first_sight(preset: str):
    config = HamletConfig().with_overrides(sim={"preset": preset, "seed": 5})
    world = SimWorld(config)
    world.physics.park_robot_off_court()
    world.referee.queue_serves([CLEAR], lead_in_s=0.0)
    world.advance_to(150_000_000)
    return world, PrivilegedTeacher(world.truth, config.planner.H_b), config.planner.H_b


def _truth_at(world: SimWorld, t_ns: int) -> np.ndarray:
    world.advance_to(t_ns)
    return world.truth.shuttle_truth().state


def test_under_hall_the_teachers_hit_is_the_true_flight_where_the_drag_law_misses():
    world, teacher, h_b = _first_sight("hall")
    with world:
        truth = world.truth.shuttle_truth()
        prediction = teacher.true_prediction(150_000_000)
        hit = prediction.hit
        # what the old teacher did: the drag law from the true state now
        samples = sample_states(truth.state, truth.aero_length_m, 0.001, 4000)
        dt, law = descending_crossing(np.arange(4001) * 0.001, samples, h_b)
        # the committed swing re-reads the point at a fixed hit time from the prediction's anchor
        again = hit_at(prediction, 150_000_000, hit.t_ns)
        np.testing.assert_allclose(again.p, hit.p, atol=0.01)
        t_step = hit.t_ns - hit.t_ns % 1_000_000  # the physics step before the crossing
        true = _truth_at(world, t_step)
        assert np.linalg.norm(true[:3] + true[3:] * (hit.t_ns - t_step) / 1e9 - hit.p) < 2e-3
        assert abs(true[2] - h_b) < 0.02
        assert np.linalg.norm(law[:3] - hit.p) > 0.05  # the gap the teacher no longer has


def test_under_ideal_the_teachers_hit_agrees_with_the_drag_law():
    world, teacher, h_b = _first_sight("ideal")
    with world:
        truth = world.truth.shuttle_truth()
        hit = teacher.true_prediction(150_000_000).hit
        samples = sample_states(truth.state, truth.aero_length_m, 0.001, 4000)
        dt, law = descending_crossing(np.arange(4001) * 0.001, samples, h_b)
        np.testing.assert_allclose(law[:3], hit.p, atol=1e-6)
        assert abs(150_000_000 + round(dt * 1e9) - hit.t_ns) <= 1


def test_the_anchor_moves_toward_the_hit_and_never_past_now():
    world, teacher, _ = _first_sight("hall")
    with world:
        first = teacher.true_prediction(150_000_000)
        # the state the drag law starts from: the true one 0.35 s (to the physics step) before the hit
        assert first.hit.t_ns - 351_000_000 < first.t0_ns <= first.hit.t_ns - 350_000_000
        late_ns = first.hit.t_ns - 200_000_000
        world.advance_to(late_ns)
        late = teacher.true_prediction(late_ns)
        assert late.hit == first.hit  # one true future per flight
        assert late.t0_ns <= late_ns and late_ns - late.t0_ns < 1_000_000
        assert teacher.true_prediction(late_ns) is late


def test_bench_serve_runs_the_teacher(tmp_path):
    scenarios = tmp_path / "serves.json"
    scenarios.write_text(json.dumps([{"name": "lift", "position": [5.6, 1.8, 2.4], "velocity": [-26.15, 0.0, 18.31], "jitter": False}]))
    out = tmp_path / "serve.json"
    assert main(["bench", "serve", "--strategy", "teacher", "--trials", "1", "--scenarios", str(scenarios),
                 "--preset", "ideal", "--seed", "3", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["strategy"] == "teacher" and doc["hit_rate"] == 1.0


def test_the_upper_bound_teacher_plans_the_chassis_on_the_plant_the_robot_has():
    from hamletd.wiring.serve_bench import upper_bound_teacher

    for preset, profile in (("hall", "hamlet"), ("hall", "tri"), ("ideal", "hamlet")):
        config = HamletConfig().with_overrides(sim={"preset": preset}, chassis={"profile": profile})
        privileged, factory = upper_bound_teacher(config)
        chassis = config.chassis.active
        plant = chassis.plant_max_accel_mps2 * config.sim.chassis_plant_accel_factor
        assert privileged.chassis.active.planner_max_accel_mps2 == min(plant, chassis.planner_max_accel_mps2)
        # the robot's own planner keeps the profile's assumption
        assert config.chassis.active.planner_max_accel_mps2 == chassis.planner_max_accel_mps2
        assert privileged.sim == config.sim and privileged.arm == config.arm
    hall = HamletConfig().with_overrides(sim={"preset": "hall"})
    assert upper_bound_teacher(hall)[0].chassis.active.planner_max_accel_mps2 < hall.chassis.active.planner_max_accel_mps2
