"""`hamletd predict` per SPEC: the JSON record, t in the file's own origin, one-line CSV errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hamletd.cli.main import main
from sim_backend.incoming_flights import random_incoming_flight


def write_obs(path, flights, rng, t_origin: float = 1000.0, noise: float = 0.01, interleave: bool = False) -> None:
    rows = []
    for name, flight in flights:
        t = 0.003
        while t < flight.duration:
            if rng.uniform() > 0.05:  # dropouts
                p = flight.state_at(t)[:3] + rng.normal(0, noise, 3)
                if rng.uniform() < 0.01:
                    p = p + rng.normal(0, 1.0, 3)  # gross outlier
                rows.append((t_origin + t, f"{name},{t_origin + t:.6f},{p[0]:.5f},{p[1]:.5f},{p[2]:.5f}"))
            t += 0.005
    if interleave:
        rows.sort()
    path.write_text("id,t,x,y,z\n" + "\n".join(r for _, r in rows) + "\n")


def test_predictions_per_id_in_the_files_time_origin(tmp_path, capsys) -> None:
    rng = np.random.default_rng(11)
    flights = [("clear_1", random_incoming_flight("clear", rng, True)), ("drop 2", random_incoming_flight("drop", rng, False))]
    write_obs(tmp_path / "obs.csv", flights, rng, interleave=True)
    assert main(["predict", "--in", str(tmp_path / "obs.csv"), "--json", str(tmp_path / "out.json")]) == 0
    assert "clear_1" in capsys.readouterr().out
    doc = json.loads((tmp_path / "out.json").read_text())
    assert list(doc) == ["predictions"]
    by_id = {p["id"]: p for p in doc["predictions"]}
    assert list(by_id) == ["clear_1", "drop 2"]
    for name, flight in flights:
        pred = by_id[name]
        assert set(pred) == {"id", "aero_length_m", "landing", "hit"}
        assert pred["aero_length_m"] == pytest.approx(flight.aero_length, abs=0.15)
        land_t, land = flight.crossing(0.0)
        assert set(pred["landing"]) == {"t", "x", "y"}
        assert pred["landing"]["t"] == pytest.approx(1000.0 + land_t, abs=0.01)
        assert np.hypot(pred["landing"]["x"] - land[0], pred["landing"]["y"] - land[1]) < 0.05
        hit = flight.crossing(1.75)
        if hit is not None and hit[1][0] < 0:
            assert set(pred["hit"]) == {"t", "x", "y", "z", "vx", "vy", "vz"}
            assert pred["hit"]["z"] == pytest.approx(1.75, abs=1e-6)
            assert pred["hit"]["t"] == pytest.approx(1000.0 + hit[0], abs=0.01)
            assert np.linalg.norm([pred["hit"][c] - hit[1][i] for i, c in enumerate("xyz")]) < 0.05
        else:
            assert pred["hit"] is None


def test_hit_height_flag_and_a_lower_rate(tmp_path) -> None:
    rng = np.random.default_rng(12)
    flight = random_incoming_flight("lift", rng, False)
    rows = ["id,t,x,y,z"]
    for t in np.arange(0.004, flight.duration, 0.02):  # 50 Hz
        p = flight.state_at(t)[:3] + rng.normal(0, 0.01, 3)
        rows.append(f"a,{t:.4f},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f}")
    (tmp_path / "obs.csv").write_text("\n".join(rows) + "\n")
    assert main(["predict", "--in", str(tmp_path / "obs.csv"), "--hit-height", "1.2", "--json", str(tmp_path / "o.json")]) == 0
    pred = json.loads((tmp_path / "o.json").read_text())["predictions"][0]
    t_hit, hit = flight.crossing(1.2)
    assert pred["hit"]["z"] == pytest.approx(1.2, abs=1e-6)
    assert abs(pred["hit"]["t"] - t_hit) < 0.01


@pytest.mark.parametrize(
    "content, message",
    [
        ("id,t,x,y\na,0,1,2\n", "line 1: missing column z"),
        ("id,time,x,y,z\na,0,1,2,3\n", "line 1: missing column t"),
        ("id,t,x,y,z\n" + "".join(f"a,{i * 0.005},1,2,3\n" for i in range(7)) + "a,0.04,1,two,3\n", "line 9: y: not a number: 'two'"),
        ("id,t,x,y,z\na,0.0,1,2,nan\n", "line 2: z: not a finite number: 'nan'"),
        ("id,t,x,y,z\na,0.0,1,inf,2\n", "line 2: y: not a finite number"),
        ("id,t,x,y,z\n" + "".join(f"a,{0.05 - i * 0.005:.3f},1,2,3\n" for i in range(8)), "line 3: t: time goes backwards for id 'a'"),
        ("id,t,x,y,z\n", "no observations after the header"),
        ("", "empty file"),
        ("id,t,x,y,z\na,0.0,1\n", "line 2: expected 5 fields, got 3"),
    ],
)
def test_csv_errors_are_one_line_exit_2(tmp_path, capsys, content: str, message: str) -> None:
    path = tmp_path / "obs.csv"
    path.write_text(content)
    assert main(["predict", "--in", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert str(path) in err[0] and message in err[0]


def test_missing_file_is_exit_2(tmp_path, capsys) -> None:
    assert main(["predict", "--in", str(tmp_path / "nope.csv")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_a_long_gap_inside_one_id_is_bridged(tmp_path) -> None:
    rng = np.random.default_rng(13)
    flight = random_incoming_flight("clear", rng, False)
    rows = ["id,t,x,y,z"]
    for t in np.arange(0.003, flight.duration, 0.005):
        if 0.35 < t < 0.75:
            continue  # 400 ms without the shuttle
        p = flight.state_at(t)[:3] + rng.normal(0, 0.01, 3)
        rows.append(f"g,{t:.4f},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f}")
    (tmp_path / "obs.csv").write_text("\n".join(rows) + "\n")
    assert main(["predict", "--in", str(tmp_path / "obs.csv"), "--json", str(tmp_path / "o.json")]) == 0
    pred = json.loads((tmp_path / "o.json").read_text())["predictions"][0]
    assert pred["aero_length_m"] == pytest.approx(flight.aero_length, abs=0.05)
    land = flight.crossing(0.0)[1]
    assert np.hypot(pred["landing"]["x"] - land[0], pred["landing"]["y"] - land[1]) < 0.03


def test_an_id_too_short_to_fit_is_predicted_null_on_its_own(tmp_path, capsys) -> None:
    # SPEC: each id is predicted on its own; one the fit cannot use does not sink the others.
    path, out = tmp_path / "obs.csv", tmp_path / "pred.json"
    path.write_text("id,t,x,y,z\n" + "".join(f"a,{i * 0.005},{5 - 0.1 * i},0,{2 + 0.05 * i}\n" for i in range(8)) + "b,0,1,2,3\nb,0.005,1,2,3\n")
    assert main(["predict", "--in", str(path), "--json", str(out)]) == 0
    predictions = {p["id"]: p for p in json.loads(out.read_text())["predictions"]}
    assert set(predictions) == {"a", "b"}
    assert predictions["b"]["landing"] is None and predictions["b"]["hit"] is None
    assert predictions["b"]["aero_length_m"] > 0.0
    assert "id 'b'" in capsys.readouterr().err
