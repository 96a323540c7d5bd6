"""The wristctl command line."""
from __future__ import annotations

import click

from . import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="wristctl")
def main() -> None:
    """Control stack for a tendon-driven soft continuum wrist (SMC after Sulaiman et al.)."""


if __name__ == "__main__":
    main()
