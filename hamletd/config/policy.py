"""[policy]: the learned arm policy run by onnxruntime."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hamletd.config.base import Section


class PolicyConfig(Section):
    model: str = Field("policies/models/arm_policy.onnx", description="ONNX, input (8, 8) float32, output (5,)")
    history: int = Field(8, ge=1, le=64, description="N past observations in the policy input")
    intra_op_threads: int = Field(1, ge=1, le=8)
    warmup_runs: int = Field(50, ge=0)
    scope: Literal["paper_rule", "every_hit"] = Field(
        "paper_rule",
        description="flights the policy swings at: paper_rule, those hit where the descending flight crosses H_b (the paper's "
        "stroke, the one the shipped policy returns; README 'Training'), handing reach-band and lower hits to pi_PM; every_hit, all",
    )
    max_base_speed_mps: float = Field(
        0.75,
        ge=0.0,
        description="with scope paper_rule, an H_b hit whose chassis is planned faster than this (m/s) at t_h goes to pi_PM "
        "once the hit is under 0.5 s away: the paper's stroke is made from a base at rest at p_base, and the policy sees no "
        "chassis state",
    )
