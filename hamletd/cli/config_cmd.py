"""`hamletd config check [FILE]` and `hamletd config show`."""

from __future__ import annotations

import argparse
import sys

from hamletd.cli.common import add_config_argument


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("config", help="check or show the configuration")
    csub = p.add_subparsers(dest="config_command", metavar="ACTION", required=True, parser_class=type(p))
    check = csub.add_parser("check", help="validate a config file completely (exit 2 naming the field at fault)")
    check.add_argument("file", nargs="?", help="config file (default: --config, ./hamletd.toml, packaged)")
    add_config_argument(check)
    check.set_defaults(handler=run_check)
    show = csub.add_parser("show", help="print the effective config as TOML")
    add_config_argument(show)
    show.set_defaults(handler=run_show)


def run_check(args: argparse.Namespace) -> int:
    from hamletd.config import default_config_path, load_config

    path = args.file or getattr(args, "config", None) or default_config_path()
    config = load_config(path)
    _check_referenced_files(config, str(path))
    print(f"{path}: ok")
    return 0


def _check_referenced_files(config, label: str) -> None:
    """Files the config names must exist and parse, so a typo is caught before the robot starts."""
    from calibration.rig_file import load_rig
    from hamletd.errors import ConfigError
    from hamletd.robot_model import arm_limits
    from sim_backend.scenarios import load_scenarios

    rig_path = config.resolve_path(config.cameras.calibration)
    if not rig_path.is_file():
        raise ConfigError(f"{label}: cameras.calibration: no such file: {rig_path}")
    load_rig(rig_path)
    urdf = config.resolve_path(config.arm.urdf)
    if not urdf.is_file():
        raise ConfigError(f"{label}: arm.urdf: no such file: {urdf}")
    arm_limits(urdf)
    scenarios = config.resolve_path(config.sim.scenarios)
    if not scenarios.is_file():
        raise ConfigError(f"{label}: sim.scenarios: no such file: {scenarios}")
    load_scenarios(scenarios)
    if config.arm.strategy == "learned":  # the model is loaded (and its shapes checked) only then
        from hamletd.control.policy_runtime import ArmPolicyRuntime

        pc = config.policy
        ArmPolicyRuntime(config.resolve_path(pc.model), pc.history, pc.intra_op_threads, warmup_runs=1)


def run_show(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.config import dump_toml

    sys.stdout.write(dump_toml(load_config_from_args(args)))
    return 0
