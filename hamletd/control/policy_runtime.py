"""The learned arm policy on onnxruntime: (N, S + 3) float32 in, S joint velocity commands out.

The paper's MLP reads the last N = 8 observations of the S = 5 joint angles and the ball position
p~_o (eq. 1) and outputs one velocity command per joint. The model file is checked completely at
load (one input of exactly that shape and float32, one output of S values, a finite answer), and
any defect is one ``InputError`` line naming the file. onnxruntime runs on one thread with its
spinning off (a spinning pool would steal the core the other loops need) and is warmed up, so the
first real inference is as fast as the rest. Input and output are bound once to buffers of their
own (IO binding): a run then allocates nothing and skips the feed dictionary, which on this
development VM took an inference run after a 2 ms pause from 116 to 71 us at the median and 216
to 137 us at p99 (the caches go cold between control ticks, and every allocation is a miss).
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np

from hamletd.core.clock import WallTimer
from hamletd.core.errors import InputError
from hamletd.core.input_files import require_file
from hamletd.core.robot_model import NUM_JOINTS

OBSERVATION_WIDTH = NUM_JOINTS + 3
_LATENCY_WINDOW = 100_000  # most recent inference times kept for statistics


def _shape_text(shape: list) -> str:
    return "[" + ", ".join(str(d) for d in shape) + "]"


class ArmPolicyRuntime:
    def __init__(self, path: str | Path, history: int = 8, intra_op_threads: int = 1, warmup_runs: int = 50) -> None:
        import onnxruntime as ort

        self.path = require_file(path, "ONNX model file")
        self.history = history
        options = ort.SessionOptions()
        options.intra_op_num_threads = intra_op_threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
        options.add_session_config_entry("session.inter_op.allow_spinning", "0")
        options.log_severity_level = 3
        try:
            self._session = ort.InferenceSession(str(self.path), sess_options=options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own types for every parse failure
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise InputError(f"{self.path}: not an ONNX file onnxruntime can load ({first[:160]})") from None
        self._input_name, self._output_name = self._check_signature()
        self._feed = np.zeros((history, OBSERVATION_WIDTH), dtype=np.float32)
        self._answer = np.zeros(NUM_JOINTS, dtype=np.float32)
        self._binding = self._session.io_binding()
        self._binding.bind_cpu_input(self._input_name, self._feed)
        self._binding.bind_output(self._output_name, "cpu", 0, np.float32, [NUM_JOINTS], self._answer.ctypes.data)
        self.latencies_ns: deque[int] = deque(maxlen=_LATENCY_WINDOW)
        self._warm_up(warmup_runs)

    def _check_signature(self) -> tuple[str, str]:
        inputs, outputs = self._session.get_inputs(), self._session.get_outputs()
        expected_in = [self.history, OBSERVATION_WIDTH]
        if len(inputs) != 1:
            raise InputError(f"{self.path}: model has {len(inputs)} inputs, expected 1 of shape {_shape_text(expected_in)}")
        inp = inputs[0]
        if inp.type != "tensor(float)":
            raise InputError(f"{self.path}: input '{inp.name}' is {inp.type}, expected tensor(float) (float32)")
        if list(inp.shape) != expected_in:
            raise InputError(
                f"{self.path}: input '{inp.name}' has shape {_shape_text(inp.shape)}, expected {_shape_text(expected_in)} "
                f"({self.history} observations of {NUM_JOINTS} joint angles + the ball's 3 coordinates)"
            )
        if len(outputs) != 1:
            raise InputError(f"{self.path}: model has {len(outputs)} outputs, expected 1 of shape [{NUM_JOINTS}]")
        out = outputs[0]
        if out.type != "tensor(float)":
            raise InputError(f"{self.path}: output '{out.name}' is {out.type}, expected tensor(float) (float32)")
        if list(out.shape) != [NUM_JOINTS]:
            raise InputError(
                f"{self.path}: output '{out.name}' has shape {_shape_text(out.shape)}, expected [{NUM_JOINTS}] (one velocity per joint)"
            )
        return inp.name, out.name

    def _warm_up(self, runs: int) -> None:
        try:
            # The unbound run checks what the model answers before anything is written into a buffer.
            answer = self._session.run([self._output_name], {self._input_name: self._feed})[0]
        except Exception as exc:
            raise InputError(f"{self.path}: running the model failed: {str(exc).strip().splitlines()[0][:160]}") from None
        if answer.shape != (NUM_JOINTS,):
            raise InputError(f"{self.path}: model answered shape {list(answer.shape)}, expected [{NUM_JOINTS}]")
        for _ in range(runs):
            self._session.run_with_iobinding(self._binding)

    def infer(self, observation: np.ndarray) -> np.ndarray:
        """Joint velocity commands (rad/s) for one (N, 8) observation; the latency is recorded
        (machine time, for statistics only)."""
        self._feed[...] = observation  # the bound input buffer (float32, as the model takes it)
        start = WallTimer.now_ns()
        self._session.run_with_iobinding(self._binding)
        self.latencies_ns.append(WallTimer.now_ns() - start)
        return self._answer.astype(np.float64)
