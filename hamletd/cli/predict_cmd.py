"""`hamletd predict --in OBS.csv [--hit-height M] [--json FILE]`: offline trajectory prediction (SPEC)."""

from __future__ import annotations

import argparse

from hamletd.cli.common import add_config_argument, output_file, positive_float


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "predict",
        help="predict landing and hit point of recorded trajectories (OBS.csv: id,t,x,y,z)",
        description="Runs the daemon's tracker and drag-fit predictor over each trajectory of OBS.csv "
        "(header id,t,x,y,z; t in seconds, any origin; x,y,z world-frame metres, in time order) and "
        "prints, per id, the fitted aerodynamic length, the first floor contact and the first "
        "descending pass of the hit height on the robot's half (x < 0).",
    )
    p.add_argument("--in", dest="input", required=True, metavar="OBS.csv", help="observations")
    p.add_argument("--hit-height", type=positive_float, metavar="M", help="hit height (default: [planner] H_b)")
    p.add_argument("--json", type=output_file, metavar="FILE", help="also write the predictions as JSON")
    add_config_argument(p)
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys
    from pathlib import Path

    from calibration.rig_file import load_rig
    from hamletd.cli.common import load_config_from_args
    from hamletd.core.errors import InputError
    from hamletd.perception.observations_csv import read_observations
    from hamletd.perception.offline_prediction import predict_trajectory

    config = load_config_from_args(args)
    rig = load_rig(config.resolve_path(config.cameras.calibration))
    hit_height = args.hit_height if args.hit_height is not None else config.planner.H_b
    trajectories = read_observations(args.input)
    least = config.perception.min_fit_observations
    for traj in trajectories:
        if len(traj.t) < least:
            print(f"hamletd: note: {args.input}: line {traj.first_line}: id {traj.id!r}: {len(traj.t)} rows, fewer than the "
                  f"{least} a fit needs: no prediction (landing and hit null)", file=sys.stderr)
    predictions = [predict_trajectory(traj, config, rig, hit_height) for traj in trajectories]
    print(f"{'id':<16} {'L (m)':>6}  {'landing t, x, y':<26}  hit at z = {hit_height:.2f} m: t, x, y")
    for pr in predictions:
        landing = "-" if pr.landing is None else "{:8.3f} {:7.3f} {:7.3f}".format(*pr.landing)
        hit = "-" if pr.hit is None else "{:8.3f} {:7.3f} {:7.3f}".format(*pr.hit[:3])
        print(f"{pr.id:<16} {pr.aero_length_m:6.2f}  {landing:<26}  {hit}")
    if args.json:
        try:
            Path(args.json).write_text(json.dumps({"predictions": [p.to_json() for p in predictions]}, indent=2) + "\n")
        except OSError as exc:
            raise InputError(f"{args.json}: cannot write: {exc.strerror}") from None
    return 0
