"""Processor-in-the-loop: the real AVR image in simavr (sim/pil/harness.c), driven from Python.

    elf = build_avr()                 # make -f firmware/avr/Makefile (if anything changed)
    with start_pil(elf) as pil:       # spawns build/pil/wristctl-pil, reads its pty path
        serial.Serial(pil.port)       # talk to the firmware like to a board (pil.pty: the same)
        pil.pose_socket               # the plant's true pose, the virtual device's side channel
        pil.pattern(1)                # run a built-in step pattern (PK0..PK5 of the Mega)
        print(pil.summary())          # cycle-exact figures so far
    bench_avr()                       # the budgets of issue 5 as one dict (wristctl bench avr)

`--port pil` (wristctl.link.transport) calls start_pil() and uses .port, .pose_socket, .close().
The harness moves the C++ plant of sim/ (the given wrist config, by default the shipped one; no
payload) with every STEP edge the firmware emits and serves its true pose exactly like `wristctl vdev`.

The harness prints JSON lines on stdout (ready first, summary last) and takes commands on
stdin ("pattern N L", "summary", "quit"); all figures are in CPU cycles at 16 MHz, measured
in the simulation, never in wall time.
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import select
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
BUILD = REPO / "build"
AVR_ELF = BUILD / "avr" / "wristctl.elf"
AVR_HEX = BUILD / "avr" / "wristctl.hex"
PIL_EXE = BUILD / "pil" / "wristctl-pil"
F_CPU = 16_000_000
POSE_DIR_PREFIX = "wristctl-pil-"  # (the harness's --pose-socket auto folder, in $TMPDIR)


class PilError(RuntimeError):
    """The AVR toolchain, the harness or the simulated firmware failed."""


def _make(makefile: str, what: str) -> str:
    if shutil.which("make") is None:
        raise PilError(f"building {what} needs make, which is not on PATH (Debian: make)")
    r = subprocess.run(["make", "-s", "-f", str(REPO / makefile)], cwd=REPO, capture_output=True, text=True)
    if r.returncode:
        raise PilError(f"building {what} failed: {make_error(r.stdout + r.stderr)} (all of its output: "
                       f"make -f {makefile})")
    return r.stdout + r.stderr


_ERROR_LINE = re.compile(r"error|no such file|not found|cannot|undefined reference", re.I)
_MAKE_TRAILER = re.compile(r"^make(\[\d+\])?: \*\*\* ")  # (make's own "*** [target] Error 1": the cause came first)


def make_error(output: str) -> str:
    """The line of a failed build's output that says why: its first error, else the last line
    before make's own trailer."""
    lines = [ln.strip() for ln in output.splitlines() if ln.strip()]
    said = [ln for ln in lines if not _MAKE_TRAILER.match(ln)]
    causes = [ln for ln in said if _ERROR_LINE.search(ln)]
    return causes[0] if causes else (said or lines or ["no output"])[-1]


def build_avr() -> Path:
    """Builds build/avr/wristctl.elf and .hex with avr-g++ (incremental); returns the ELF."""
    if shutil.which("avr-g++") is None:
        raise PilError("avr-g++ not found (Debian: gcc-avr avr-libc binutils-avr)")
    _make("firmware/avr/Makefile", "the AVR image")
    return AVR_ELF


def build_pil() -> Path:
    """Builds build/pil/wristctl-pil against the static simavr libraries; returns the path."""
    _make("sim/pil/Makefile", "the PIL harness")
    return PIL_EXE


def _avr_tool(tool: str, *args: str, elf: Path | str) -> str:
    """The output of binutils-avr's `tool` on `elf`; a damaged or missing image is one PilError line
    (the harness would run it anyway: simavr loads a truncated ELF, and its firmware crashes)."""
    if shutil.which(tool) is None:
        raise PilError(f"{tool} not found (Debian: binutils-avr)")
    r = subprocess.run([tool, *args, str(elf)], capture_output=True, text=True)
    if r.returncode:
        why = make_error(r.stderr).replace(f"{tool}: ", "").replace(f"{elf}: ", "")
        raise PilError(f"the AVR image {elf} cannot be read: {why}" +
                       ("; rebuild it: rm -r build/avr, then make avr" if Path(elf) == AVR_ELF else ""))
    return r.stdout


def avr_size(elf: Path | str = AVR_ELF) -> dict[str, int]:
    """Flash and static RAM of an ELF, from avr-size -A."""
    out = _avr_tool("avr-size", "-A", elf=elf)
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\.(\w+)\s+(\d+)", out, re.M)}
    flash = sec.get("text", 0) + sec.get("data", 0)
    ram = sec.get("data", 0) + sec.get("bss", 0) + sec.get("noinit", 0)
    return {"flash_bytes": flash, "ram_static_bytes": ram, "flash_total": 253952, "ram_total": 8192}


def plant_args(cfg=None, plant_options=None) -> list[str]:
    """--plant/--steps-per-m of the harness: the C plant of `cfg` exactly as the SIL and vdev build it."""
    from . import sil
    from .config import load_config

    cfg = cfg if hasattr(cfg, "actuation") else load_config(cfg)
    p = sil.plant_struct(cfg, plant_options)
    vals = [p.m, p.c, p.k, p.fc, p.ws, p.r, p.L, p.n, p.kt, p.pre, p.payload, *p.grav, *p.cos_a, *p.sin_a]
    return ["--plant", ",".join(repr(float(v)) for v in vals), "--steps-per-m", repr(float(cfg.actuation.steps_per_m))]


# Functions the harness times by program counter (demangled-name prefix -> JSON key), in order
# of priority: the harness times at most MEASURE_MAX (16) of them, and functions inlined in this
# build have no symbol (they are then part of their caller's figure).
# (smc_law: the default law's steps for one axis, smc_law_axis, called by smc_law2 for each axis of
# the tick (the entry check and the register saves once a tick, in smc_law2's figure) and by smc_law.)
MEASURED = {"wrist::Controller::tick(": "controller_tick", "wrist::smc_law_axis(": "smc_law",
            "wrist::smc_law2_asm(": "smc_law2", "wrist::Device::tick(": "device_tick",
            "wrist::StepPlanner::plan_moving(": "plan_moving",
            "wrist::Device::encode_telemetry(": "telemetry", "wrist::act_steps(": "act_steps",
            "wrist::Controller::est_tick(": "est_tick",
            "wrist::tendon_dl21(": "tendon_dl", "wrist::smc_paper_law(": "smc_paper",
            "wrist::Device::reference_at(": "reference_at", "wrist::Device::on_feedback(": "on_feedback",
            "wrist::encode_frame(": "encode_frame", "wrist::Device::on_frame(": "on_frame",
            "wrist::Device::rx_bytes(": "rx_bytes", "board::steps_queue(": "steps_queue",
            "wrist::pid_law(": "pid_law", "wrist::udiv_q16(": "udiv_q16",
            "wrist::Device::queue_telemetry(": "telemetry_queue", "wrist::FrameParser::feed(": "frame_feed"}
MEASURE_MAX = 16


def function_addresses(elf: Path | str = AVR_ELF) -> dict[str, int]:
    """Byte addresses of the MEASURED functions in `elf` (avr-nm)."""
    out: dict[str, int] = {}
    for ln in _avr_tool("avr-nm", "-C", elf=elf).splitlines():
        parts = ln.split(" ", 2)
        if len(parts) == 3 and parts[1] in ("T", "t", "W", "w"):
            for prefix, key in MEASURED.items():
                if parts[2].startswith(prefix) and key not in out:
                    out[key] = int(parts[0], 16)
    return out


def measure_args(elf: Path | str) -> list[str]:
    found = function_addresses(elf)
    keys = [k for k in MEASURED.values() if k in found][:MEASURE_MAX]
    args: list[str] = []
    for key in keys:
        args += ["--measure", f"{key}={found[key]:#x}"]
    return args


class PilProcess:
    """A running harness: .port (= .pty) is the firmware's USART0, .pose_socket the plant's true
    pose (or None), .pid the harness's process id."""

    def __init__(self, args: list[str], timeout: float = 20.0):
        self._tmpdir: str | None = None
        # Its own session: a Ctrl-C at the terminal reaches only the host, which still needs the
        # firmware to bring the wrist to its safe state. stdin is the lifeline: the harness stops
        # when this process ends, however it ends.
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, cwd=REPO, start_new_session=True)
        self._buf = b""
        self.final: dict[str, Any] | None = None
        try:
            ready = self._read_event(("ready",), timeout)
        except BaseException:  # (a Ctrl-C while it starts: no harness left behind for a caller that goes on)
            self._abandon()
            raise
        if ready is None:
            err = self._stderr_tail()
            self._abandon()
            raise PilError(f"the PIL harness did not start: {err.strip() or 'it printed nothing'}")
        self.pty: str = ready["pty"]
        self.port: str = self.pty
        self.pid: int = int(ready["pid"])
        self.pose_socket: str | None = ready.get("pose_socket")
        if self.pose_socket and Path(self.pose_socket).parent.name.startswith(POSE_DIR_PREFIX):
            # its own folder (--pose-socket auto): the harness removes it when it ends, this process
            # when the harness could not (killed)
            self._tmpdir = str(Path(self.pose_socket).parent)
        self.info: dict[str, Any] = {**ready, "board": "avr-mega2560 (simavr)", "port": self.pty}

    # -- JSON lines from the harness --
    def _readline(self, deadline: float) -> bytes | None:
        fd = self.proc.stdout.fileno()
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            r, _, _ = select.select([fd], [], [], left)
            if not r:
                return None
            chunk = os.read(fd, 65536)
            if not chunk:
                return None
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line

    def _read_event(self, events: tuple[str, ...], timeout: float) -> dict[str, Any] | None:
        deadline = time.monotonic() + timeout
        while True:
            line = self._readline(deadline)
            if line is None:
                return None
            try:
                ev = json.loads(line)
            except json.JSONDecodeError:
                continue
            if ev.get("event") == "final":
                self.final = ev
            if ev.get("event") in events:
                return ev

    def _stderr_tail(self) -> str:
        try:
            r, _, _ = select.select([self.proc.stderr.fileno()], [], [], 0.2)
            return os.read(self.proc.stderr.fileno(), 4096).decode(errors="replace") if r else ""
        except (OSError, ValueError):
            return ""

    def _send(self, line: str) -> None:
        if self.proc.poll() is not None:
            raise PilError("the PIL harness has exited")
        self.proc.stdin.write((line + "\n").encode())
        self.proc.stdin.flush()

    # -- control --
    def pattern(self, number: int, level: int = 0) -> None:
        """Selects a built-in step pattern (0 = none) as if PK0..PK5 were grounded."""
        self._send(f"pattern {int(number)} {int(level)}")

    def summary(self, timeout: float = 20.0) -> dict[str, Any]:
        """The harness's figures so far (cycle counts, steps, timing, RAM)."""
        self._send("summary")
        ev = self._read_event(("summary", "final"), timeout)
        if ev is None:
            raise PilError("no summary from the PIL harness")
        return ev

    def close(self, timeout: float = 20.0) -> dict[str, Any] | None:
        """Stops the simulation cleanly; returns the final summary."""
        if self.proc.poll() is None:
            try:
                self._send("quit")
                self.proc.stdin.close()
            except (PilError, OSError):
                pass
            if self.final is None:
                self._read_event(("final",), timeout)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        else:
            if self.final is None:
                self._read_event(("final",), 1.0)
        self._release()
        return self.final

    stop = close

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()  # this process only (by its own handle)
            self.proc.wait(timeout=10)
        self._release()

    def _abandon(self) -> None:
        """Stops a harness that has not said ready: its stdin closed (it then removes its pose
        socket's folder, whose name this process does not know yet), killed if it does not end."""
        try:
            self.proc.stdin.close()
            self.proc.wait(timeout=2.0)
        except (OSError, subprocess.TimeoutExpired):
            pass
        self.kill()

    def _release(self) -> None:
        """The pipes, and the pose socket's folder should the harness have died without removing it."""
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                f.close()
            except (OSError, ValueError):
                pass
        if self._tmpdir:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self) -> "PilProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _harness_args(elf: Path | str | None, *, ms: float | None, pattern: int, level: int,
                  realtime: bool, log: Path | str | None, stdin: bool, plant: bool = True,
                  pose_socket: str | None = None, measure: bool = True,
                  no_overrun_fault: bool = False, config=None) -> list[str]:
    exe = PIL_EXE if PIL_EXE.exists() else build_pil()
    elf = elf or build_avr()
    args = [str(exe)]
    if plant:
        args += plant_args(config)
    if pose_socket:
        args += ["--pose-socket", pose_socket]
    if measure:
        args += measure_args(elf)
    if no_overrun_fault:
        args.append("--bench-no-overrun-fault")
    if ms:
        args += ["--ms", str(ms)]
    if realtime:
        args.append("--realtime")
    if pattern:
        args += ["--pattern", str(pattern), "--level", str(level)]
    if log:
        args += ["--log", str(log)]
    if not stdin:
        args.append("--no-stdin")
    args.append(str(elf))
    return args


def start_pil(elf: Path | str | None = None, *, pattern: int = 0, level: int = 0, realtime: bool = True,
              ms: float | None = None, log: Path | str | None = None, pose: bool = True,
              no_overrun_fault: bool = False, config=None) -> PilProcess:
    """Starts the PIL twin on `elf` (default: the built image) and returns once its pty exists.

    realtime=True paces the simulated clock to wall time (for a host talking to it);
    realtime=False runs as fast as the simulator can. pose=True serves the plant's true pose on
    a Unix socket in a temporary folder of the harness's own (.pose_socket), removed when the
    harness ends, however this process ends. no_overrun_fault
    (benches only) grounds PK6: tick overruns are traced but not latched as a fault. config: the
    wrist (a WristConfig, a file or a shipped name; None: the shipped default) whose plant the harness
    moves: the one the image's tables were generated from (`wristctl run --port pil --config`)."""
    if elf is None:
        elf = build_avr()
        build_pil()
    return PilProcess(_harness_args(elf, ms=ms, pattern=pattern, level=level, realtime=realtime,
                                    log=log, stdin=True, pose_socket="auto" if pose else None,
                                    no_overrun_fault=no_overrun_fault, config=config))


def run_pil(ms: float, *, elf: Path | str | None = None, pattern: int = 0, level: int = 0,
            log: Path | str | None = None, timeout: float = 300.0) -> dict[str, Any]:
    """Runs the firmware for `ms` simulated milliseconds at full speed; the final summary."""
    args = _harness_args(elf, ms=ms, pattern=pattern, level=level, realtime=False, log=log, stdin=False)
    r = subprocess.run(args, capture_output=True, timeout=timeout, cwd=REPO)
    for line in reversed(r.stdout.decode().splitlines()):
        try:
            ev = json.loads(line)
        except json.JSONDecodeError:
            continue
        if ev.get("event") == "final":
            if r.returncode:
                raise PilError(f"the firmware crashed in the PIL twin: {ev}")
            return ev
    raise PilError(f"the PIL harness failed: {r.stderr.decode(errors='replace')[-2000:]}")


BUDGETS = {
    "control_tick_cycles_max": 2000,
    "smc_law_cycles": 400,  # the project's default law (smc: integral, feedforward, boundary layer)
    "smc_paper_law_cycles": 400,  # the paper's law (smc-paper)
    "step_isr_cycles_max": 150,
    "step_error_cycles_max": 16,
    "dm542_violations": 0,
    "step_rate_min_required": 40000,
    "ram_bytes_max": 4096,
}


def _fn(s: dict[str, Any], key: str) -> dict[str, int] | None:
    f = (s.get("functions") or {}).get(key)
    return f if f and f.get("calls") else None


@contextlib.contextmanager
def _bench_link(elf: Path | str | None, camera: str | None, **twin: Any):
    """The benches' twin: overruns traced but not latched (PK6, so that a controller slower
    than 1 kHz keeps running and is measured), a client that said hello, and (camera not None)
    the twin's pose sent as that camera's feedback. Yields (harness, client, camera or None)."""
    from .device_camera import PoseCamera
    from .link.client import Client
    from .link.transport import Transport

    with start_pil(elf or build_avr(), no_overrun_fault=True, pose=camera is not None, **twin) as p:
        t = Transport(p.port)
        t.open()
        c = Client(t)
        cam = None
        try:
            c.hello(force=True)
            if camera is not None:
                cam = PoseCamera(c, p.pose_socket, camera)
                cam.enabled.set()
                cam.start()
            yield p, c, cam
        finally:
            if cam is not None:
                cam.stop()
            c.close()


def bench_controller(elf: Path | str | None = None, hold_s: float = 0.6, camera: str | None = "ideal",
                     controller: str = "smc", pattern: int = 0, level: int = 0, divider: int | None = None) -> dict[str, Any]:
    """The real controller in the image, through the link in real time: the device armed, then
    `controller` started on a trajectory that holds 0 (both axes, a target every 10 ms), with the
    twin's pose as `camera` feedback (None: silent). pattern/level: a step test pattern drives the
    motors meanwhile (the controller's step targets are then ignored). Telemetry every `divider`
    ticks (None: the run's default for this board). Cycle figures from the harness."""
    from .cmd_device import telemetry_divider_for

    with _bench_link(elf, camera, pattern=pattern, level=level) as (p, c, _cam):
        c.set_param("telemetry.divider", divider or telemetry_divider_for(c.hello_info))
        before = p.summary()
        c.command("arm")
        tel = c.telemetry(timeout=1.0)
        t0 = ((tel[-1]["t_us"] if tel else 0) + 50_000) & 0xFFFFFFFF
        n = int((hold_s + 0.3) / 0.010)  # 10 ms points, all 0 (a frame holds 13)
        for i in range(0, n, 13):
            c.request("targets", t0_us=(t0 + i * 10_000) & 0xFFFFFFFF, dt_us=10_000,
                      points=[(0, 0)] * min(13, n - i))
        c.command("start_trajectory", controller=controller)
        deadline = time.monotonic() + hold_s
        while time.monotonic() < deadline:
            c.ping()
            time.sleep(0.05)
        # disarmed before the figures are read: a loaded host slow to read them must not leave the
        # device running out of targets (target_underrun); a few ms disarmed change no maximum
        c.command("disarm")
        s = p.summary()
    return {"before": before, "armed": s}


def bench_controller_run(elf: Path | str | None = None, trajectory: str = "ulnar-30",
                         camera: str = "ideal", divider: int | None = None) -> dict[str, Any]:
    """The real controller in the image following `trajectory` (both axes, the twin's pose as
    camera feedback, telemetry every `divider` ticks: None, the run's default for this board) as
    `wristctl run --port pil` does, with
    overruns traced but not latched so that a tick slower than 1 ms is still measured to the end."""
    from .cmd_device import telemetry_divider_for
    from .device_run import run_trajectory
    from .config import load_config
    from .trajectories import get_trajectory

    cfg = load_config()
    traj = get_trajectory(trajectory, cfg)
    with _bench_link(elf, camera) as (p, c, cam):
        before = p.summary()
        run_trajectory(c, traj, "smc", camera=cam, telemetry_divider=divider or telemetry_divider_for(c.hello_info))
        s = p.summary()
    return {"before": before, "running": s}


def _running_step_rate(elf: Path, camera: str) -> tuple[int, list[dict[str, Any]]]:
    """The highest aggregate step rate (pattern 2's levels) at which no edge was late and no DM542
    limit broken while the controller runs with `camera`'s feedback; and each level's figures."""
    from .link.client import DeviceError
    from .link.transport import LinkError

    levels: list[dict[str, Any]] = []
    best = 0
    for level in range(8):
        rate = 4 * 5000 * (level + 1)
        try:
            s = bench_controller(elf, hold_s=0.4, camera=camera, pattern=2, level=level)["armed"]
        except (LinkError, DeviceError) as exc:  # overloaded (overruns not latched here): the link starved
            # or the device fell behind its targets
            levels.append({"level": level, "aggregate_steps_s": rate, "ok": False, "link": str(exc)})
            break
        ok = s["step_edges_late"] == 0 and s["dm542_violations"] == 0 and s["step_edges_unplanned"] == 0
        levels.append({"level": level, "aggregate_steps_s": rate, "ok": ok, "late": s["step_edges_late"],
                       "step_error_cycles_max": s["step_error_cycles_max"], "cpu_load": s["cpu_load"],
                       "tick_overruns": s["tick_overruns"]})
        if not ok:
            break
        best = rate
    return best, levels


SERIAL_ISRS = ("uart_rx_isr", "uart_udre_isr")  # the harness' figures <name>_cycles_max and _total


def _isr_max(summary: dict[str, Any], name: str) -> int | None:
    """The longest run of interrupt `name` in a phase's summary; None when the phase took none
    (a step sweep has no serial traffic: not measured, which a 0 would hide)."""
    return summary[f"{name}_cycles_max"] if summary.get(f"{name}_cycles_total") else None


def bench_avr(*, sweep_ms: float = 2000.0, level_ms: float = 600.0, controller: bool = True) -> dict[str, Any]:
    """Cycle-exact figures of the AVR image in the PIL twin (`wristctl bench avr --json`).

    Step figures: step pattern 1 (all four motors sweeping, reversals included) for the ISR,
    timing and RAM figures (step_isr_cycles_max: also over the rate levels that passed), then pattern 2 (four motors ping-pong) at rising speed levels:
    step_rate_max is the highest aggregate rate at which no rising edge was late and no DM542
    limit was broken, first with the device idle, then (step_rate_max_controller_running) with
    its controller running as in bench_controller(), the ideal camera's feedback every tick (and,
    step_rate_max_controller_running_camera_60hz, the realistic camera's). Controller figures: bench_controller()
    (running, both axes, the ideal camera), functions timed by program counter.
    control_tick_cycles_*: Controller::tick (the issue's control tick: both axes' estimator and
    law, the tables, the actuation) over a whole ulnar-30 run (bench_controller_run);
    board_tick_cycles_*: the whole 1 ms tick of the main loop (device, controller, step plans).
    uart_rx_isr_cycles_max, uart_udre_isr_cycles_max: the serial interrupts over that run (the
    link streaming telemetry and feedback); None without the controller (controller=False: the
    step phases have no serial traffic, nothing to measure)."""
    elf = build_avr()
    build_pil()
    size = avr_size(elf)
    sweep = run_pil(sweep_ms, elf=elf, pattern=1)
    levels = []
    rate_max = 0
    for level in range(8):
        s = run_pil(level_ms, elf=elf, pattern=2, level=level)
        rate = 4 * 5000 * (level + 1)
        ok = s["step_edges_late"] == 0 and s["dm542_violations"] == 0 and s["step_edges_unplanned"] == 0
        levels.append({"level": level, "aggregate_steps_s": rate, "ok": ok,
                       "late": s["step_edges_late"], "step_error_cycles_max": s["step_error_cycles_max"],
                       "step_isr_cycles_max": s["step_isr_cycles_max"], "cpu_load": s["cpu_load"],
                       "tick_overruns": s["tick_overruns"]})
        if ok:
            rate_max = rate
        else:
            break
    keys = ("stepper_plan_cycles_min", "stepper_plan_cycles_median", "stepper_plan_cycles_max",
            "step_isr_cycles_min", "step_isr_cycles_mean", "step_isr_cycles_max",
            "tick_isr_cycles_max", "step_error_cycles_max", "step_edges_measured", "step_edges_late",
            "step_high_min_cycles", "step_low_min_cycles", "dir_setup_min_cycles",
            "dm542_violations", "dm542", "ram_static_bytes", "stack_max_bytes",
            "ram_bytes_max", "ram_free_min_bytes")
    out: dict[str, Any] = {"bench": "avr", "f_cpu": F_CPU, "source": "simavr 1.6 PIL twin, cycles",
                           **{k: sweep[k] for k in keys}}
    # the longest step interrupt of every run that kept up (the sweep and the rate levels that passed)
    out["step_isr_cycles_max"] = max([sweep["step_isr_cycles_max"]] +
                                     [lv["step_isr_cycles_max"] for lv in levels if lv["ok"]])
    for name in SERIAL_ISRS:  # (the sweep's, None: it has no serial traffic; the controller run's below)
        out[f"{name}_cycles_max"] = _isr_max(sweep, name)
    out["uart_isr_phase"] = "not measured (no serial traffic in the step phases)"
    out["step_pattern_tick_cycles_max"] = sweep["control_tick_cycles_max"]
    out["step_pattern_cpu_load"] = sweep["cpu_load"]
    out["step_pattern_tick_overruns"] = sweep["tick_overruns"]
    pm = _fn(sweep, "plan_moving")
    out["planner_cycles_per_motor_max"] = pm["max"] if pm else None
    out["planner_cycles_per_motor_median"] = pm["median"] if pm else None
    out["step_rate_max"] = rate_max
    out["step_rate_max_note"] = "device idle (controller not running)"
    out["step_rate_levels"] = levels
    out["flash_bytes"] = size["flash_bytes"]
    out["smc_law_cycles"] = None
    if controller:
        # with the ideal camera (a feedback frame every tick: the worst case) and with the
        # realistic one (60 Hz, as a real camera feeds it; the frames and corrections it saves
        # are about a tenth of the CPU at 1 kHz)
        for camera, key in (("ideal", "step_rate_max_controller_running"),
                            ("realistic", "step_rate_max_controller_running_camera_60hz")):
            out[key], out[key.replace("step_rate_max", "step_rate_levels")] = _running_step_rate(elf, camera)
        # the control tick: Controller::tick (both axes: estimator, law, tables, actuation)
        # over a whole ulnar-30 run; the board tick (device + controller + step planning) beside it
        try:
            ctl = bench_controller_run(elf)["running"]
            out["controller_mode"] = ("ulnar-30 through the link as wristctl run --port pil does: both axes, "
                                      "the ideal camera's feedback every tick, telemetry every 2nd tick (the run's default here)")
        except Exception as exc:  # the run needs the whole tick to fit: say why, measure the hold instead
            ctl = bench_controller(elf)["armed"]
            out["controller_mode"] = ("holding 0 (both axes, the ideal camera, telemetry every 2nd tick): the ulnar-30 "
                                      f"run failed: {exc}")
        for name in SERIAL_ISRS:
            out[f"{name}_cycles_max"] = _isr_max(ctl, name)
        out["uart_isr_phase"] = "the controller run (the link streaming telemetry and feedback)"
        f = _fn(ctl, "controller_tick")
        for k in ("min", "median", "max"):
            out[f"control_tick_cycles_{k}"] = f[k] if f else None
            out[f"board_tick_cycles_{k}"] = ctl[f"control_tick_cycles_{k}"]
        out["board_tick_overruns"] = ctl["tick_overruns"]
        out["board_ticks_late"] = ctl.get("ticks_late")  # ended in the next period: in time (board::kPlanAhead)
        out["cpu_load_1khz"] = ctl["cpu_load"]
        for key, name in (("smc_law", "smc_law_cycles_all"), ("smc_law2", "smc_law2_cycles"),
                          ("device_tick", "device_tick_cycles"),
                          ("reference_at", "reference_cycles"), ("telemetry", "telemetry_cycles"),
                          ("act_steps", "actuation_steps_cycles"), ("tendon_dl", "tendon_dl_cycles"),
                          ("est_tick", "estimate_cycles"),
                          ("on_feedback", "feedback_cycles"), ("rx_bytes", "rx_cycles"),
                          ("plan_moving", "planner_moving_cycles")):
            f = _fn(ctl, key)
            out[name] = {k: f[k] for k in ("min", "median", "max")} if f else None
        # The law for one axis: half the pair's routine (smc_law2: both axes' steps, the entry check
        # and the register saves once), so that the figure keeps its share of what the calls cost;
        # the steps alone (smc_law_axis) beside it. Without the pair (one axis): the one-axis law.
        f2, fa = _fn(ctl, "smc_law2"), _fn(ctl, "smc_law")
        out["smc_law_axis_cycles"] = fa["max"] if fa else None
        out["smc_law_cycles"] = -(-f2["max"] // 2) if f2 else out["smc_law_axis_cycles"]
        f = _fn(bench_controller(elf, controller="smc-paper")["armed"], "smc_paper")
        out["smc_paper_law_cycles"] = f["max"] if f else None
        out["ram_bytes_max"] = max(out["ram_bytes_max"], ctl["ram_bytes_max"])
        out["stack_max_bytes"] = max(out["stack_max_bytes"], ctl["stack_max_bytes"])
    out["budgets"] = BUDGETS
    b = BUDGETS
    out["within_budget"] = {
        "control_tick_cycles_max": (out.get("control_tick_cycles_max") or 10**9) <= b["control_tick_cycles_max"],
        "smc_law_cycles": (out.get("smc_law_cycles") or 10**9) <= b["smc_law_cycles"],
        "smc_paper_law_cycles": (out.get("smc_paper_law_cycles") or 10**9) <= b["smc_paper_law_cycles"],
        "step_isr_cycles_max": out["step_isr_cycles_max"] <= b["step_isr_cycles_max"],
        "step_error_cycles_max": out["step_error_cycles_max"] <= b["step_error_cycles_max"],
        "dm542_violations": out["dm542_violations"] <= b["dm542_violations"],
        "step_rate_max": min(rate_max, out.get("step_rate_max_controller_running", rate_max))
        >= b["step_rate_min_required"],
        "ram_bytes_max": out["ram_bytes_max"] <= b["ram_bytes_max"],
    }
    return out
