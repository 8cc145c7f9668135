"""`hamletd zenoh certs --out DIR`: a CA, the daemon/operator/viewer certificates and their Zenoh configs."""

from __future__ import annotations

import argparse
from pathlib import Path

from hamletd.cli.common import add_config_argument


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("zenoh", help="Zenoh security")
    zsub = p.add_subparsers(dest="zenoh_command", metavar="ACTION", required=True, parser_class=type(p))
    certs = zsub.add_parser(
        "certs", help="write a CA, certificates for the daemon, operator and viewer, and their Zenoh configs "
        "(mutual TLS on tls/127.0.0.1:7447; ctl/* only from the operator)",
    )
    certs.add_argument("--out", required=True, metavar="DIR",
                       help="folder to write into (created if missing; an existing set is never replaced)")
    add_config_argument(certs)
    certs.set_defaults(handler=run_certs)


def run_certs(args: argparse.Namespace) -> int:
    from hamletd.cli.common import load_config_from_args
    from hamletd.telemetry.zenoh_certs import write_certs

    if "config" in args:
        load_config_from_args(args)  # the files do not depend on it, but a bad one given is still refused

    files = write_certs(Path(args.out))
    folder = files[0].parent
    print(f"{folder}: wrote {', '.join(f.name for f in files)}")
    print(f"daemon: [zenoh] config_file = \"{folder / 'zenoh-daemon.json5'}\"; "
          f"clients: zenoh.open(zenoh.Config.from_file(\"{folder / 'zenoh-operator.json5'}\"))")
    return 0
