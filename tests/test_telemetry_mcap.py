"""MCAP run log: round trip, Foxglove schemas, truncation and SIGKILL tolerance, rotation."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from hamletd.core.devices import ArmState, CameraView, ChassisState, StereoSample
from hamletd.core.clock import ManualClock
from hamletd.config import HamletConfig, load_config
from hamletd.core.errors import InputError
from hamletd.core.messages import BallEstimate, FlightPrediction, HitPoint, RobotStateMsg
from hamletd.telemetry.foxglove_schemas import FRAME_TRANSFORMS, SCENE_UPDATE, SCHEMAS
from hamletd.telemetry.hub import TelemetryHub
from hamletd.telemetry.json_codec import message_to_json, normalise
from hamletd.telemetry.mcap_log import METADATA_CONFIG, McapLog
from hamletd.telemetry.mcap_read import RunLog
from hamletd.telemetry.raw_codec import DECODERS

ROOT = Path(__file__).resolve().parent.parent


def _config(**logging) -> HamletConfig:
    return load_config(ROOT / "hamletd.toml").with_overrides(zenoh={"enabled": False}, logging=logging)


def _ball(t_ns: int, i: int) -> BallEstimate:
    return BallEstimate(t_ns, 1, np.array([-1.0 - i * 1e-3, 0.1, 2.0]), np.array([-5.0, 0.0, 1.0 / 3.0]), np.full(3, 0.01), i, i % 3 != 0)


def _prediction(t_ns: int) -> FlightPrediction:
    hit = HitPoint(t_ns + 400_000_000, np.array([-3.0, 0.2, 1.75]), np.array([-4.0, 0.0, -3.0]))
    return FlightPrediction(t_ns, 1, t_ns - 100_000_000, np.array([2.0, 0.0, 2.5, -9.0, 0.1, 3.0]), 4.6, 12, 0.004,
                            t_ns + 900_000_000, np.array([-4.1, 0.25]), hit, 1.75)


def _robot(t_ns: int) -> RobotStateMsg:
    return RobotStateMsg(t_ns, -3.6, 0.1, 0.05, 0.0, 0.0, 0.0, np.zeros(5), np.zeros(5), "run", False, None)


def _raw(t_ns: int, i: int) -> list[tuple[str, object]]:
    det = np.array([[320.5 + i, 240.25], [10.0, 1.0 / 7.0]]) if i % 2 else np.empty((0, 2))
    sample = StereoSample(CameraView(t_ns - 3_000_000, i, detections=det), CameraView(t_ns - 2_999_000, i, detections=det * 0.5))
    return [
        ("raw/chassis", ChassisState(t_ns, -3.6 + i * 1e-4, 0.0, 0.01, 0.2, -0.1, 1.0 / 3.0)),
        ("raw/arm", ArmState(t_ns, np.linspace(0, 1, 5) + i, np.full(5, 0.1), np.full(5, -0.2), fault="warm" if i == 3 else None)),
        ("raw/cameras", sample),
    ]


def _write_run(path: Path, ticks: int, **logging) -> list[tuple[str, int, dict]]:
    """Publish and record ``ticks`` ticks of messages at 200 Hz; the expected log, in order."""
    clock = ManualClock(1_000_000_000)
    expected = []
    with TelemetryHub(_config(**logging), clock, log_path=path) as hub:
        for i in range(ticks):
            t = clock.now_ns()
            for topic, msg in [("state/ball", _ball(t, i)), ("state/prediction", _prediction(t)), ("state/robot", _robot(t))]:
                hub.publish(topic, msg)
                expected.append((topic, t, normalise(message_to_json(msg))))
            for topic, msg in _raw(t, i):
                hub.record(topic, msg)
                expected.append((topic, t, normalise(message_to_json(msg))))
            clock.advance(5_000_000)
    return expected


OWN_TOPICS = ("state/", "raw/")


def _own(run: RunLog) -> list[tuple[str, int, dict]]:
    return [(m.topic, m.log_time, m.json()) for m in run.messages() if m.topic.startswith(OWN_TOPICS)]


def test_round_trip_keeps_every_message_in_order_and_indexed(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    expected = _write_run(path, 50)
    run = RunLog(path)
    assert _own(run) == expected
    assert not run.truncated
    assert "[loops]" in run.metadata[METADATA_CONFIG]["toml"]
    # Any MCAP reader: the summary, chunk indexes and schemas are there.
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)
        names = {s.name: s.encoding for s in summary.schemas.values()}
        assert names[SCENE_UPDATE] == names[FRAME_TRANSFORMS] == "jsonschema"
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        ball = [m for _, ch, m in reader.iter_messages(topics=["state/ball"])]
        assert [m.log_time for m in ball] == [t for topic, t, _ in expected if topic == "state/ball"]


def test_raw_inputs_decode_to_the_very_same_readings(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_run(path, 6)
    by_topic: dict[str, list] = {}
    for m in RunLog(path).messages(set(DECODERS)):
        by_topic.setdefault(m.topic, []).append(DECODERS[m.topic](m.json()))
    for i, (chassis, arm, sample) in enumerate(zip(by_topic["raw/chassis"], by_topic["raw/arm"], by_topic["raw/cameras"])):
        t = 1_000_000_000 + i * 5_000_000
        want = {topic: msg for topic, msg in _raw(t, i)}
        assert chassis == want["raw/chassis"]
        assert arm.fault == want["raw/arm"].fault and np.array_equal(arm.q, want["raw/arm"].q)
        for got, ref in ((sample.left, want["raw/cameras"].left), (sample.right, want["raw/cameras"].right)):
            assert (got.t_ns, got.seq) == (ref.t_ns, ref.seq)
            assert got.detections.shape == ref.detections.shape and np.array_equal(got.detections, ref.detections)


def _check(schema: dict, value: object, where: str) -> None:
    """The subset of JSON Schema our schemas use: type, properties, required, items, oneOf/const."""
    kind = schema.get("type")
    types = {"object": dict, "array": list, "string": str, "boolean": bool, "integer": int, "number": (int, float)}
    if kind is not None:
        assert isinstance(value, types[kind]) and not (kind in ("integer", "number") and isinstance(value, bool)), where
    if "oneOf" in schema:
        assert value in [c["const"] for c in schema["oneOf"]], where
    if isinstance(value, dict):
        for key in schema.get("required", []):
            assert key in value, f"{where}.{key} missing"
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                _check(sub, value[key], f"{where}.{key}")
    if isinstance(value, list) and "items" in schema:
        for i, item in enumerate(value):
            _check(schema["items"], item, f"{where}[{i}]")


def test_foxglove_scene_follows_the_well_known_schemas(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_run(path, 30)
    seen: dict[str, int] = {}
    for m in RunLog(path).messages():
        if m.schema_name in SCHEMAS:
            _check(json.loads(SCHEMAS[m.schema_name]), m.json(), m.topic)
            seen[m.topic] = seen.get(m.topic, 0) + 1
    assert seen["scene/court"] == seen["scene/robot"] == seen["scene/racket"] == 1
    # 30 ticks at 200 Hz with the moving entities at scene_motion_hz = 30: t = 0, 35, 70, 105, 140 ms.
    assert seen["scene/ball"] == 5 and seen["tf"] == seen["tf/chassis"] == 5
    # 30 ticks at 200 Hz = 150 ms: the path is redrawn at 10 Hz, so twice.
    assert seen["scene/prediction"] == 2


def test_frame_transforms_chain_world_chassis_racket_by_forward_kinematics(tmp_path: Path) -> None:
    from hamletd.control.kinematics import ArmKinematics

    path = tmp_path / "run.mcap"
    clock = ManualClock(0)
    q = np.array([0.3, -0.2, 0.9, 0.4, -0.7])
    with TelemetryHub(_config(), clock, log_path=path) as hub:
        hub.publish("state/robot", RobotStateMsg(0, -3.0, 1.0, 0.5, 0, 0, 0, q, np.zeros(5), "run", False, None))
    (tf,) = [m.json() for m in RunLog(path).messages({"tf"})]
    (pose,) = [m for m in RunLog(path).messages({"tf/chassis"})]
    world_chassis, chassis_racket = tf["transforms"]
    assert pose.schema_name == "foxglove.FrameTransform" and pose.json() == world_chassis
    assert (world_chassis["parent_frame_id"], world_chassis["child_frame_id"]) == ("world", "chassis")
    assert world_chassis["rotation"]["z"] == pytest.approx(np.sin(0.25)) and world_chassis["translation"]["x"] == -3.0
    assert (chassis_racket["parent_frame_id"], chassis_racket["child_frame_id"]) == ("chassis", "racket_face")
    p, rot = ArmKinematics(ROOT / "sim_backend/urdf/hamlet_robot.urdf").fk(q)
    r = chassis_racket["rotation"]
    x, y, z, w = r["x"], r["y"], r["z"], r["w"]
    from_quaternion = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    assert np.allclose(from_quaternion, rot, atol=1e-9)
    assert np.allclose([chassis_racket["translation"][k] for k in "xyz"], p)


def test_truncated_file_is_read_up_to_the_truncation(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    expected = _write_run(path, 1500, chunk_kb=16)
    data = path.read_bytes()
    for fraction in (0.3, 0.55, 0.8):
        cut = tmp_path / f"cut{fraction}.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        run = RunLog(cut)
        got = _own(run)
        assert run.truncated
        assert 0 < len(got) < len(expected)
        assert got == expected[: len(got)]


_RUNNING_DAEMON = """
import sys, time
import numpy as np
from hamletd.core.clock import ManualClock
from hamletd.config import load_config
from hamletd.core.messages import RobotStateMsg
from hamletd.telemetry.hub import TelemetryHub
cfg = load_config(sys.argv[2]).with_overrides(zenoh={"enabled": False}, logging={"flush_s": 0.5})
clock = ManualClock(0)
hub = TelemetryHub(cfg, clock, log_path=sys.argv[1])
hub.start()
i = 0
while True:
    hub.publish("state/robot", RobotStateMsg(clock.now_ns(), float(i), 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros(5), np.zeros(5), "run", False, None))
    hub.tick(clock.now_ns())  # as the executive does after each tick
    i += 1
    if i == 400:  # 4 s of daemon clock: several flushes are on disk
        print("ready", hub.writer_pid, flush=True)
    clock.advance(10_000_000)
    time.sleep(0.0005)
"""


def _start_daemon(path: Path, stderr: int | None = None) -> tuple[subprocess.Popen, int]:
    """A process publishing state/robot with x = 0, 1, 2... every 10 ms of a manual clock; its writer's pid."""
    proc = subprocess.Popen([sys.executable, "-c", _RUNNING_DAEMON, str(path), str(ROOT / "hamletd.toml")],
                            stdout=subprocess.PIPE, stderr=stderr, text=True, cwd=ROOT)
    assert proc.stdout is not None
    word, pid = proc.stdout.readline().split()
    assert word == "ready"
    return proc, int(pid)


def _wait_gone(pid: int, timeout_s: float = 30.0) -> None:
    """Until ``pid`` (not our child: it cannot be waited for) has exited."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            return
        if state == "Z":
            return
        time.sleep(0.05)
    raise AssertionError(f"process {pid} still running after {timeout_s} s")


def _xs(run: RunLog) -> list[float]:
    return [m.json()["chassis"]["x"] for m in run.messages({"state/robot"})]


def test_writer_finishes_the_file_when_the_daemon_is_sigkilled(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc, writer_pid = _start_daemon(path)
    try:
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    _wait_gone(writer_pid)  # it saw EOF on its pipe
    run = RunLog(path)
    xs = _xs(run)
    assert not run.truncated  # summary and indexes written
    # Everything handed over before the kill is there, in order (at most the tick being built is lost).
    assert len(xs) >= 400 and xs == [float(i) for i in range(len(xs))]


def test_sigkill_of_the_writer_loses_at_most_about_the_last_flush_period(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc, writer_pid = _start_daemon(path, stderr=subprocess.PIPE)
    try:
        # "ready" means handed over, not yet taken: on a loaded machine the writer process may still
        # be importing; give it time to take (and flush) the first 4 s before it is killed.
        time.sleep(1.5)
        os.kill(writer_pid, signal.SIGKILL)
        time.sleep(0.5)
        assert proc.poll() is None  # the daemon goes on without its writer
        os.kill(proc.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
    assert "telemetry writer process is gone" in err and "Traceback" not in err
    run = RunLog(path)
    xs = _xs(run)
    assert run.truncated
    # Flushes every 0.5 s of log time: at least the first 3.5 s of the 4 s before "ready" survive.
    assert len(xs) >= 350 and xs == [float(i) for i in range(len(xs))]


def test_rotation_starts_a_new_complete_part(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    log = McapLog(path, chunk_bytes=16 * 1024, rotate_bytes=20_000, metadata={"hamletd.run": {"robot_id": "t"}})
    log.open()
    rng = np.random.default_rng(0)
    for i in range(3000):
        log.write("state/x", ("hamlet.state.x", b"{}"), i, i, json.dumps({"t_ns": i, "v": rng.random()}).encode())
        if i % 500 == 499:
            log.flush()
    log.close()
    run = RunLog(path)
    assert len(run.parts()) >= 3
    assert [m.log_time for m in run.messages()] == list(range(3000))
    assert not run.truncated


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all", b"\x89MCAP0\r\n\x01\xff\xff"])
def test_bad_files_are_refused_in_one_line_or_read_as_empty(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    if content.startswith(b"\x89MCAP0\r\n"):
        run = RunLog(path)
        assert list(run.messages()) == [] and run.truncated
    else:
        with pytest.raises(InputError, match="bad.mcap: not an MCAP file"):
            RunLog(path)
    with pytest.raises(InputError, match="no such file"):
        RunLog(tmp_path / "missing.mcap")
