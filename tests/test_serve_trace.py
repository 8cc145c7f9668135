"""The serve trace (`python -m hamletd.wiring.serve_trace`): one row per control tick of a flight,
the truth beside what the daemon planned, and the outcome printed."""

import csv
import math

from hamletd.wiring.serve_trace import COLUMNS, main


def test_a_traced_serve_shows_the_racket_meeting_the_shuttle_it_hit(tmp_path, capsys):
    out = tmp_path / "trace.csv"
    code = main(["back_centre-clear-centre", "--scenarios", "sim_backend/scenarios/serving_machine.json",
                 "--preset", "ideal", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0 and "back_centre-clear-centre trial 0: hit True" in printed
    with open(out, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == COLUMNS and len(rows) > 100  # a clear is in the air for more than 0.5 s
    times = [float(r["t_s"]) for r in rows]
    assert all(b > a for a, b in zip(times, times[1:]))
    # The racket came within the head's reach of the shuttle, at the time the plan held for the hit.
    closest = min(rows, key=lambda r: float(r["racket_distance_m"]))
    assert float(closest["racket_distance_m"]) < 0.2
    assert abs(float(closest["t_s"]) - float(closest["goal_t_h_s"])) < 0.05
    planned = [r for r in rows if not math.isnan(float(r["p_base_x"]))]
    assert planned and all(r["frozen"] in ("0", "1") for r in planned)


def test_an_unknown_scenario_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["no-such-serve", "--out", str(tmp_path / "t.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no scenario named 'no-such-serve'" in err[0]


def test_a_learned_trace_names_who_drove_the_arm(tmp_path, capsys):
    out = tmp_path / "trace.csv"
    assert main(["back_centre-clear-centre", "--scenarios", "sim_backend/scenarios/serving_machine.json",
                 "--preset", "ideal", "--strategy", "learned", "--out", str(out)]) == 0
    with open(out, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    sources = {r["arm_source"] for r in rows}
    assert "learned" in sources and sources <= {"learned", "model", "fallback"}
    assert all(math.isfinite(float(r["qd_0"])) for r in rows if r["arm_source"])
