"""The ONNX policy loader: one clear line naming the file for every defect, and inference."""

import numpy as np
import pytest
from onnx import TensorProto
from onnx_models import constant_policy

from hamletd.control.policy_observation import ObservationHistory
from hamletd.control.policy_runtime import ArmPolicyRuntime
from hamletd.core.errors import InputError


def load(path, **kw):
    return ArmPolicyRuntime(path, history=8, intra_op_threads=1, warmup_runs=3, **kw)


def test_a_valid_model_loads_and_answers_five_velocities(tmp_path):
    runtime = load(constant_policy(tmp_path / "ok.onnx", [0.1, -0.2, 0.3, 0.0, 1.5]))
    out = runtime.infer(np.zeros((8, 8), dtype=np.float32))
    assert out.shape == (5,)
    assert np.allclose(out, [0.1, -0.2, 0.3, 0.0, 1.5], atol=1e-6)
    assert len(runtime.latencies_ns) == 1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"input_shape": (1, 8, 8)}, "input 'obs' has shape [1, 8, 8], expected [8, 8]"),
        ({"input_shape": (8, 7)}, "input 'obs' has shape [8, 7], expected [8, 8]"),
        ({"input_type": TensorProto.DOUBLE}, "input 'obs' is tensor(double), expected tensor(float)"),
        ({"output_shape": (1, 5)}, "output 'qd' has shape [1, 5], expected [5]"),
        ({"output_shape": (7,)}, "output 'qd' has shape [7], expected [5]"),
        ({"extra_input": True}, "model has 2 inputs, expected 1"),
    ],
)
def test_wrong_signatures_are_one_line_naming_the_file(tmp_path, kwargs, message):
    path = constant_policy(tmp_path / "bad.onnx", **kwargs)
    with pytest.raises(InputError) as exc:
        load(path)
    text = str(exc.value)
    assert text.startswith(f"{path}: ")
    assert message in text
    assert "\n" not in text


def test_not_an_onnx_file(tmp_path):
    path = tmp_path / "policy.onnx"
    path.write_bytes(b"\x00\x01 this is a pickle, not a protobuf \xff" * 10)
    with pytest.raises(InputError) as exc:
        load(path)
    assert str(exc.value).startswith(f"{path}: not an ONNX file")
    assert "\n" not in str(exc.value)


def test_missing_model_file(tmp_path):
    with pytest.raises(InputError, match="no such ONNX model file"):
        load(tmp_path / "absent.onnx")


def test_a_history_other_than_the_models_is_refused(tmp_path):
    path = constant_policy(tmp_path / "ok.onnx")
    with pytest.raises(InputError, match=r"expected \[4, 8\]"):
        ArmPolicyRuntime(path, history=4, warmup_runs=0)


def test_observation_history_pads_then_slides():
    h = ObservationHistory(8)
    h.push(np.arange(5.0), np.array([10.0, 11.0, 12.0]))
    a = h.array()
    assert a.shape == (8, 8) and a.dtype == np.float32
    assert np.all(a == a[0])  # padded with the first row
    for i in range(1, 9):
        h.push(np.full(5, float(i)), np.zeros(3))
    a = h.array()
    assert a[0, 0] == 1.0 and a[-1, 0] == 8.0  # oldest first


def test_each_inference_answers_its_own_observation_as_a_plain_session_run_does():
    """The runtime runs on buffers bound once: a stale or shared buffer would repeat an answer."""
    import onnxruntime as ort

    from hamletd.config import load_config

    config = load_config(None)
    path = config.resolve_path(config.policy.model)
    runtime = load(path)
    plain = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(3)
    answers = []
    for _ in range(20):
        observation = rng.normal(0.0, 1.0, (8, 8))  # float64, as the observation builder gives it
        out = runtime.infer(observation)
        expected = plain.run(None, {"obs": observation.astype(np.float32)})[0]
        assert out.dtype == np.float64 and np.array_equal(out, expected.astype(np.float64))
        answers.append(out)
    assert answers[0] is not answers[1] and not np.array_equal(answers[0], answers[1])
    answers[0][:] = 99.0  # a caller writing into its answer does not reach the next one
    assert not np.any(runtime.infer(np.zeros((8, 8))) == 99.0)
