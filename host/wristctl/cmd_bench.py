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


def _show(n: str, result: dict, as_json: bool) -> None:
    if as_json:
        from .runs import jsonable

        click.echo(json.dumps(jsonable(result), allow_nan=False))
        return
    click.echo(f"{n}:")
    figures = {k: v for k, v in result.items() if k != "bench"}
    width = max(map(len, figures), default=0)
    for k, v in figures.items():
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):  # (e.g. the step-rate levels)
            click.echo(f"  {k}:")
            for x in v:
                click.echo(f"    {_figure_text(x)}")
        else:
            click.echo(f"  {k:<{width}}  {_figure_text(v)}")


def _figure_text(v) -> str:
    """A float to 6 significant digits (the run-to-run spread is far wider; --json keeps every digit);
    a nested object as `key value, ...` (min 591, median 1269, max 1323), a list comma-separated."""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_figure_text(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return ", ".join(_figure_text(x) for x in v)
    return str(v)


def _examples(n: str) -> str:
    return (f"\b\nExamples:\n  wristctl bench {n}                # the figures, one a line\n"
            f"  wristctl bench {n} --json > bench-{n}.json")


def _bench_command(n: str) -> click.Command:
    @click.command(n, help=f"{BENCHES[n][2]}.", epilog=_examples(n))
    @click.option("--json", "as_json", is_flag=True, help="one JSON object on stdout")
    def cmd(as_json):
        click.echo(f"bench {n}: {BENCHES[n][2]} ...", err=True)
        _show(n, {"bench": n, **_run(n)}, as_json)

    return cmd


@click.group("bench", epilog="\b\nExamples:\n  wristctl bench sil --json\n  wristctl bench vision --frames 2000 --noise 2\n"
                              "  wristctl bench twins --json   # the AVR image against the virtual device\n"
                              "  wristctl bench all --json")
def bench():
    """Measure this machine: SIL speed, vision pipeline, AVR cycle budgets, link latency, and how
    the AVR image's runs compare with the virtual device's."""


for _n in BENCHES:
    if _n != "vision":
        bench.add_command(_bench_command(_n))


def _add_vision() -> None:
    from .vision.commands import bench_vision_cmd  # (its own options: frames, noise, blur, ...)

    bench.add_command(bench_vision_cmd, "vision")


_add_vision()


@bench.command("all", epilog="\b\nExamples:\n  wristctl bench all\n"
                             "  wristctl bench all --json > bench.jsonl   # one JSON object a line, a bench each")
@click.option("--json", "as_json", is_flag=True, help="one JSON object per bench on stdout")
def bench_all(as_json):
    """Every bench above, with its defaults (several minutes: avr and twins run the AVR image)."""
    for n in BENCHES:
        click.echo(f"bench {n}: {BENCHES[n][2]} ...", err=True)
        _show(n, {"bench": n, **_run(n)}, as_json)
