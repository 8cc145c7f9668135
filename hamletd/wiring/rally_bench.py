"""Rallies against a simulated opponent (`hamletd bench rally`, the paper's human-robot sets).

The opponent is ``sim_backend.opponent``'s human player, run by the referee: it serves, takes every
return that would land in wherever a player could reach it, and plays the shot types of its mix
toward open court. A rally runs until a shuttle is down (SPEC: never a cap); then the robot walks
back and readies its arm by itself (no reset) while the opponent waits ``_BETWEEN_RALLIES_S`` to
serve the next. A set is ``rounds`` rallies.

Scoring (SPEC): a rally's length is the robot's successful returns in it; the return success rate
is successful returns of the opponent's shots that would land in the robot's singles court over
those shots (an out of the opponent's is not the robot's failure, even if it plays it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from hamletd.config import HamletConfig
from hamletd.wiring.sim_harness import SimulatorRun, run_on_simulator
from sim_backend.opponent import SHOT_TYPES, Opponent, OpponentMix

_FIRST_LEAD_IN_S = 1.0  # the daemon settles before the first serve
# Between rallies the robot walks home (<= 4 m at its top speed, then settling) and brings its arm
# to the ready pose under its own control; a player takes a few seconds too between points.
_BETWEEN_RALLIES_S = 3.0
# A guard against a stuck simulation only, far above any rally; reaching it fails the bench.
_MAX_SIM_S_PER_RALLY = 300.0


@dataclass(frozen=True)
class RallyShot:
    """One shot of the opponent in a rally and what the robot made of it."""

    kind: str
    counted: bool  # would land in the robot's singles court
    returned: bool  # the robot's return went over and in (or was taken by the opponent)
    reachable: bool  # SPEC reachable, from where the robot was when the opponent struck


@dataclass(frozen=True)
class Rally:
    shots: tuple[RallyShot, ...]

    @property
    def length(self) -> int:
        """SPEC: the robot's successful returns in the rally."""
        return sum(s.returned for s in self.shots)


class RallyBench:
    """Starts the rallies and scores them as they end (``tick`` at the supervisor's rate)."""

    def __init__(self, config: HamletConfig, sets: int, rounds: int, seed: int, mix: OpponentMix,
                 progress: Callable[["RallyBench"], None] = lambda bench: None) -> None:
        self.sets, self.rounds = sets, rounds
        self.opponent = Opponent(seed, mix)
        self.results: list[list[Rally]] = [[] for _ in range(sets)]
        self._progress = progress
        self._scored = 0

    @property
    def done(self) -> bool:
        return self._scored >= self.sets * self.rounds

    def start(self, world) -> None:
        world.referee.start_rally(self.opponent, _FIRST_LEAD_IN_S)

    def tick(self, world) -> bool:
        """Score a rally that ended and serve the next. True when every set is played."""
        referee = world.referee
        if self.done or not referee.all_serves_done:
            return self.done
        rally = self._scored
        outcomes = {o.shot: o for o in referee.outcomes if o.rally == rally}
        shots = tuple(
            RallyShot(s.kind, s.lands_in, bool(outcomes[s.shot].success), bool(outcomes[s.shot].reachable))
            for s in referee.opponent_shots if s.rally == rally
        )
        self.results[rally // self.rounds].append(Rally(shots))
        self._scored += 1
        self._progress(self)
        if not self.done:
            referee.start_rally(self.opponent, _BETWEEN_RALLIES_S)
        return self.done


def _rate(rallies: list[Rally]) -> tuple[int, int]:
    counted = _counted([rallies])
    return sum(s.returned for s in counted), len(counted)


def summary(results: list[list[Rally]]) -> dict:
    """SPEC's JSON of ``bench rally``."""
    rallies = [r for rallies in results for r in rallies]
    ok, n = _rate(rallies)
    by_shot = {}
    for kind, attempts in _by_kind(_counted(results)).items():
        successes = sum(s.returned for s in attempts)
        by_shot[kind] = {"attempts": len(attempts), "successes": successes, "success_rate": successes / len(attempts)}
    sets = []
    for set_rallies in results:
        set_ok, set_n = _rate(set_rallies)
        sets.append({"return_success_rate": set_ok / max(set_n, 1), "max_rally": max((r.length for r in set_rallies), default=0)})
    return {
        "return_success_rate": ok / max(n, 1),
        "max_rally": max((r.length for r in rallies), default=0),
        "mean_rally": sum(r.length for r in rallies) / max(len(rallies), 1),
        "by_shot": by_shot,
        "sets": sets,
    }


def reachable_by_shot(results: list[list[Rally]]) -> dict[str, dict[str, int]]:
    """Per shot type (and "all") of the counted shots: how many the robot could have reached at all
    and how many of those it returned. Not in SPEC's JSON; printed and plotted beside it, so that a
    rate reads against what was physically possible."""
    counted = _counted(results)
    groups = _by_kind(counted)
    if counted:
        groups["all"] = counted
    out = {}
    for kind, shots in groups.items():
        reach = [s for s in shots if s.reachable]
        out[kind] = {"attempts": len(shots), "reachable": len(reach), "successes_reachable": sum(s.returned for s in reach)}
    return out


def _counted(results: list[list[Rally]]) -> list[RallyShot]:
    """The opponent's shots that count: those landing in the robot's singles court."""
    return [s for rallies in results for r in rallies for s in r.shots if s.counted]


def _by_kind(shots: list[RallyShot]) -> dict[str, list[RallyShot]]:
    """``shots`` by shot type, in SHOT_TYPES order; a type never played is left out (it has no rate)."""
    groups = {kind: [s for s in shots if s.kind == kind] for kind in SHOT_TYPES}
    return {kind: group for kind, group in groups.items() if group}


def plot_rallies(results: list[list[Rally]], path: Path) -> None:
    """Rally lengths per set (top) and the return success rate per shot type (bottom)."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    doc = summary(results)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 7))
    start = 0
    for i, rallies in enumerate(results):
        xs = range(start + 1, start + len(rallies) + 1)
        rate = doc["sets"][i]["return_success_rate"]
        top.bar(xs, [r.length for r in rallies], width=0.9, label=f"set {i + 1}: return success {rate:.3f}, max rally {doc['sets'][i]['max_rally']}")
        start += len(rallies)
    top.set_xlabel("rally")
    top.set_ylabel("rally length (successful returns)")
    top.set_title(f"mean rally {doc['mean_rally']:.2f}, max rally {doc['max_rally']}", fontsize=10)
    top.legend(fontsize=8)
    kinds = list(doc["by_shot"])
    reach = reachable_by_shot(results)
    xs = np.arange(len(kinds))
    width = 0.4
    bars = bottom.bar(xs - width / 2, [doc["by_shot"][k]["success_rate"] for k in kinds], width, color="tab:green", label="of all")
    for bar, k in zip(bars, kinds):
        s = doc["by_shot"][k]
        bottom.annotate(f"{s['successes']}/{s['attempts']}", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                        ha="center", va="bottom", fontsize=7)
    among = [reach[k]["successes_reachable"] / reach[k]["reachable"] if reach[k]["reachable"] else 0.0 for k in kinds]
    bars = bottom.bar(xs + width / 2, among, width, color="tab:olive", label="of the reachable")
    for bar, k in zip(bars, kinds):
        r = reach[k]
        bottom.annotate(f"{r['successes_reachable']}/{r['reachable']}", (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                        ha="center", va="bottom", fontsize=7)
    bottom.set_xticks(xs, kinds)
    bottom.set_ylim(0.0, 1.3)
    bottom.set_ylabel("return success rate")
    bottom.legend(fontsize=8, loc="upper left", ncol=2)
    bottom.set_title(f"per shot type (shots landing in the robot's singles court); overall {doc['return_success_rate']:.3f}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_rallies(config: HamletConfig, bench: RallyBench) -> SimulatorRun:
    """The daemon on the simulator against the opponent until every set is played."""
    run = run_on_simulator(config, bench.start, bench.tick, _MAX_SIM_S_PER_RALLY * bench.sets * bench.rounds)
    if not bench.done:
        raise RuntimeError(f"the simulation stopped after {run.world.sim_seconds:.0f} s with rallies unfinished")
    return run
