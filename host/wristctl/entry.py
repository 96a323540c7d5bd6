"""The console script's entry point: the command line's imports (numpy, scipy, the native
engine: about 0.3 s) under a Ctrl-C guard, so an early Ctrl-C exits quietly like a late one."""
from __future__ import annotations

import sys


def main() -> None:
    try:
        from .cli import main as cli_main
    except KeyboardInterrupt:
        sys.stderr.write("wristctl: interrupted while starting: nothing was done\n")
        sys.exit(130)
    cli_main()
