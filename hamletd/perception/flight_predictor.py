"""F^_o(t; theta) from the tracker's estimate: the predicted flight, its landing and hit point p_h, t_h.

theta is the EKF's estimate of the current flight: its state at the last frame and L = 1/k. From it
the flight is integrated forward (flight_events.py) to the first floor contact and to where the
descending shuttle passes the hitting height H_b on the robot's half. Once the shuttle is already
below H_b and descending, p_h lies in the past of the fitted flight, and is found by integrating back.

Cost: the whole remaining flight is integrated again every tick with a new frame (12-40 RK4 steps,
about a quarter of the perception stage's time). Early in a flight theta moves little from frame to
frame, so running this every second or third frame (or only once n_fused grew) would cut that share
with little loss; it is not done because it changes what control sees at each tick.
"""

from __future__ import annotations

import numpy as np

from hamletd.core.clock import NS_PER_S
from hamletd.config.perception import PerceptionConfig
from hamletd.core.messages import FlightPrediction, HitPoint
from hamletd.perception.flight_events import Event, landing_and_hit, past_descending_crossing
from hamletd.perception.flight_tracker import FlightTracker


def _at(t_ns: int, event: Event) -> int:
    return t_ns + int(round(event.dt * NS_PER_S))


class FlightPredictor:
    def __init__(self, config: PerceptionConfig, hit_height_m: float) -> None:
        self._min_obs = config.min_fit_observations
        self._horizon_s = config.horizon_s
        self.hit_height_m = hit_height_m

    def predict(self, tracker: FlightTracker) -> FlightPrediction | None:
        """The prediction from the tracker's current flight, or None without enough of it."""
        ekf = tracker.ekf
        if ekf is None or tracker.n_fused < self._min_obs or tracker.t_ns is None or tracker.flight_started_ns is None:
            return None
        t_ns = tracker.t_ns
        state, aero_length = ekf.state(), 1.0 / ekf.k
        land, hit = landing_and_hit(state, aero_length, self.hit_height_m, self._horizon_s)
        if hit is None:
            flown_s = (t_ns - tracker.flight_started_ns) / NS_PER_S
            past = past_descending_crossing(state, aero_length, self.hit_height_m, flown_s)
            hit = past if past is not None and past.state[0] < 0.0 else None
        hit_point = None
        if hit is not None:
            hit_point = HitPoint(t_ns=_at(t_ns, hit), p=np.array(hit.state[:3]), v=np.array(hit.state[3:]))
        return FlightPrediction(
            t_ns=t_ns,
            flight_id=tracker.flight_id,
            t0_ns=t_ns,
            state0=np.array(state),
            aero_length_m=aero_length,
            n_obs=tracker.n_fused,
            residual_m=tracker.residual_rms_m,
            landing_t_ns=None if land is None else _at(t_ns, land),
            landing_xy=None if land is None else np.array(land.state[:2]),
            hit=hit_point,
            hit_height_m=self.hit_height_m,
        )
