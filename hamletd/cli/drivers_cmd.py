"""`hamletd drivers scan | jog | emulate`: bring-up of the CAN motors.

* scan: which configured motors answer, with their state (SPEC; JSON with --json).
* jog JOINT VEL --duration S: move one arm joint slowly; refuses without --yes-i-am-clear.
* emulate: emulated motors for every configured device on the given bus, until stopped, so that
  scan, jog and the daemon can be tried without hardware (udp_multicast reaches other processes).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hamletd.cli.common import add_config_argument, output_file, positive_float

CONFIRM_FLAG = "--yes-i-am-clear"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("drivers", help="CAN motor bring-up: scan, jog, emulate")
    dsub = p.add_subparsers(dest="drivers_command", metavar="ACTION", required=True, parser_class=type(p))

    scan = dsub.add_parser("scan", help="list the configured motors that answer, with their state")
    _bus_arguments(scan)
    scan.add_argument("--timeout", type=positive_float, default=1.0, metavar="S", help="listen this long at most (default 1 s)")
    scan.add_argument("--json", type=output_file, metavar="FILE", help="write the SPEC JSON here")
    add_config_argument(scan)
    scan.set_defaults(handler=run_scan)

    jog = dsub.add_parser("jog", help="move one arm joint slowly (needs " + CONFIRM_FLAG + ")")
    jog.add_argument("joint", metavar="JOINT", help="joint index 0-4 or name (arm_yaw, ...)")
    jog.add_argument("velocity", type=float, metavar="VEL", help="joint velocity, rad/s (at most [drivers.arm] jog_max_velocity_radps)")
    jog.add_argument("--duration", type=positive_float, required=True, metavar="S", help="seconds of motion")
    jog.add_argument(CONFIRM_FLAG, dest="confirmed", action="store_true", help="confirm that the arm's workspace is clear")
    _bus_arguments(jog)
    add_config_argument(jog)
    jog.set_defaults(handler=run_jog)

    emulate = dsub.add_parser("emulate", help="emulate every configured motor on the bus until stopped")
    _bus_arguments(emulate)
    emulate.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    add_config_argument(emulate)
    emulate.set_defaults(handler=run_emulate)


def _bus_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--interface", metavar="I", help="python-can interface (default: [drivers] interface)")
    p.add_argument("--arm-channel", metavar="C", help="arm bus (default: [drivers] arm_channel)")
    p.add_argument("--chassis-channel", metavar="C", help="chassis bus (default: [drivers] chassis_channel)")


def _config(args: argparse.Namespace):
    from hamletd.cli.common import load_config_from_args

    config = load_config_from_args(args)
    overrides = {
        key: value
        for key, value in (("interface", args.interface), ("arm_channel", args.arm_channel), ("chassis_channel", args.chassis_channel))
        if value is not None
    }
    return config.with_overrides(drivers=overrides) if overrides else config


def run_scan(args: argparse.Namespace) -> int:
    from drivers.can_channel import channels_for
    from drivers.chassis.odrive_cansimple import axis_state_name
    from drivers.chassis.odrive_errors import describe_axis_error
    from drivers.scan import scan
    from hamletd.core.clock import MonotonicClock, seconds_to_ns
    from hamletd.core.robot_model import JOINT_NAMES

    config = _config(args)
    drivers = config.drivers
    clock = MonotonicClock()
    arm_channel, chassis_channel = channels_for(drivers, clock)
    wheels = config.chassis.active.wheels
    report = scan(drivers, wheels, arm_channel, chassis_channel, clock, seconds_to_ns(args.timeout))

    answered_arm = {a.joint: a for a in report.arm}
    print(f"arm on CAN {arm_channel.name}:")
    for i, joint in enumerate(drivers.arm.joints):
        a = answered_arm.get(i)
        label = f"  joint {i} {JOINT_NAMES[i]:<15} CAN id {joint.can_id:<4}"
        if a is None:
            print(f"{label} no reply")
        else:
            status = f"  {a.status}" if a.status else ""
            print(f"{label} q {a.position:+8.3f} rad  qd {a.velocity:+8.3f} rad/s  tau {a.torque:+7.2f} N m{status}")
    answered_nodes = {c.node: c for c in report.chassis}
    print(f"chassis on CAN {chassis_channel.name}:")
    for i, wheel in enumerate(wheels):
        c = answered_nodes.get(wheel.node)
        label = f"  wheel {i} node {wheel.node:<3}"
        if c is None:
            print(f"{label} no heartbeat")
        else:
            errors = describe_axis_error(c.axis_error, drivers.chassis.odrive_firmware)
            print(f"{label} {axis_state_name(c.axis_state):<22} axis errors: {errors}")
    print(f"{len(report.arm)}/{len(drivers.arm.joints)} arm motors and "
          f"{len(report.chassis)}/{len(wheels)} wheel nodes answered")
    for channel in {id(c): c for c in (arm_channel, chassis_channel)}.values():
        stats = channel.stats
        if stats.error_frames or stats.bad_frames or stats.tx_errors:
            print(f"CAN {channel.name}: {stats.error_frames} error frames, {stats.bad_frames} refused frames, {stats.tx_errors} send errors")
    if args.json:
        _write_json(Path(args.json), report.to_json())
    return 0


def run_jog(args: argparse.Namespace) -> int:
    from drivers.arm.mit_arm import MitArm
    from drivers.can_channel import channels_for
    from drivers.jog import jog
    from hamletd.core.clock import MonotonicClock, seconds_to_ns
    from hamletd.core.errors import InputError
    from hamletd.core.executive import RealtimePacer
    from hamletd.core.robot_model import JOINT_NAMES, arm_limits

    config = _config(args)
    joint = _joint_index(args.joint, JOINT_NAMES)
    limit = config.drivers.arm.jog_max_velocity_radps
    if not abs(args.velocity) <= limit:
        raise InputError(f"VEL: {args.velocity} rad/s is faster than drivers.arm.jog_max_velocity_radps = {limit}")
    if not args.confirmed:
        raise InputError(f"refusing to move joint {joint} ({JOINT_NAMES[joint]}) without {CONFIRM_FLAG}: "
                         "make sure nothing and nobody is within the arm's reach")
    clock = MonotonicClock()
    arm_channel, _ = channels_for(config.drivers, clock)
    arm = MitArm(config.drivers.arm, arm_channel, clock, limits=arm_limits(config.resolve_path(config.arm.urdf)))
    arm.configure()
    try:
        arm.activate()
        result = jog(arm, RealtimePacer(clock, config.loops.spin_us * 1000), joint, args.velocity,
                     seconds_to_ns(args.duration), config.loops.control_hz)
    finally:
        arm.deactivate()
        arm.close()
    print(f"joint {joint} ({JOINT_NAMES[joint]}): {result.start_q:+.3f} -> {result.end_q:+.3f} rad "
          f"in {result.ticks} ticks at {config.loops.control_hz:g} Hz"
          + (f" ({result.skipped} releases skipped by late ticks)" if result.skipped else ""))
    if result.fault is not None:
        sys.stderr.write(f"hamletd: jog stopped on fault: {result.fault}\n")
        return 1
    return 0


def run_emulate(args: argparse.Namespace) -> int:
    import signal
    import threading

    from drivers.emulators.fleet import emulate_robot
    from hamletd.core.clock import MonotonicClock

    config = _config(args)
    drivers = config.drivers
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with emulate_robot(drivers, config.chassis.active.wheels, MonotonicClock()) as robot:
        print(f"emulating {len(robot.motors)} MIT motors (CAN ids {', '.join(str(m.can_id) for m in robot.motors)}) "
              f"on {drivers.interface} {drivers.arm_channel} and {len(robot.nodes)} ODrive nodes "
              f"({', '.join(str(n.node) for n in robot.nodes)}) on {drivers.interface} {drivers.chassis_channel}",
              flush=True)
        try:
            stop.wait(args.duration)
        except KeyboardInterrupt:
            pass
    return 0


def _joint_index(text: str, names: tuple[str, ...]) -> int:
    from hamletd.core.errors import InputError

    if text in names:
        return names.index(text)
    try:
        index = int(text)
    except ValueError:
        index = -1
    if not 0 <= index < len(names):
        raise InputError(f"JOINT: {text!r} is not a joint index 0-{len(names) - 1} or one of {', '.join(names)}")
    return index


def _write_json(path: Path, payload: dict) -> None:
    from hamletd.core.errors import InputError

    try:
        path.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot write: {exc.strerror}") from None
