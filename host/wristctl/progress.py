"""Progress of long sweeps (compare, tune) on stderr: a bar on a terminal; elsewhere (a log, CI,
a pipe) lines, since a bar there prints its label once and nothing after it. Nothing when quiet
(the commands' --quiet); --json leaves it on, the JSON going to stdout."""
from __future__ import annotations

import contextlib
import sys
import time

import click


@contextlib.contextmanager
def runs_progress(total: int, label: str, quiet: bool = False):
    """Yields update(done, total); quiet shows nothing."""
    if quiet:
        yield lambda _done, _total: None
        return
    if sys.stderr.isatty():
        with click.progressbar(length=total, label=label, show_pos=True, show_eta=True, file=sys.stderr) as bar:
            def update(done, _total):
                bar.update(done - bar.pos)
            yield update
        return
    t0 = time.monotonic()
    shown = {"tenth": 0}

    def line(done, total_):
        tenth = done * 10 // max(1, total_)
        if tenth <= shown["tenth"]:
            return
        shown["tenth"] = tenth
        click.echo(f"{label}: {done}/{total_} runs, {time.monotonic() - t0:.0f} s", err=True)
    yield line


@contextlib.contextmanager
def generations_progress(total: int, done: int, quiet: bool = False):
    """PSO's progress: a bar on a terminal, else a line a generation with its best cost (none
    when quiet). Yields shown(state, evaluations)."""
    if quiet:
        yield lambda _st, _evals: None
        return
    if sys.stderr.isatty():
        with click.progressbar(length=total, label="pso", show_pos=True, file=sys.stderr,
                               item_show_func=lambda s: s) as bar:
            bar.update(min(done, total))
            yield lambda st, _evals: bar.update(1 if st.iteration > 0 else 0, f"best cost {st.gbest_f:.6g}")
        return

    def line(st, evals):
        if st.iteration > 0:
            click.echo(f"pso generation {st.iteration}/{total}: best cost {st.gbest_f:.6g}, {evals} evaluations", err=True)
    yield line
