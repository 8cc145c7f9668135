"""[loops]: rates of the fixed-rate loops and how the executive meets its deadlines."""

from __future__ import annotations

from pydantic import Field

from hamletd.config.base import Section


class LoopsConfig(Section):
    perception_hz: float = Field(200.0, gt=0, le=2000, description="camera read, tracking, prediction")
    control_hz: float = Field(200.0, gt=0, le=2000, description="chassis planner and arm policy")
    chassis_hz: float = Field(100.0, gt=0, le=2000, description="chassis low-level controller, state/robot")
    diagnostics_hz: float = Field(1.0, gt=0, le=100, description="diag/loops")
    spin_us: int = Field(1100, ge=0, le=10000, description="busy-wait tail before each deadline (real clock)")
    realtime_priority: int = Field(
        50, ge=0, le=99, description="SCHED_FIFO priority on the real clock (needs CAP_SYS_NICE); 0 keeps the default policy"
    )
    cpu_affinity: list[int] = Field(default_factory=list, description="cores to pin the daemon to; empty: all")
    gil_switch_interval_us: int = Field(
        200, ge=10, le=5000, description="how soon a helper thread (CAN notifier, command reader) must hand the GIL back to the loops"
    )
