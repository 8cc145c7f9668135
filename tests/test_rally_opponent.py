"""The rally opponent (sim_backend/opponent.py): its mix, its aim, its error, its reaction time and
footwork; and no teleport in play: between serves of `hamletd --sim` the robot walks home itself."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hamletd.core.court import HALF_LENGTH, HALF_WIDTH_SINGLES
from sim_backend.opponent import (
    DEFAULT_MIX,
    SHAPES,
    SHOT_TYPES,
    Opponent,
    OpponentMix,
    PlayerSkill,
    ReturnSample,
    open_court_aim,
)
from sim_backend.shuttle import simulate_flight

ROOT = Path(__file__).resolve().parents[1]
L = 4.4  # m, the default config's aerodynamic length


# -- the mix -------------------------------------------------------------------------------------
def test_the_mix_parses_normalises_and_leaves_out_what_is_not_named() -> None:
    mix = OpponentMix.parse("clear=1, smash=3")
    assert mix.weights["clear"] == pytest.approx(0.25) and mix.weights["smash"] == pytest.approx(0.75)
    assert all(mix.weights[k] == 0.0 for k in SHOT_TYPES if k not in ("clear", "smash"))
    spec = OpponentMix.parse("clear=0.3,drop=0.2,lift=0.15,drive=0.15,net=0.1,smash=0.1")
    assert spec.weights == pytest.approx(OpponentMix(DEFAULT_MIX).weights)
    rng = np.random.default_rng(0)
    assert {mix.draw(rng) for _ in range(200)} == {"clear", "smash"}
    assert mix.draw(rng, among=("lift", "net")) is None


@pytest.mark.parametrize("text, says", [
    ("lob=1", "unknown shot type 'lob'"),
    ("clear=-1", "clear: weight must be a finite number >= 0"),
    ("clear=nan", "clear: weight must be a finite number >= 0"),
    ("clear=abc", "clear: weight must be a number"),
    ("clear=0,drop=0", "must not all be 0"),
    ("clear=1,clear=2", "clear: given twice"),
    ("clear", "expected NAME=WEIGHT"),
    ("", "expected NAME=WEIGHT"),
])
def test_a_bad_mix_is_refused(text: str, says: str) -> None:
    with pytest.raises(ValueError, match=says.replace("(", r"\(")):
        OpponentMix.parse(text)


def test_a_bad_mix_on_the_command_line_is_one_line_and_exit_2() -> None:
    proc = subprocess.run([sys.executable, "-m", "hamletd", "bench", "rally", "--opponent-mix", "clear=1,lob=2"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "--opponent-mix" in lines[0] and "'lob'" in lines[0]


# -- the aim and the error -----------------------------------------------------------------------
@pytest.mark.parametrize("kind", SHOT_TYPES)
def test_the_aim_is_the_open_corner_away_from_the_robot(kind: str) -> None:
    near, far = SHAPES[kind].depth
    for robot in ((-2.0, 1.5), (-5.5, -1.0), (-3.6, 0.0)):
        aim = open_court_aim(kind, robot, 0.5, 0.3)
        assert -HALF_LENGTH < aim[0] < 0.0 and abs(aim[1]) == pytest.approx(HALF_WIDTH_SINGLES - 0.5)
        assert near <= -aim[0] <= far
        # Farther from the robot than any other point of the band inside the margins.
        grid = [(-d, y) for d in np.linspace(max(near, 0.3), min(far, HALF_LENGTH - 0.3), 7)
                for y in np.linspace(-(HALF_WIDTH_SINGLES - 0.5), HALF_WIDTH_SINGLES - 0.5, 9)]
        best = max(math.dist(p, robot) for p in grid)
        assert math.dist(aim, robot) == pytest.approx(best, abs=1e-9)
    if robot[1] == 0.0 and kind == "clear":
        assert aim[0] < -5.0  # deep, away from a robot at home
    assert open_court_aim(kind, (-3.6, 2.0), 0.5, 0.3)[1] < 0.0  # the other side from the robot


def _landings(skill: PlayerSkill, kind: str, n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray, float]:
    """Where n strokes of ``kind`` from one strike point land (the nominal flight the opponent aims
    with, no turnover: the execution error alone), their aims, and the shot's length."""
    opponent = Opponent(seed, skill=skill)
    position, robot = (4.5, 0.5, SHAPES[kind].bands[0][1] - 0.1), (-3.6, 0.0)
    lands, aims = [], []
    for i in range(n):
        shot = opponent.shot(position, L, 0, i, kind, robot)
        _, states = simulate_flight(np.array([*position, *shot.velocity]), L, 6.0, 2e-3)
        lands.append(states[-1, :2])
        aims.append(shot.aim)
    aim = np.array(aims[0])
    return np.array(lands), np.array(aims), float(math.dist(aim, position[:2]))


def test_the_shots_land_around_the_aim_inside_the_court_with_the_configured_spread() -> None:
    skill = PlayerSkill()
    lands, aims, length = _landings(skill, "clear", 40)
    assert np.all(aims == aims[0])  # the aim itself is not random: the error is the stroke's
    mean = lands.mean(axis=0)
    assert -HALF_LENGTH < mean[0] < 0.0 and abs(mean[1]) < HALF_WIDTH_SINGLES
    assert np.linalg.norm(mean - aims[0]) < 0.25
    inside = np.mean([(-HALF_LENGTH <= x < 0.0) and abs(y) <= HALF_WIDTH_SINGLES for x, y in lands])
    assert inside >= 0.85  # two sigmas inside the lines: a few percent out
    # Across the shot (the aim is on the +-y sideline side) the spread is tan(sigma) x length.
    lateral = float(np.std(lands[:, 1]))
    assert lateral == pytest.approx(math.tan(math.radians(skill.direction_sigma_deg)) * length, rel=0.35)
    wider, _, _ = _landings(PlayerSkill(direction_sigma_deg=2 * skill.direction_sigma_deg, length_sigma=2 * skill.length_sigma), "clear", 40)
    assert float(np.std(wider[:, 1])) == pytest.approx(2 * lateral, rel=0.35)
    exact, exact_aims, _ = _landings(PlayerSkill(direction_sigma_deg=0.0, length_sigma=0.0), "clear", 5)
    assert np.linalg.norm(exact - exact_aims, axis=1).max() < 0.05  # no error configured: on the aim


def test_every_shot_type_can_be_played_into_the_court() -> None:
    exact = Opponent(2, skill=PlayerSkill(direction_sigma_deg=0.0, length_sigma=0.0))
    for kind, shape in SHAPES.items():
        position = (3.5, -0.5, float(np.mean(shape.bands[0])))
        aim = Opponent(2).shot(position, L, 0, 0, kind, (-3.6, 0.0)).aim  # margins from its error
        assert -HALF_LENGTH + 0.2 <= aim[0] < -0.2 and abs(aim[1]) <= HALF_WIDTH_SINGLES - 0.2, kind
        shot = exact.shot(position, L, 0, 0, kind, (-3.6, 0.0))
        _, states = simulate_flight(np.array([*position, *shot.velocity]), L, 6.0, 2e-3)
        assert math.dist(states[-1, :2], shot.aim) < 0.05, kind  # the nominal flight lands on the aim
        assert np.linalg.norm(shot.velocity) <= shape.max_speed + 1e-9, kind


# -- reaction time and footwork ------------------------------------------------------------------
def _hover(x: float, y: float, z: float, t0: float, t1: float) -> list[ReturnSample]:
    return [ReturnSample(t, x, y, z) for t in np.arange(t0, t1, 0.002)]


def test_no_stroke_before_the_reaction_time() -> None:
    skill = PlayerSkill(reaction_s=(0.2, 0.2))
    bx, by = skill.base
    # The return passes within arm's reach of the waiting player 0.1 s after the robot's stroke:
    # too soon for a human; the same point 0.3 s after it is taken.
    early = Opponent(0, OpponentMix({"clear": 1.0}), skill).plan_strike(_hover(bx, by, 2.4, 0.1, 0.15), 0.0, 0, 1)
    assert early is None
    late = Opponent(0, OpponentMix({"clear": 1.0}), skill).plan_strike(_hover(bx, by, 2.4, 0.1, 0.35), 0.0, 0, 1)
    assert late is not None and late.t >= 0.2 and late.kind == "clear"


def test_the_player_strikes_only_where_its_feet_get_it_in_time() -> None:
    skill = PlayerSkill(reaction_s=(0.2, 0.2), footwork_mps=3.0, reach_m=1.0)
    bx, by = skill.base
    far = (bx + 3.0, by + 2.0)  # 3.6 m from the base: 2.6 m to run, 0.87 s at 3 m/s, plus the reaction
    path = _hover(far[0], far[1], 2.4, 0.0, 2.0)
    strike = Opponent(0, OpponentMix({"smash": 1.0}), skill).plan_strike(path, 0.0, 0, 1)
    assert strike is not None
    run = math.dist(skill.base, far) - skill.reach_m
    assert strike.t == pytest.approx(0.2 + run / 3.0, abs=0.003)
    assert math.dist(strike.stance, far) == pytest.approx(skill.reach_m)
    slow = Opponent(0, OpponentMix({"smash": 1.0}), PlayerSkill(reaction_s=(0.2, 0.2), footwork_mps=1.0))
    assert slow.plan_strike(path[:500], 0.0, 0, 1) is None  # gone after 1 s: a 1 m/s player is too late


def test_a_shot_type_out_of_reach_gives_way_to_one_that_is_not() -> None:
    skill = PlayerSkill(reaction_s=(0.2, 0.2))
    bx, by = skill.base
    low = _hover(bx, by, 0.5, 0.0, 1.0)  # the return only comes by low: no smash from there
    opponent = Opponent(0, OpponentMix({"smash": 0.9, "lift": 0.1}), skill)
    kinds = {opponent.plan_strike(low, 0.0, 0, k).kind for k in range(20)}
    assert kinds == {"lift"}


def test_after_its_stroke_the_player_recovers_toward_its_base() -> None:
    opponent = Opponent(0)
    base = opponent.skill.base
    opponent.struck(10.0, (6.0, 2.0))
    assert opponent.position_at(10.0) == (6.0, 2.0)
    d = math.dist(base, (6.0, 2.0))
    half = opponent.position_at(10.0 + 0.5 * d / opponent.skill.footwork_mps)
    assert math.dist(half, base) == pytest.approx(0.5 * d)
    assert opponent.position_at(100.0) == pytest.approx(base)


# -- no teleport in play: hamletd --sim ----------------------------------------------------------
def test_between_serves_of_a_sim_session_the_robot_walks_home_itself(tmp_path) -> None:
    from hamletd.config import HamletConfig
    from hamletd.wiring.sim_harness import run_on_simulator
    from hamletd.wiring.sim_session import SimSession

    # Two serves to the robot's left (+y): it has to move off home for each and back between them.
    serves = [{"name": name, "position": [5.6, -1.8, 2.4], "velocity": [-36.47, 10.84, 31.93], "jitter": False}
              for name in ("left-1", "left-2")]
    path = tmp_path / "serves.json"
    path.write_text(json.dumps(serves))
    config = HamletConfig().with_overrides(drivers={"backend": "sim"}, sim={"preset": "ideal"})
    home = np.array(config.planner.home)
    track: list[tuple[float, float, float]] = []  # (t, x, y) at the supervisor's 20 Hz
    resets: list[float] = []

    def prepare(world) -> None:
        real_reset = world.physics.reset_robot

        def counting_reset(*args, **kwargs):
            resets.append(world.sim_seconds)
            real_reset(*args, **kwargs)

        world.physics.reset_robot = counting_reset
        SimSession(config, world, path)

    def on_tick(world) -> bool:
        track.append((world.sim_seconds, *world.physics.robot.chassis_xy))
        return world.referee.all_serves_done

    run = run_on_simulator(config, prepare, on_tick, 60.0)
    first, second = run.world.referee.outcomes
    assert first.hit and second.hit and not resets
    t, xy = np.array([p[0] for p in track]), np.array([p[1:] for p in track])
    away = np.linalg.norm(xy - home, axis=1)
    t_hit1, t_launch2 = first.hit_t_ns / 1e9, second.launch_t_ns / 1e9
    at_hit = away[np.searchsorted(t, t_hit1)]
    assert at_hit > 0.4  # it went to the shuttle
    before_second = away[np.searchsorted(t, t_launch2) - 1]
    assert before_second < 0.2 * at_hit  # and came back by itself before the next serve
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(t)
    assert steps.max() < 1.2 * config.chassis.active.plant_max_speed_mps  # driven there, never moved


def test_the_serve_is_a_lift_or_net_shot_as_weighed_and_never_a_type_left_out() -> None:
    both = Opponent(4, mix=OpponentMix.parse("lift=1,net=1,smash=1"))
    kinds = {both.serve(rally, (-3.6, 0.0), L)[1].kind for rally in range(20)}
    assert kinds == {"lift", "net"}
    for text, kind in (("smash=1", "smash"), ("clear=1", "clear")):
        _, shot = Opponent(4, mix=OpponentMix.parse(text)).serve(0, (-3.6, 0.0), L)
        assert shot.kind == kind
