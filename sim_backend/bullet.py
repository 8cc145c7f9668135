"""pybullet, imported once without its banner.

pybullet's C module prints "pybullet build time: ..." to stderr as it loads. Left alone, every
command that touches the simulator would begin its stderr with that line, and a bad-input error
would no longer be the one line the CLI promises.
"""

from __future__ import annotations

import os
import sys
from types import ModuleType


def _import_without_banner() -> ModuleType:
    sys.stderr.flush()
    saved_stderr = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved_stderr, 2)
        os.close(saved_stderr)
    return pybullet


pybullet = _import_without_banner()
