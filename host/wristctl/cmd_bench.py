"""`wristctl bench NAME`: the product's benchmarks; each prints one JSON object with --json.

Figures in the README come from these commands, never from timed assertions in tests.
"""
from __future__ import annotations

import importlib
import json

import click

# name -> (module, function, what it measures)
BENCHES = {
    "sil": ("wristctl.sil", "bench_sil", "lockstep SIL: simulated seconds per wall second, one core, one axis, 1 kHz"),
    "vision": ("wristctl.vision.bench", "bench_vision", "ArUco pipeline at 640x480 on one core: fps, latency, angle error"),
    "avr": ("wristctl.pil", "bench_avr", "cycle-exact budgets of the AVR image in simavr"),
    "link": ("wristctl.link.bench", "bench_link", "ping round trip through the virtual device, frame overheads"),
    "twins": ("wristctl.twins_bench", "bench_twins",
              "wristctl run on --port sim and --port pil, several runs of three trajectories (minutes)"),
}


def _run(name: str) -> dict:
    module, func, _ = BENCHES[name]
    try:
        fn = getattr(importlib.import_module(module), func)
    except (ImportError, AttributeError) as exc:
        raise click.ClickException(f"bench {name} is not available in this build: {exc}") from None
    return fn()


@click.command("bench", epilog="\b\nExamples:\n  wristctl bench sil --json\n  wristctl bench vision\n  wristctl bench twins --json   # the AVR image against the virtual device\n  wristctl bench all --json")
@click.argument("name", type=click.Choice([*BENCHES, "all"]))
@click.option("--json", "as_json", is_flag=True, help="one JSON object (per bench) on stdout")
def bench(name, as_json):
    """Measure this machine: SIL speed, vision pipeline, AVR cycle budgets, link latency, and how
    the AVR image's runs compare with the virtual device's."""
    names = list(BENCHES) if name == "all" else [name]
    for n in names:
        click.echo(f"bench {n}: {BENCHES[n][2]} ...", err=True)
        result = {"bench": n, **_run(n)}
        if as_json:
            click.echo(json.dumps(result))
        else:
            click.echo(f"{n}:")
            for k, v in result.items():
                if k != "bench":
                    click.echo(f"  {k:<32} {v}")
