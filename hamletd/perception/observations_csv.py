"""Reading `hamletd predict`'s input: OBS.csv with the header id,t,x,y,z (SPEC).

Each id is one trajectory, its rows in time order (rows of different ids may interleave). Every
defect is one InputError naming the file and the row (1-based line number, the header is line 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hamletd.core.errors import InputError
from hamletd.core.input_files import read_csv

COLUMNS = ("id", "t", "x", "y", "z")


@dataclass
class Trajectory:
    id: str
    t: list[float] = field(default_factory=list)  # s, in the file's own origin
    p: list[tuple[float, float, float]] = field(default_factory=list)
    first_line: int = 0


def read_observations(path: str | Path) -> list[Trajectory]:
    """The trajectories of the file in order of first appearance.

    Refused: values that cannot be a measurement (not finite, further than the input helper's
    bound from the court, time going back within an id). Noisy rows and outliers are the tracker's,
    and so is an id too short to fit: SPEC predicts each id on its own (null where it cannot).
    """
    table = read_csv(path, COLUMNS, f"must have {','.join(COLUMNS)}")
    path = table.path
    trajectories: dict[str, Trajectory] = {}
    for line, row in table.rows:
        name = table.text(row, "id")
        if not name:
            raise InputError(f"{path}: line {line}: id: empty")
        t = table.number(row, line, "t")
        x, y, z = (table.coordinate(row, line, c) for c in ("x", "y", "z"))
        traj = trajectories.get(name)
        if traj is None:
            traj = trajectories[name] = Trajectory(id=name, first_line=line)
        elif t < traj.t[-1]:
            raise InputError(f"{path}: line {line}: t: time goes backwards for id {name!r} ({t!r} after {traj.t[-1]!r})")
        traj.t.append(t)
        traj.p.append((x, y, z))
    if not trajectories:
        raise InputError(f"{path}: no observations after the header")
    return list(trajectories.values())
