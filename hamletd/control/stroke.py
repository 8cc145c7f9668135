"""The stroke at t_h: racket orientation R_h (as the face normal) and velocity v_h.

From v^_o(t_h) and the aim point: the return velocity by shooting through the drag model
(``return_shot``), then the racket motion that produces it through the impact model inverted
(``impact_model``). World frame; eq. 1 moves the result into the robot frame for the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hamletd.config.arm import ArmConfig
from hamletd.control.hit_selection import HitTarget
from hamletd.control.impact_model import ImpactModel
from hamletd.control.return_shot import ReturnShot, plan_return, range_table


@dataclass(frozen=True)
class Stroke:
    normal: np.ndarray  # face normal at t_h (world), pointing toward the return's side
    v_racket: np.ndarray  # v_h, velocity of the face centre at t_h (world)
    shot: ReturnShot


def impact_model_of(config: ArmConfig) -> ImpactModel:
    return ImpactModel(config.restitution, config.friction)


def plan_stroke(hit: HitTarget, config: ArmConfig, impact: ImpactModel, speed_guess: float = 15.0) -> Stroke:
    """R_h and v_h for the hit so that the return clears the net and lands on the aim point."""
    shot = plan_return(
        hit.p,
        hit.aero_length,
        config.target_landing,
        config.net_clearance_m,
        config.return_elevation_deg,
        speed_guess=speed_guess,
        table=range_table(config.return_elevation_deg),
    )
    return stroke_for_shot(hit, shot, impact)


def stroke_for_shot(hit: HitTarget, shot: ReturnShot, impact: ImpactModel) -> Stroke:
    """R_h and v_h producing an already planned return from this hit's incoming velocity."""
    normal, v_racket = impact.stroke_for(hit.v, shot.velocity)
    return Stroke(normal=normal, v_racket=v_racket, shot=shot)
