"""The privileged teacher pi^_PM: pi_PM fed with the simulator's true flight instead of F^_o.

In simulation the whole incoming flight is known: ``TruthSource.true_future`` is a ghost copy of the
true flight integrated with the simulator's true forces (high-speed drag, launch wobble, feather
asymmetry, the hall's drafts: whatever the preset puts in), so the teacher's hit point has no
prediction error at all: the paper's higher upper bound for imitation. The chassis keeps the robot's
own strategy on F^_o, as in training. This object is what ``ControlStage(teacher=...)`` takes;
imitation learning subclasses it to collect (observation, teacher action) pairs and to mix who
drives (DAgger).

Its predictions keep the FlightPrediction form (a state and an L that the drag law integrates from,
as hit selection does between the H_b crossing and a re-chosen hit time): the state is taken from
the true future at most ``_ANCHOR_S`` before the true crossing, so the little the drag law is
integrated spans only the flight's slow, undisturbed end.
"""

from __future__ import annotations

import numpy as np

from hamletd.core.clock import NS_PER_S
from hamletd.core.flight_numerics import hermite_crossing, hermite_state
from hamletd.core.messages import FlightPrediction, HitPoint
from hamletd.core.truth import ShuttlePhase, TrueFuture, TruthSource

_HORIZON_S = 4.0  # longer than any incoming flight
# Hit selection searches F^_o from 0.03 s after now once t_avail < T_b (0.3 s): the anchor lies
# before every point it may look at.
_ANCHOR_S = 0.35


def descending_crossing(times_s: np.ndarray, states: np.ndarray, height: float) -> tuple[float, np.ndarray] | None:
    """(time, state) where sampled states first descend through ``height`` on the robot's half
    (x < 0), on the cubic Hermite between the two samples around it."""
    z = states[:, 2]
    down = np.flatnonzero((z[:-1] > height) & (z[1:] <= height) & (states[1:, 0] < 0.0))
    if down.size == 0:
        return None
    i = int(down[0])
    h = float(times_s[i + 1] - times_s[i])
    s0, s1 = tuple(states[i]), tuple(states[i + 1])
    u = hermite_crossing(s0[2], s0[5] * h, s1[2], s1[5] * h, height)
    return float(times_s[i]) + u * h, np.array(hermite_state(s0, s1, h, u))


class PrivilegedTeacher:
    """True incoming flights as FlightPredictions (exact from the flight's first sight), and the
    true robot state for the arm's plan and swing.

    ``plans_chassis``: the chassis too plans on the true flight and is steered on the true pose
    (`bench serve --strategy teacher`, the upper bound, which also plans on the plant's true
    acceleration limit: ``wiring.serve_bench.upper_bound_teacher``); without it the chassis keeps
    the robot's own F^_o and localisation, as the student's will (imitation labels).
    """

    def __init__(self, truth: TruthSource, hit_height_m: float, plans_chassis: bool = False) -> None:
        self.truth = truth
        self.hit_height_m = hit_height_m
        self.plans_chassis = plans_chassis
        self._future: tuple[int, TrueFuture | None, HitPoint | None, float] | None = None  # flight id, future, hit, L
        self._cached: tuple[int, int, FlightPrediction | None] | None = None  # flight id, anchor index

    def true_prediction(self, t_ns: int) -> FlightPrediction | None:
        truth = self.truth.shuttle_truth()
        if truth is None or truth.phase is not ShuttlePhase.INCOMING:
            return None
        if self._future is None or self._future[0] != truth.flight_id:
            self._future = (truth.flight_id, *self._true_hit(truth.flight_id), float(truth.aero_length_m))
        _, future, hit, aero_length = self._future
        if future is None:
            return None
        times = future.times_ns
        # A flight that never comes down through H_b (a drive, a net shot) is anchored now: hit
        # selection takes its point from the reach band, anywhere along what is left of it.
        anchor_ns = t_ns if hit is None else max(t_ns, hit.t_ns - int(_ANCHOR_S * NS_PER_S))
        anchor = max(0, int(np.searchsorted(times, anchor_ns, side="right")) - 1)
        if self._cached is not None and self._cached[:2] == (truth.flight_id, anchor):
            return self._cached[2]
        prediction = FlightPrediction(
            t_ns=t_ns, flight_id=truth.flight_id, t0_ns=int(times[anchor]), state0=future.states[anchor].copy(),
            aero_length_m=aero_length, n_obs=0, residual_m=0.0, landing_t_ns=None, landing_xy=None,
            hit=hit, hit_height_m=self.hit_height_m,
        )
        self._cached = (truth.flight_id, anchor, prediction)
        return prediction

    def _true_hit(self, flight_id: int) -> tuple[TrueFuture | None, HitPoint | None]:
        future = self.truth.true_future(_HORIZON_S)
        if future is None or future.flight_id != flight_id:
            return None, None
        t0 = int(future.times_ns[0])
        crossing = descending_crossing((future.times_ns - t0) / NS_PER_S, future.states, self.hit_height_m)
        if crossing is None:
            return future, None
        dt, at = crossing
        return future, HitPoint(t0 + int(round(dt * NS_PER_S)), at[:3].copy(), at[3:].copy())

    def drives(self, flight_id: int) -> bool:
        """Whether the teacher's action, not the student's, moves the arm in this flight (the
        daemon's flight id)."""
        return True

    def observe(self, t_ns: int, flight_id: int, observation: np.ndarray, teacher_qd: np.ndarray) -> None:
        """One tick of a flight: the student's input and the teacher's action (imitation data)."""
