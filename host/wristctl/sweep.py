"""A sweep is a list of independent simulated runs: run them on all local cores, or on a
Dask cluster (`scheduler="tcp://host:8786"`, needs the optional `dask[distributed]`)."""
from __future__ import annotations

import contextlib
import ctypes
import math
import os
import signal
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Callable, Sequence

from . import metrics
from .config import HOST_ONLY_CONTROLLERS, WristConfig
from .sim.plant import PlantOptions

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


@dataclass(frozen=True)
class Job:
    trajectory: str
    controller: str
    gains: dict = field(default_factory=dict)
    plant: PlantOptions = field(default_factory=PlantOptions)
    camera: str = "ideal"  # "ideal", "realistic", or a dict of camera settings for the firmware engine
    engine: str = "firmware"
    duration_s: float | None = None
    tag: str = ""


def run_job(cfg: WristConfig, job: Job) -> dict:
    """One run -> its metrics; a diverged or failed run gets infinite cost, never an exception."""
    from .cmd_sim import simulate

    engine = job.engine
    if job.controller in HOST_ONLY_CONTROLLERS:
        if job.camera != "ideal":
            # n/a by design, not a failure
            return {**{k: math.nan for k in metrics.KEYS}, "not_applicable": "host-only controller: no camera model",
                    "tag": job.tag}
        engine = "reference"
    camera = job.camera
    try:
        if isinstance(camera, dict):  # camera settings for the firmware engine's camera model
            from .sil import camera_model

            camera = camera_model("realistic", **camera)
        result = simulate(cfg, job.trajectory, job.controller, engine, dict(job.gains), job.plant,
                          job.duration_s, camera)
        m = metrics.compute(result.t, result.theta, result.ref, result.u)
        if not all(math.isfinite(m[k]) for k in ("rmse_rad", "chattering")):
            m["failed"] = "non-finite metrics"
    except (FloatingPointError, ArithmeticError, ValueError) as exc:
        m = {k: math.inf for k in metrics.KEYS}
        m["failed"] = str(exc)
    return {**m, "tag": job.tag}


def _init_worker(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the parent handles it
    _die_with_parent(parent_pid)


def _die_with_parent(parent_pid: int) -> None:
    """A parent killed outright (SIGKILL, the OOM killer) cannot stop its workers: left alone they live on
    idle and hold its stdout and stderr open, so a pipe from `wristctl tune` never ends."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)  # (Linux; elsewhere the call is missing or refused)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:  # it died before the call
        os._exit(1)


@contextlib.contextmanager
def _sigint_ignored():
    if threading.current_thread() is not threading.main_thread():  # (only the main thread sets handlers)
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's busy workers and wait for its manager thread: left running, the interpreter's
    exit joins it (concurrent.futures' atexit), where a Ctrl-C is a KeyboardInterrupt traceback."""
    # no public way to stop a ProcessPoolExecutor's busy workers before Python 3.14
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False)
    for proc in procs:
        proc.terminate()
    if manager is not None:
        manager.join(timeout=30)  # (bounded: Ctrl-C is ignored meanwhile; it ends once it sees the workers gone)


def _run_chunk(args) -> list[dict]:
    cfg, jobs = args
    return [run_job(cfg, j) for j in jobs]


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


class Sweeper:
    """Runs lists of jobs; keeps its process pool (or Dask client) between calls.

    `completed` counts the runs done so far (what an interrupted sweep got through)."""

    CONNECT_TIMEOUT_S = 10

    def __init__(self, cfg: WristConfig, workers: int | None = None, scheduler: str | None = None):
        self.cfg = cfg
        self.workers = workers or default_workers()
        self.scheduler = scheduler
        self.completed = 0
        self._pool = None
        self._client = None
        if scheduler:
            try:
                from dask.distributed import Client
            except ImportError:
                raise RuntimeError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
            if isinstance(scheduler, str):
                try:
                    self._client = Client(scheduler, timeout=self.CONNECT_TIMEOUT_S)
                except (OSError, TimeoutError, ValueError) as exc:
                    raise RuntimeError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
            else:
                self._client = scheduler

    def run(self, jobs: Sequence[Job], progress: Callable[[int, int], None] | None = None) -> list[dict]:
        """The jobs' results in their order; progress(done, total) after each run or chunk of runs
        (not on a Dask cluster: its gather returns all at once)."""
        jobs = list(jobs)
        if not jobs:
            return []
        tell = progress or (lambda done, total: None)
        if self._client is not None:
            futures = self._client.map(run_job, [self.cfg] * len(jobs), jobs, pure=False)
            try:
                out = self._client.gather(futures)
            except BaseException:
                self._client.cancel(futures)
                raise
            self.completed += len(out)
            return out
        if self.workers <= 1 or len(jobs) == 1:
            out = []
            for j in jobs:
                out.append(run_job(self.cfg, j))
                self.completed += 1
                tell(len(out), len(jobs))
            return out
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_init_worker,
                                             initargs=(os.getpid(),))
        n = max(1, math.ceil(len(jobs) / (self.workers * 4)))
        chunks = [(self.cfg, jobs[i:i + n]) for i in range(0, len(jobs), n)]
        # not pool.map: on Ctrl-C it cancels its futures, which Python 3.11's pool, once its workers are
        # terminated (close(abort=True)), fails to mark broken with a traceback from its thread
        futures = [self._pool.submit(_run_chunk, c) for c in chunks]
        size = {f: len(c[1]) for c, f in zip(chunks, futures)}
        try:
            done = 0
            for f in as_completed(futures):
                f.result()  # (a failed chunk raises here, at once)
                done += size[f]
                tell(done, len(jobs))
            return [r for f in futures for r in f.result()]
        finally:
            self.completed += sum(len(c[1]) for c, f in zip(chunks, futures) if f.done() and f.exception() is None)

    def close(self, abort: bool = False) -> None:
        """Shut the pool down; `abort` (an exception, Ctrl-C) stops the running jobs instead of waiting for them."""
        if self._pool is not None:
            if abort:
                with _sigint_ignored():  # (a second Ctrl-C would interrupt the stopping, with a traceback)
                    _stop_pool(self._pool)
            else:
                self._pool.shutdown()
            self._pool = None
        if self._client is not None and isinstance(self.scheduler, str):
            self._client.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.close(abort=exc_type is not None)
