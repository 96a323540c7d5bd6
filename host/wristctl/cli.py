"""The wristctl command line: the group and the registration of each command module."""
from __future__ import annotations

import click

from . import __version__
from .cli_types import Terminated, exit_interrupted
from .cmd_bench import bench
from .cmd_compare import compare
from .cmd_device import estop, hello, run
from .cmd_params import params
from .cmd_ports import ports
from .cmd_report import report
from .cmd_sim import sim
from .cmd_tune import tune
from .firmware.commands import firmware
from .flash import flash
from .pil import PilError
from .sil import NativeLibraryError
from .vdev import vdev
from .vision.commands import camera, markers, track


class WristctlGroup(click.Group):
    """The main group: Ctrl-C in any command exits 130 with one line, as the shell's convention
    (128 + SIGINT) and as run, compare and tune say what they kept; click's own is "Aborted!", exit 1.
    A native library or AVR toolchain that is missing is one line too, from whichever command
    needed it (hello, run, bench, ...), not a traceback."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except (NativeLibraryError, PilError) as exc:
            raise click.ClickException(str(exc)) from None
        except KeyboardInterrupt as exc:
            _interrupted(ctx, exc)
        except click.Abort as exc:
            if isinstance(exc.__context__, KeyboardInterrupt):  # (a prompt's Ctrl-C: click makes it an Abort)
                _interrupted(ctx, exc.__context__)
            raise


def _interrupted(ctx, exc: KeyboardInterrupt) -> None:
    how = " by SIGTERM" if isinstance(exc, Terminated) else ""
    exit_interrupted(f"\nwristctl {ctx.invoked_subcommand}: interrupted{how}", exc)


@click.group(cls=WristctlGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="wristctl")
def main() -> None:
    """Control stack for a tendon-driven soft continuum wrist (SMC after Sulaiman et al.).

    \b
    Start with:
      wristctl sim                         simulate the paper's benchmark (ulnar-30) and report
      wristctl run --port sim              the same over the serial protocol, on the virtual device
      wristctl compare                     every controller, nominal and disturbed (Table 2 layout)
      wristctl COMMAND --help              every option, with examples

    \b
    Environment:
      WRISTCTL_PORT   the default --port of run, hello, params and estop (unset: sim,
                      which estop refuses); e.g. export WRISTCTL_PORT=/dev/ttyACM0
    """


main.add_command(sim)
main.add_command(tune)
main.add_command(compare)
main.add_command(bench)
main.add_command(report)
main.add_command(firmware)
main.add_command(flash)
for _cmd in (run, hello, params, estop, ports, vdev):
    main.add_command(_cmd)
main.add_command(track)
main.add_command(camera)
main.add_command(markers)


if __name__ == "__main__":
    main()
