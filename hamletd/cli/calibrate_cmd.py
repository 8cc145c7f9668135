"""`hamletd calibrate stereo ...` (SPEC) and `hamletd calibrate court ...` (court registration)."""

from __future__ import annotations

import argparse
import re

from hamletd.cli.common import add_config_argument, output_file, positive_float


def board_size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"expected COLSxROWS inner corners, e.g. 9x6, got {text!r}")
    cols, rows = int(match.group(1)), int(match.group(2))
    if cols < 2 or rows < 2:
        raise argparse.ArgumentTypeError(f"a board needs at least 2x2 inner corners, got {text!r}")
    return cols, rows


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="stereo calibration from chessboard images; court registration")
    csub = p.add_subparsers(dest="calibrate_command", metavar="ACTION", required=True, parser_class=type(p))
    stereo = csub.add_parser(
        "stereo",
        help="calibrate the stereo rig from chessboard image pairs",
        description="Finds the chessboard's inner corners (sub-pixel) in every left/right pair (sorted by "
        "name), calibrates each camera, then the pair, and writes FILE with a [stereo] table (K1, D1, "
        "K2, D2, R, T, image_size, rms_px). Pairs without the whole board in both images are skipped. "
        "Register the rig on the court afterwards (`hamletd calibrate court`).",
    )
    stereo.add_argument("--left", required=True, metavar="GLOB", help="left camera images, e.g. 'cal/left_*.png'")
    stereo.add_argument("--right", required=True, metavar="GLOB", help="right camera images, paired in sorted order")
    stereo.add_argument("--board", required=True, type=board_size, metavar="COLSxROWS", help="inner corners, e.g. 9x6")
    stereo.add_argument("--square", required=True, type=positive_float, metavar="M", help="square size in metres")
    stereo.add_argument("--out", type=output_file, required=True, metavar="FILE", help="rig file to write (TOML)")
    add_config_argument(stereo)
    stereo.set_defaults(handler=run_stereo)

    court = csub.add_parser(
        "court",
        help="register a calibrated rig on the court (writes its [court] table)",
        description="Solves the rig's pose in the court frame from the image positions of known court "
        "points: POINTS.csv has the header camera,point,u,v (camera: left or right; point: a name from "
        "--list-points, e.g. near_baseline:left_doubles or left_post_top; u,v: raw pixels) and may add "
        "x,y,z columns (world metres) for other landmarks. At least 4 points not on one line are needed "
        "in one camera; points in the other camera refine the fit. Writes the rig file with [court] "
        "(left camera pose X_left = R X_world + T, and the reprojection RMS).",
    )
    court.add_argument("--rig", metavar="FILE", help="stereo rig file (default: [cameras] calibration)")
    court.add_argument("--points", metavar="POINTS.csv", help="image positions of court points")
    court.add_argument("--out", type=output_file, metavar="FILE", help="where to write the registered rig (default: --rig, in place)")
    court.add_argument("--list-points", action="store_true", help="print the named court points and their world coordinates")
    add_config_argument(court)
    court.set_defaults(handler=run_court)


def run_stereo(args: argparse.Namespace) -> int:
    from calibration.chessboard import calibrate_stereo, image_pairs
    from hamletd.cli.common import load_config_from_args
    from hamletd.core.errors import InputError

    if "config" in args:
        load_config_from_args(args)  # the calibration does not read it, but a bad one given is still refused
    cols, rows = args.board
    pairs = image_pairs(args.left, args.right)
    print(f"calibrate stereo: {len(pairs)} image pairs, board {cols}x{rows}, squares {args.square} m")
    result = calibrate_stereo(pairs, cols, rows, args.square, report=lambda line: print(f"  {line}", flush=True))
    try:
        result.rig.save(args.out)
    except OSError as exc:
        raise InputError(f"{args.out}: cannot write: {exc.strerror}") from None
    baseline = float((result.rig.T ** 2).sum() ** 0.5)
    print(f"used {result.pairs_used} pairs, skipped {result.pairs_skipped}; RMS reprojection error: "
          f"left {result.rms_left_px:.3f} px, right {result.rms_right_px:.3f} px, stereo {result.rms_stereo_px:.3f} px; "
          f"baseline {baseline:.4f} m")
    print(f"wrote {args.out}; next: hamletd calibrate court --rig {args.out} --points POINTS.csv")
    return 0


def run_court(args: argparse.Namespace) -> int:
    from calibration.court_points import COURT_POINTS
    from calibration.court_registration import read_points_csv, register_court
    from calibration.rig_file import load_rig
    from hamletd.cli.common import load_config_from_args
    from hamletd.core.errors import InputError

    if args.list_points:
        for name, (x, y, z) in COURT_POINTS.items():
            print(f"{name:<34} {x:7.3f} {y:7.3f} {z:6.3f}")
        return 0
    if not args.points:
        raise InputError("calibrate court: --points POINTS.csv is required (or --list-points)")
    if args.rig:
        rig_path = args.rig
    else:
        config = load_config_from_args(args)
        rig_path = str(config.resolve_path(config.cameras.calibration))
    rig = load_rig(rig_path)
    points = read_points_csv(args.points)
    result = register_court(rig, points, report=lambda line: print(f"  {line}"))
    out = args.out or rig_path
    try:
        result.rig.save(out)
    except OSError as exc:
        raise InputError(f"{out}: cannot write: {exc.strerror}") from None
    left, right = result.rig.camera_centres_world()
    print(f"court registration: {len(points)} points, reprojection RMS {result.rms_px:.2f} px; "
          f"left camera at ({left[0]:.3f}, {left[1]:.3f}, {left[2]:.3f}) m, right at ({right[0]:.3f}, {right[1]:.3f}, {right[2]:.3f}) m")
    print(f"wrote {out}")
    return 0
