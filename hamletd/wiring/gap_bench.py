"""Where the reality gap comes from (`hamletd bench gap`): the serving-machine protocol in the ideal
world, in the hall, and with one source of the gap at a time (sim_presets.GAP_SOURCES) switched
on in the ideal world ("alone") or off in the hall ("left out"), so a success rate lost in the
hall is traced to its causes, alone and in combination."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal

from hamletd.config import HamletConfig, with_preset_world
from hamletd.config.sim_presets import GAP_SOURCES, HALL, IDEAL
from hamletd.wiring.serve_bench import ServeRun, run_serves, upper_bound_teacher
from hamletd.wiring.sim_session import rates

Mode = Literal["alone", "left-out"]


@dataclass(frozen=True)
class GapRow:
    world: str  # "ideal", "hall", "ideal + <source>" or "hall - <source>"
    knobs: tuple[str, ...]  # the knobs at their hall values
    serves: int
    hit_rate: float
    success_rate: float
    sim_seconds: float
    wall_seconds: float

    def to_json(self) -> dict:
        return {"world": self.world, "knobs": list(self.knobs), "serves": self.serves, "hit_rate": self.hit_rate,
                "success_rate": self.success_rate, "sim_seconds": self.sim_seconds, "wall_seconds": self.wall_seconds}


def gap_worlds(
    config: HamletConfig, sources: list[str] | None = None, mode: Mode = "alone"
) -> list[tuple[str, tuple[str, ...], HamletConfig]]:
    """(name, knobs at hall values, config) for ideal, each source alone on top of ideal (or the
    hall with each source back at its ideal values), and hall."""
    ideal, hall = with_preset_world(config, "ideal"), with_preset_world(config, "hall")
    every = tuple(k for knobs in GAP_SOURCES.values() for k in knobs)
    worlds: list[tuple[str, tuple[str, ...], HamletConfig]] = [("ideal", (), ideal)]
    for name in sources if sources is not None else list(GAP_SOURCES):
        knobs = GAP_SOURCES[name]
        if mode == "alone":
            worlds.append((f"ideal + {name}", knobs, ideal.with_overrides(sim={k: HALL[k] for k in knobs})))
        else:
            kept = tuple(k for k in every if k not in knobs)
            worlds.append((f"hall - {name}", kept, hall.with_overrides(sim={k: IDEAL[k] for k in knobs})))
    worlds.append(("hall", every, hall))
    return worlds


def run_gap(
    config: HamletConfig,
    scenarios: list,
    trials: int,
    strategy: str,
    progress: Callable[[str, int, int, list], None],
    sources: list[str] | None = None,
    mode: Mode = "alone",
) -> list[GapRow]:
    """One serve bench per world; ``strategy`` is model, teacher or learned."""
    rows = []
    for world, knobs, cfg in gap_worlds(config, sources, mode):
        if strategy == "learned":
            cfg = cfg.with_overrides(arm={"strategy": "learned"})
        factory = None
        if strategy == "teacher":
            cfg, factory = upper_bound_teacher(cfg)
        run: ServeRun = run_serves(cfg, scenarios, trials, park=False,
                                   progress=lambda done, total, outcomes, w=world: progress(w, done, total, outcomes),
                                   teacher_factory=factory)
        r = rates(run.outcomes)
        rows.append(GapRow(world, knobs, r.serves, r.hit_rate, r.success_rate, run.sim_seconds, run.wall_seconds))
    return rows


def plot_gap(rows: list[GapRow], strategy: str, path: Path) -> None:
    """Horizontal bars of the success rate per world, ideal on top, hall at the bottom."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 0.45 * len(rows) + 1.4))
    names = [r.world for r in rows][::-1]
    success = [r.success_rate for r in rows][::-1]
    hit = [r.hit_rate for r in rows][::-1]
    y = range(len(rows))
    ax.barh([v + 0.2 for v in y], hit, height=0.4, color="tab:blue", alpha=0.6, label="hit rate")
    ax.barh([v - 0.2 for v in y], success, height=0.4, color="tab:green", label="success rate")
    ax.set_yticks(list(y), names, fontsize=8)
    ax.set_xlim(0, 1.02)
    ax.axvspan(0.72, 0.83, color="tab:orange", alpha=0.12, label="paper's real-robot pi_PM success band")
    ax.set_xlabel("rate")
    ax.set_title(f"bench gap, strategy {strategy}: {rows[0].serves} serves per world", fontsize=9)
    ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
