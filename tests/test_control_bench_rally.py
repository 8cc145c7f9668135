"""`hamletd bench rally` per SPEC: --rounds counts rallies, a rally ends only on an error (no cap),
its length is the robot's successful returns, the JSON fields and the rate's denominator."""

import json

import pytest

from hamletd.cli.main import main
from hamletd.core.court import in_designated_area
from hamletd.wiring import rally_bench
from hamletd.wiring.rally_bench import Rally, RallyShot, reachable_by_shot, summary


def _rally(*shots: tuple[str, bool, bool] | tuple[str, bool, bool, bool]) -> Rally:
    """Shots as (kind, counted, returned[, reachable]); reachable defaults to True."""
    return Rally(tuple(RallyShot(*shot) if len(shot) == 4 else RallyShot(*shot, True) for shot in shots))


def test_the_summary_counts_only_shots_landing_in_and_rallies_by_their_returns():
    results = [
        [_rally(("lift", True, True), ("smash", True, True), ("drop", True, False)),  # length 2
         _rally(("net", False, False))],  # the opponent's serve out: no failure of the robot
        [_rally(("lift", True, True), ("clear", False, True), ("clear", True, True), ("drive", True, False))],  # 3
    ]
    doc = summary(results)
    assert set(doc) == {"return_success_rate", "max_rally", "mean_rally", "by_shot", "sets"}
    assert doc["return_success_rate"] == pytest.approx(4 / 6)  # the clear out is not counted
    assert doc["max_rally"] == 3 and doc["mean_rally"] == pytest.approx(5 / 3)
    assert doc["by_shot"]["lift"] == {"attempts": 2, "successes": 2, "success_rate": 1.0}
    assert doc["by_shot"]["clear"] == {"attempts": 1, "successes": 1, "success_rate": 1.0}
    assert doc["by_shot"]["drop"]["success_rate"] == 0.0 and "net" not in doc["by_shot"]
    assert doc["sets"] == [{"return_success_rate": pytest.approx(2 / 3), "max_rally": 2},
                           {"return_success_rate": pytest.approx(2 / 3), "max_rally": 3}]


def test_the_reachable_counts_are_of_the_counted_shots_and_their_returns():
    results = [
        [_rally(("lift", True, True), ("drop", True, False, False), ("drop", True, False)),
         _rally(("smash", False, False, False))],  # out: not counted, reachable or not
        [_rally(("drop", True, True), ("smash", True, False, False))],
    ]
    reach = reachable_by_shot(results)
    assert reach["drop"] == {"attempts": 3, "reachable": 2, "successes_reachable": 1}
    assert reach["smash"] == {"attempts": 1, "reachable": 0, "successes_reachable": 0}
    assert reach["lift"] == {"attempts": 1, "reachable": 1, "successes_reachable": 1}
    assert reach["all"] == {"attempts": 5, "reachable": 3, "successes_reachable": 2}
    assert "net" not in reach
    assert set(summary(results)) == {"return_success_rate", "max_rally", "mean_rally", "by_shot", "sets"}  # SPEC's JSON


def test_bench_rally_plays_rallies_to_an_error_and_writes_the_spec_json(tmp_path, monkeypatch):
    seen = {}
    real_run = rally_bench.run_rallies

    def spy(config, bench):
        run = real_run(config, bench)
        seen["bench"], seen["run"] = bench, run
        return run

    monkeypatch.setattr(rally_bench, "run_rallies", spy)
    out = tmp_path / "rally.json"
    assert main(["bench", "rally", "--sets", "1", "--rounds", "3", "--seed", "1", "--strategy", "model",
                 "--preset", "ideal", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"return_success_rate", "max_rally", "mean_rally", "by_shot", "sets"}
    (one,) = doc["sets"]
    assert set(one) == {"return_success_rate", "max_rally"} and doc["max_rally"] == one["max_rally"]
    assert 0.0 <= doc["return_success_rate"] <= 1.0
    for shot in doc["by_shot"].values():
        assert set(shot) == {"attempts", "successes", "success_rate"} and shot["attempts"] > 0
    assert out.with_suffix(".png").stat().st_size > 0

    bench, referee = seen["bench"], seen["run"].world.referee
    (rallies,) = bench.results
    assert len(rallies) == 3  # --rounds counts rallies
    outcomes = referee.outcomes
    # Rally lengths add up to the robot's successful returns; the mean is theirs.
    assert sum(r.length for r in rallies) == sum(o.success for o in outcomes)
    assert doc["mean_rally"] == pytest.approx(sum(r.length for r in rallies) / 3)
    shots = referee.opponent_shots
    assert [(s.rally, s.shot) for s in shots] == [(o.rally, o.shot) for o in outcomes]
    # Every shot, the opponent's strokes too, is judged reachable from where the robot was; a
    # return is always of a reachable shot (SPEC: a hit is always reachable).
    assert all(o.reachable is not None for o in outcomes)
    assert all(o.reachable for o in outcomes if o.hit)
    assert [s.reachable for r in rallies for s in r.shots] == [bool(o.reachable) for o in outcomes]
    counted = [o for o, s in zip(outcomes, shots) if s.lands_in]
    assert doc["return_success_rate"] == pytest.approx(sum(o.success for o in counted) / len(counted))
    for k in range(3):
        rally = [(o, s) for o, s in zip(outcomes, shots) if o.rally == k]
        # Every shot but the last was returned and played back by the opponent; the last ended on an
        # error: the robot's miss or bad return, the opponent's shot out or in the net, or a return
        # it could not reach (down in its court).
        assert all(o.success for o, _ in rally[:-1])
        last, _ = rally[-1]
        assert not last.success or in_designated_area(*last.landing)
