"""Every command-line entry point that reads a file, fed mutated files (property-based).

Byte flips, truncation, other encodings, a UTF-8 BOM, huge and non-finite numbers, missing and
extra columns, random edits of TOML and JSON: whatever the file, the command exits 0 or 2, never
with a traceback, and a refusal is exactly one line on stderr naming the file (SPEC). The runs are
in-process and each property has a bounded number of examples, so the suite stays fast.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hamletd.cli.main import main

ROOT = Path(__file__).resolve().parent.parent
SIM_RIG = ROOT / "calibration" / "sim_rig.toml"
POLICY = ROOT / "policies" / "models" / "arm_policy.onnx"

DEFAULTS = ROOT / "tests" / "data" / "defaults.toml"
NUMBERS = ("1e100", "-1e100", "nan", "inf", "-inf", "1e309", "NaN", "Infinity", "9" * 400, "0", "-0.0", "1e-320")


@dataclass(frozen=True)
class Run:
    code: int
    out: str
    err: str


def run_cli(argv: list[str], config: Path | None = None) -> Run:
    """``hamletd argv [--config CONFIG]`` in this process; any exception but SystemExit fails the
    test as it is. CONFIG, by default the built-in defaults, keeps the tree's hamletd.toml out."""
    argv = argv + ["--config", str(config or DEFAULTS)]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's usage errors
            code = exc.code if isinstance(exc.code, int) else 1
    return Run(code, out.getvalue(), err.getvalue())


def assert_clean(run: Run, named: Path | None) -> None:
    assert run.code in (0, 2), f"exit {run.code}; stderr:\n{run.err}"
    assert "Traceback" not in run.err
    if run.code == 2:
        lines = run.err.strip().splitlines()
        assert len(lines) == 1, f"a refusal is one line, got:\n{run.err}"
        if named is not None:
            assert str(named) in lines[0], lines[0]


# ---------------------------------------------------------------------------- mutations
@st.composite
def byte_mutation(draw, data: bytes) -> bytes:
    kind = draw(st.sampled_from(("flip", "truncate", "insert", "delete")))
    if not data:
        return data
    i = draw(st.integers(0, len(data) - 1))
    if kind == "flip":
        return data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1 :]
    if kind == "truncate":
        return data[:i]
    if kind == "insert":
        return data[:i] + draw(st.binary(min_size=1, max_size=8)) + data[i:]
    return data[:i] + data[i + draw(st.integers(1, 16)) :]


@st.composite
def text_mutation(draw, text: str, structure: str) -> bytes:
    """A text file's mutations: its bytes, its encoding, a BOM, its numbers, its structure."""
    kind = draw(st.sampled_from(("bytes", "encoding", "bom", "number", "structure")))
    if kind == "bytes":
        return draw(byte_mutation(text.encode()))
    if kind == "encoding":
        # Non-ASCII text, so that the other encodings really differ from UTF-8.
        accented = text.replace("a", "\u00e9", draw(st.integers(1, 3)))
        return accented.encode(draw(st.sampled_from(("latin-1", "cp1252", "utf-16", "utf-32"))))
    if kind == "bom":
        return b"\xef\xbb\xbf" + text.encode()
    if kind == "number":
        spans = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", text)]
        if not spans:
            return text.encode()
        start, end = draw(st.sampled_from(spans))
        return (text[:start] + draw(st.sampled_from(NUMBERS)) + text[end:]).encode()
    i = draw(st.integers(0, len(text)))
    j = draw(st.integers(i, min(len(text), i + 20)))
    return (text[:i] + draw(st.text(alphabet=structure, max_size=6)) + text[j:]).encode()


CSV_STRUCTURE = ',"\n\r x-'
TOML_STRUCTURE = '[]="\'.\n #{},'
JSON_STRUCTURE = '[]{}:,"\n 0-.e'


@st.composite
def csv_mutation(draw, text: str) -> bytes:
    """Also columns: a header field dropped, duplicated or added, a row cut or lengthened."""
    if not draw(st.booleans()):
        return draw(text_mutation(text, CSV_STRUCTURE))
    lines = text.splitlines()
    row = draw(st.integers(0, len(lines) - 1))
    fields = lines[row].split(",")
    k = draw(st.integers(0, len(fields) - 1))
    change = draw(st.sampled_from(("drop", "duplicate", "extra")))
    if change == "drop":
        del fields[k]
    elif change == "duplicate":
        fields.insert(k, fields[k])
    else:
        fields.append(draw(st.sampled_from(("note", "", "1e100", "x"))))
    lines[row] = ",".join(fields)
    return ("\n".join(lines) + "\n").encode()


SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
SLOW = settings(SETTINGS, max_examples=8)  # each valid example runs a simulation or a replay


# ---------------------------------------------------------------------------- the files
def observations_csv() -> str:
    rows = ["id,t,x,y,z"]
    for i in range(10):
        t = 0.005 * i
        rows.append(f"a,{t:.3f},{-1.0 - 8.0 * t:.4f},0.2,{2.0 + 3.0 * t - 4.9 * t * t:.4f}")
    return "\n".join(rows) + "\n"


CONFIG_TOML = "[planner]\nT_b = 0.3\nH_b = 1.75\n\n[sim]\nseed = 3\n\n[arm]\nrestitution = 0.5\n"
SCENARIOS_JSON = json.dumps([{"name": "clear", "position": [5.6, 0.0, 2.4], "velocity": [-35.4, 0.0, 31.9], "jitter": False}])


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    subprocess.run([sys.executable, "-m", "hamletd", "--sim", "--duration", "0.5", "--log", str(path), "--config", str(DEFAULTS)], check=True, capture_output=True, cwd=ROOT)
    return path


@pytest.fixture(scope="module")
def court_points() -> str:
    from calibration.court_points import COURT_POINTS
    from calibration.rig_file import load_rig

    rig = load_rig(SIM_RIG)
    names = list(COURT_POINTS)
    world = np.array([COURT_POINTS[n] for n in names])
    w, h = rig.image_size
    rows = ["camera,point,u,v"]
    for camera, uv in zip(("left", "right"), rig.project(world)):
        R, T = (rig.R_world, rig.T_world) if camera == "left" else (rig.R_world_right, rig.T_world_right)
        for name, (u, v), depth in zip(names, uv, world @ R[2] + T[2]):
            if depth > 0 and 0 <= u < w and 0 <= v < h:
                rows.append(f"{camera},{name},{u:.2f},{v:.2f}")
    return "\n".join(rows) + "\n"


def write(folder: Path, name: str, data: bytes) -> Path:
    path = folder / name
    path.write_bytes(data)
    return path


# ---------------------------------------------------------------------------- the properties
@SETTINGS
@given(data=st.data())
def test_config_check(tmp_path, data) -> None:
    path = write(tmp_path, "c.toml", data.draw(text_mutation(CONFIG_TOML, TOML_STRUCTURE)))
    assert_clean(run_cli(["config", "check", str(path)]), path)


@SETTINGS
@given(data=st.data())
def test_predict(tmp_path, data) -> None:
    path = write(tmp_path, "obs.csv", data.draw(csv_mutation(observations_csv())))
    assert_clean(run_cli(["predict", "--in", str(path)]), path)


def test_an_integer_too_large_for_a_float_is_refused_in_one_line(tmp_path) -> None:
    path = write(tmp_path, "serves.json", SCENARIOS_JSON.replace("5.6", "9" * 400, 1).encode())  # json.loads takes it as an int
    run = run_cli(["bench", "serve", "--strategy", "none", "--trials", "1", "--scenarios", str(path), "--plot", str(tmp_path / "p.png")])
    assert run.code == 2 and "position" in run.err
    assert_clean(run, path)


@SLOW
@given(data=st.data())
def test_bench_serve_scenarios(tmp_path, data) -> None:
    path = write(tmp_path, "serves.json", data.draw(text_mutation(SCENARIOS_JSON, JSON_STRUCTURE)))
    run = run_cli(["bench", "serve", "--strategy", "none", "--trials", "1", "--scenarios", str(path), "--plot", str(tmp_path / "p.png")])
    assert_clean(run, path)


@SLOW
@given(data=st.data())
def test_replay(tmp_path, run_log, data) -> None:
    path = write(tmp_path, "run.mcap", data.draw(byte_mutation(run_log.read_bytes())))
    assert_clean(run_cli(["replay", str(path)]), path)


@SLOW
@given(data=st.data())
def test_plot(tmp_path, run_log, data) -> None:
    path = write(tmp_path, "run.mcap", data.draw(byte_mutation(run_log.read_bytes())))
    assert_clean(run_cli(["plot", str(path), "--out", str(tmp_path / "run.png")]), path)


@SLOW
@given(data=st.data())
def test_log_recover(tmp_path, run_log, data) -> None:
    path = write(tmp_path, "cut.mcap", data.draw(byte_mutation(run_log.read_bytes())))
    assert_clean(run_cli(["log", "recover", str(path), str(tmp_path / "whole.mcap")]), path)


@SLOW
@given(data=st.data())
def test_sim2real(tmp_path, run_log, data) -> None:
    path = write(tmp_path, "run.mcap", data.draw(byte_mutation(run_log.read_bytes())))
    assert_clean(run_cli(["sim2real", str(path), "--preset", "ideal", "--plot", str(tmp_path / "gap.png")]), path)


TRAIN_TOML = (ROOT / "policies" / "train.toml").read_text()


@SETTINGS
@given(data=st.data())
def test_training_config(tmp_path, data) -> None:
    """Refused before torch and the simulator start (a valid one would train: --steps 0 is refused
    by argparse, so only mutations that break the file are run to the end)."""
    path = write(tmp_path, "train.toml", data.draw(text_mutation(TRAIN_TOML, TOML_STRUCTURE)))
    from policies.train_config import load_train_config  # the same check `hamletd train` makes first
    from hamletd.core.errors import InputError

    try:
        load_train_config(path)
    except InputError as exc:
        message = str(exc)
        assert "\n" not in message and str(path) in message, message


@SETTINGS
@given(data=st.data())
def test_calibrate_court_points(tmp_path, court_points, data) -> None:
    path = write(tmp_path, "points.csv", data.draw(csv_mutation(court_points)))
    run = run_cli(["calibrate", "court", "--rig", str(SIM_RIG), "--points", str(path), "--out", str(tmp_path / "rig.toml")])
    # A refusal may be the registration's own (too few points, on one line), which names no file.
    assert_clean(run, None)


@SETTINGS
@given(data=st.data())
def test_calibrate_court_rig(tmp_path, court_points, data) -> None:
    rig = write(tmp_path, "rig.toml", data.draw(text_mutation(SIM_RIG.read_text(), TOML_STRUCTURE)))
    points = write(tmp_path, "points.csv", court_points.encode())
    run = run_cli(["calibrate", "court", "--rig", str(rig), "--points", str(points), "--out", str(tmp_path / "out.toml")])
    assert_clean(run, None)


def chessboard_png() -> bytes:
    """A plain chessboard image (9x6 inner corners)."""
    square = 24
    board = np.kron((np.indices((7, 10)).sum(axis=0) % 2).astype(np.uint8) * 255, np.ones((square, square), np.uint8))
    image = np.full((7 * square + 80, 10 * square + 80), 255, np.uint8)
    image[40 : 40 + board.shape[0], 40 : 40 + board.shape[1]] = board
    return cv2.imencode(".png", image)[1].tobytes()


@SETTINGS
@given(data=st.data())
def test_calibrate_stereo_images(tmp_path, data) -> None:
    good = chessboard_png()
    for side in ("left", "right"):
        for i in range(2):
            write(tmp_path, f"{side}_{i}.png", good)
    bad = write(tmp_path, "left_0.png", data.draw(byte_mutation(good)))
    run = run_cli(["calibrate", "stereo", "--left", str(tmp_path / "left_*.png"), "--right", str(tmp_path / "right_*.png"),
                   "--board", "9x6", "--square", "0.03", "--out", str(tmp_path / "rig.toml")])
    # Two pairs are too few to calibrate: every run is a refusal, of the damaged image or of the pairs.
    assert run.code == 2
    assert_clean(run, None)
    assert str(bad) in run.err or "pairs" in run.err


@SLOW
@given(data=st.data())
def test_policy_model_via_config_check(tmp_path, data) -> None:
    model = write(tmp_path, "policy.onnx", data.draw(byte_mutation(POLICY.read_bytes())))
    config = write(tmp_path, "c.toml", f"[arm]\nstrategy = 'learned'\n\n[policy]\nmodel = '{model}'\n".encode())
    assert_clean(run_cli(["config", "check", str(config)]), model)


@pytest.mark.parametrize(
    "content, message",
    [
        ("[planner]\nT_b = 0.3 # caf\u00e9\n".encode("latin-1"), "not UTF-8 text (byte 25: 0xe9)"),
        ("\ufeff[planner]\nT_b = 0.3\n".encode(), None),
        (b"[planner]\nT_b = nan\n", "planner.T_b: Input should be a finite number"),
    ],
)
def test_config_encodings_bom_and_nan(tmp_path, content: bytes, message: str | None) -> None:
    path = write(tmp_path, "c.toml", content)
    run = run_cli(["config", "check", str(path)])
    if message is None:
        assert run.code == 0, run.err
    else:
        assert run.code == 2 and run.err.count("\n") == 1 and str(path) in run.err and message in run.err, run.err


def test_predict_accepts_a_bom_and_refuses_impossible_coordinates(tmp_path) -> None:
    path = write(tmp_path, "obs.csv", b"\xef\xbb\xbf" + observations_csv().encode())
    assert run_cli(["predict", "--in", str(path)]).code == 0
    far = observations_csv().replace("0.2", "1e100", 1)
    path = write(tmp_path, "far.csv", far.encode())
    run = run_cli(["predict", "--in", str(path)])
    assert run.code == 2 and f"{path}: line 2: y: 1e+100 m is more than 100 m from the court centre" in run.err, run.err


def test_scenarios_refuse_json_nan(tmp_path) -> None:
    path = write(tmp_path, "s.json", SCENARIOS_JSON.replace("5.6", "NaN").encode())
    run = run_cli(["bench", "serve", "--strategy", "none", "--trials", "1", "--scenarios", str(path)])
    assert run.code == 2 and "NaN is not a JSON number" in run.err and str(path) in run.err, run.err
