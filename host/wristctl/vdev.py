"""The virtual device: the native firmware build (command layer + controller) and the C++ plant,
served on a pseudo-terminal in real time (or faster with `--speed`).

    wristctl vdev                 prints the pty path and serves until Ctrl-C
    wristctl vdev --json          prints one JSON line: {"port", "pose_socket", "pid", "speed", ...}

Any host command connects to the printed port like to a board (`--port /dev/pts/N`), and
`--port sim` starts one of these in a subprocess (`spawn`).

Clock: the device's MCU clock is simulated, 1 kHz ticks, MCU time = ticks x 1000 us, and it
advances at `speed` x wall time. Bytes from the pty are delivered between two ticks. The
device's output bytes are written to the pty without blocking (dropped and counted if the
host does not read).

Side channel (the plant's true pose, for a simulated camera): a Unix SOCK_SEQPACKET socket
at `pose_socket` (a temporary path, printed). Any number of clients may connect; each packet
is `b"WPOS" + u32 count` followed by `count` records `<I4d`: MCU time (us) of the state, then
theta_ulnar, theta_flexion (rad), omega_ulnar, omega_flexion (rad/s), true values, one record
per tick. A client that does not keep up loses packets (never the device).
"""
from __future__ import annotations

import ctypes
import errno
import json
import os
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import termios
import threading
import time
import tty
from dataclasses import dataclass
from pathlib import Path

import numpy as np

POSE_MAGIC = b"WPOS"
POSE_HEADER = struct.Struct("<4sI")
POSE_RECORD = struct.Struct("<I4d")
OBSERVERS = ("ideal", "realistic")
POSE_DIR_PREFIX = "wristctl-vdev-"  # (the pose socket's temporary folder)

_P = ctypes.c_void_p
_DECLARED = False


def lib() -> ctypes.CDLL:
    """The package's native library with the wr_dev_* entries (firmware/native) declared."""
    global _DECLARED
    from . import sil

    L = sil.lib()
    if _DECLARED:
        return L
    u8p = ctypes.POINTER(ctypes.c_uint8)
    sig = {
        "wr_dev_new": ([_P, ctypes.c_int, ctypes.POINTER(sil._Plant), ctypes.c_double, ctypes.c_int, _P, _P, _P,
                        ctypes.c_uint32], _P),
        "wr_dev_free": ([_P], None),
        "wr_dev_reset": ([_P], None),
        "wr_dev_feed": ([_P, u8p, ctypes.c_int], None),
        "wr_dev_run": ([_P, ctypes.c_int, _P], ctypes.c_int),
        "wr_dev_read": ([_P, u8p, ctypes.c_int], ctypes.c_int),
        "wr_dev_now_us": ([_P], ctypes.c_uint32),
        "wr_dev_ticks": ([_P], ctypes.c_uint64),
        "wr_dev_pose": ([_P, _P], None),
        "wr_dev_set_pose": ([_P, _P], None),
        "wr_dev_tensions": ([_P, _P], None),
        "wr_dev_state": ([_P], ctypes.c_int),
        "wr_dev_faults": ([_P], ctypes.c_int),
        "wr_dev_targets": ([_P], ctypes.c_int),
        "wr_dev_param": ([_P, ctypes.c_int, ctypes.POINTER(ctypes.c_int32)], ctypes.c_int),
        "wr_dev_pins": ([_P, _P], None),
        "wr_dev_counters": ([_P, _P], None),
        "wr_dev_eeprom": ([_P, u8p, ctypes.c_int], ctypes.c_int),
        "wr_dev_eeprom_write": ([_P, ctypes.c_int, u8p, ctypes.c_int], None),
    }
    for name, (args, res) in sig.items():
        try:
            f = getattr(L, name)
        except AttributeError:
            raise sil.NativeLibraryError(
                f"the native library has no {name} (firmware/native is not built in): rebuild with scripts/setup.sh") from None
        f.argtypes, f.restype = args, res
    _DECLARED = True
    return L


STATES = ("idle", "armed", "running", "fault")
COUNTERS = ("frames_ok", "bad_cobs", "bad_length", "bad_crc", "overflow", "unknown_id", "duplicates", "tx_dropped", "out_dropped")


class NativeDevice:
    """One native device + plant in simulated time (no I/O): bytes in, ticks, bytes out."""

    def __init__(self, cfg=None, observer: str = "realistic", substeps: int = 10, plant_options=None):
        from . import sil
        from .config import load_config
        from .firmware import tables as fwtables

        if observer not in OBSERVERS:
            raise ValueError(f"unknown observer {observer!r}; known: {', '.join(OBSERVERS)}")
        self.cfg = cfg or load_config()
        L = lib()
        rate = 1000.0 if observer == "ideal" else 60.0
        fw = fwtables.derive(self.cfg, "smc-paper", None, camera_rate_hz=rate)
        self._params = np.ascontiguousarray(fw.params_array(), dtype=np.int32)
        # the config's own tables and hash: the device a Mega flashed with this config's tables is
        # (the arrays live as long as the handle)
        self._tables = [np.ascontiguousarray(fw.tanh, dtype=np.uint16), np.ascontiguousarray(fw.dl.ravel(), dtype=np.int16),
                        np.ascontiguousarray(fw.tmb, dtype=np.int32)]
        self._plant = sil.plant_struct(self.cfg, plant_options)
        self._h = L.wr_dev_new(sil.ptr(self._params), len(self._params), ctypes.byref(self._plant),
                               self.cfg.actuation.steps_per_m, substeps, *(sil.ptr(t) for t in self._tables),
                               self.cfg.hash32)
        if not self._h:
            raise ValueError("wr_dev_new refused its arguments")
        self._L = L
        self._buf = (ctypes.c_uint8 * 65536)()

    def close(self) -> None:
        if self._h:
            self._L.wr_dev_free(self._h)
            self._h = None

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    def feed(self, data: bytes) -> None:
        if data:
            b = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
            self._L.wr_dev_feed(self._h, b, len(data))

    def run(self, n: int, trace: bool = True) -> np.ndarray | None:
        out = np.zeros((n, 5)) if trace else None
        rc = self._L.wr_dev_run(self._h, n, out.ctypes.data_as(_P) if trace else None)
        if rc < 0:
            raise FloatingPointError("the plant diverged in the virtual device")
        return out

    def read(self) -> bytes:
        chunks = []
        while True:
            n = self._L.wr_dev_read(self._h, self._buf, len(self._buf))
            if n <= 0:
                break
            chunks.append(bytes(self._buf[:n]))
        return b"".join(chunks)

    def reset(self) -> None:
        self._L.wr_dev_reset(self._h)

    @property
    def now_us(self) -> int:
        return int(self._L.wr_dev_now_us(self._h))

    @property
    def ticks(self) -> int:
        return int(self._L.wr_dev_ticks(self._h))

    def pose(self) -> np.ndarray:
        x = np.zeros(4)
        self._L.wr_dev_pose(self._h, x.ctypes.data_as(_P))
        return x

    def tensions(self) -> np.ndarray:
        x = np.zeros(4)
        self._L.wr_dev_tensions(self._h, x.ctypes.data_as(_P))
        return x

    @property
    def state(self) -> str:
        return STATES[self._L.wr_dev_state(self._h)]

    @property
    def faults(self) -> int:
        return int(self._L.wr_dev_faults(self._h))

    @property
    def targets_buffered(self) -> int:
        return int(self._L.wr_dev_targets(self._h))

    def param_raw(self, pid: int) -> int | None:
        v = ctypes.c_int32()
        return int(v.value) if self._L.wr_dev_param(self._h, pid, ctypes.byref(v)) else None

    def pins(self) -> dict:
        a = np.zeros(17, dtype=np.int32)
        self._L.wr_dev_pins(self._h, a.ctypes.data_as(_P))
        return {"enable": int(a[0]), "dir": a[1::4].tolist(), "pulses": a[2::4].tolist(),
                "dir_changes": a[3::4].tolist(), "position": a[4::4].tolist()}

    def counters(self) -> dict:
        a = np.zeros(9, dtype=np.uint32)
        self._L.wr_dev_counters(self._h, a.ctypes.data_as(_P))
        return dict(zip(COUNTERS, (int(x) for x in a)))

    def eeprom(self) -> bytes:
        b = (ctypes.c_uint8 * 4096)()
        n = self._L.wr_dev_eeprom(self._h, b, 4096)
        return bytes(b[:n])

    def eeprom_write(self, addr: int, data: bytes) -> None:
        b = (ctypes.c_uint8 * len(data)).from_buffer_copy(data)
        self._L.wr_dev_eeprom_write(self._h, addr, b, len(data))


# ---------------------------------------------------------------------------------------------
def pack_poses(trace: np.ndarray) -> bytes:
    out = [POSE_HEADER.pack(POSE_MAGIC, len(trace))]
    for r in trace:
        out.append(POSE_RECORD.pack(int(round(r[0] * 1e6)) & 0xFFFFFFFF, r[1], r[2], r[3], r[4]))
    return b"".join(out)


def unpack_poses(packet: bytes) -> list[tuple[int, float, float, float, float]]:
    magic, n = POSE_HEADER.unpack_from(packet, 0)
    if magic != POSE_MAGIC or len(packet) != POSE_HEADER.size + n * POSE_RECORD.size:
        return []
    return [POSE_RECORD.unpack_from(packet, POSE_HEADER.size + i * POSE_RECORD.size) for i in range(n)]


class VirtualDevice:
    """A NativeDevice served on a pty, paced to speed x real time, with the pose side channel."""

    def __init__(self, speed: float = 1.0, observer: str = "realistic", cfg=None, plant_options=None,
                 eeprom_path: str | Path | None = None):
        if not (0.01 <= speed <= 100.0):
            raise ValueError(f"speed {speed} out of range 0.01 .. 100")
        self.speed = speed
        self.dev = NativeDevice(cfg, observer=observer, plant_options=plant_options)
        # the EEPROM kept in a file, as a Mega keeps its own: booted from it, written when it changes
        self.eeprom_path = Path(eeprom_path) if eeprom_path else None
        if self.eeprom_path is not None and self.eeprom_path.exists():
            image, size = self.eeprom_path.read_bytes(), len(self.dev.eeprom())
            if len(image) != size:
                raise ValueError(f"--eeprom {self.eeprom_path}: {len(image)} bytes, not an EEPROM image of this device "
                                 f"({size} bytes; wristctl vdev --eeprom writes one)")
            self.dev.eeprom_write(0, image)
            self.dev.reset()  # (a boot: the parameters from the saved block, params_default if it is not valid)
        self._eeprom_kept = self.dev.eeprom() if self.eeprom_path is not None else None
        self._eeprom_due = 0.0
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        attrs = termios.tcgetattr(self._slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
        os.set_blocking(self.master, False)
        self.port = os.ttyname(self._slave)
        self._dir = tempfile.mkdtemp(prefix=POSE_DIR_PREFIX)
        self.pose_socket = str(Path(self._dir) / "pose.sock")
        self._srv = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._srv.bind(self.pose_socket)
        self._srv.listen(8)
        self._srv.setblocking(False)
        self._clients: list[socket.socket] = []
        self.dropped_out = 0
        self.pose_dropped = 0
        self._stop = False

    def info(self) -> dict:
        return {"port": self.port, "pose_socket": self.pose_socket, "pid": os.getpid(), "speed": self.speed,
                "board": "native", "config_hash": self.dev.cfg.hash}

    def stop(self) -> None:
        self._stop = True

    def keep_eeprom(self) -> None:
        """With an EEPROM file: write the device's EEPROM to it when it changed (whole, through a
        temporary file: a crash leaves the old image or the new one, never half of one)."""
        if self.eeprom_path is None:
            return
        image = self.dev.eeprom()
        if image == self._eeprom_kept:
            return
        tmp = self.eeprom_path.with_name(self.eeprom_path.name + ".tmp")
        try:
            tmp.write_bytes(image)
            os.replace(tmp, self.eeprom_path)
        except OSError as exc:  # (the device goes on with its EEPROM in memory; said once a change)
            sys.stderr.write(f"wristctl vdev: cannot write the EEPROM file {self.eeprom_path} "
                             f"({exc.strerror or exc}): the saved parameters live only until this device stops\n")
        self._eeprom_kept = image

    def _write_out(self, data: bytes) -> None:
        while data:
            try:
                n = os.write(self.master, data)
            except BlockingIOError:
                self.dropped_out += len(data)
                return
            except OSError as e:
                if e.errno in (errno.EIO, errno.EAGAIN):
                    self.dropped_out += len(data)
                    return
                raise
            data = data[n:]

    def _send_poses(self, trace: np.ndarray) -> None:
        if not self._clients:
            return
        # at most ~100 records per packet
        for i in range(0, len(trace), 100):
            pkt = pack_poses(trace[i:i + 100])
            for c in list(self._clients):
                try:
                    c.send(pkt)
                except BlockingIOError:
                    self.pose_dropped += 1
                except OSError:
                    self._clients.remove(c)
                    c.close()

    def serve(self, duration_s: float | None = None) -> None:
        """Serve until stop() (or SIGTERM/SIGINT), or for duration_s of simulated time."""
        try:
            self._serve(duration_s)
        finally:
            self.keep_eeprom()  # (a save in its last 0.2 s)

    def _serve(self, duration_s: float | None) -> None:
        t0 = time.monotonic()
        ticks = 0
        chunk = max(1, int(round(self.speed)))
        while not self._stop:
            if duration_s is not None and ticks >= duration_s * 1000:
                break
            due = (ticks + 1) / (1000.0 * self.speed) - (time.monotonic() - t0)
            r, _, _ = select.select([self.master, self._srv], [], [], max(0.0, due))
            if self._srv in r:
                try:
                    c, _ = self._srv.accept()
                    c.setblocking(False)
                    self._clients.append(c)
                except OSError:
                    pass
            if self.master in r:
                try:
                    data = os.read(self.master, 65536)
                except (BlockingIOError, OSError):
                    data = b""
                self.dev.feed(data)
                out = self.dev.read()
                if out:
                    self._write_out(out)
                if time.monotonic() >= self._eeprom_due:  # (only commands write it, param_save: a look every 0.2 s)
                    self._eeprom_due = time.monotonic() + 0.2
                    self.keep_eeprom()
            target = int((time.monotonic() - t0) * 1000.0 * self.speed)
            n = min(target - ticks, chunk)
            if n <= 0:
                continue
            if target - ticks > 2000:  # more than 2 s behind: do not try to catch up
                t0 = time.monotonic() - ticks / (1000.0 * self.speed)
            trace = self.dev.run(n)
            ticks += n
            self._send_poses(trace)
            out = self.dev.read()
            if out:
                self._write_out(out)

    def close(self) -> None:
        for c in self._clients:
            c.close()
        self._srv.close()
        try:
            os.unlink(self.pose_socket)
            os.rmdir(self._dir)
        except OSError:
            pass
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self.dev.close()


# ---------------------------------------------------------------------------------------------
@dataclass
class SpawnedVdev:
    """A virtual device in a subprocess (what `--port sim` starts)."""

    process: subprocess.Popen
    port: str
    pose_socket: str
    info: dict

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        # a device that was killed (SIGKILL: it removed nothing) leaves its socket's folder to us
        folder = Path(self.pose_socket).parent
        if folder.name.startswith(POSE_DIR_PREFIX):
            shutil.rmtree(folder, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def spawn(speed: float = 1.0, observer: str = "realistic", timeout_s: float = 20.0,
          config: str | None = None) -> SpawnedVdev:
    """A virtual device in its own process; config: a wrist config file (None: the default)."""
    from . import sil

    sil.lib()  # (a missing or stale native library is said here, on the stderr the user sees)
    cmd = [sys.executable, "-m", "wristctl.vdev", "--json", "--speed", repr(float(speed)), "--observer", observer,
           "--exit-with-stdin"] + (["--config", str(config)] if config else [])
    # Its own session: a Ctrl-C at the terminal reaches only this process, which still needs the
    # device to bring the wrist to its safe state. Its stdin is the lifeline: when this process
    # ends, however it ends (SIGKILL included), the pipe closes and the device stops.
    p = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            r, _, _ = select.select([p.stdout], [], [], 0.1)
            if r:
                line = p.stdout.readline()
                if line.strip().startswith("{"):
                    info = json.loads(line)
                    return SpawnedVdev(p, info["port"], info["pose_socket"], info)
                if not line and p.poll() is not None:
                    break
            if p.poll() is not None:
                break
    except BaseException:  # (a Ctrl-C while it starts: its stdin closed, it stops and removes its folder)
        _abandon(p)
        raise
    err = p.stderr.read() if p.poll() is not None else ""
    _abandon(p)
    raise RuntimeError(f"the virtual device did not start: {err.strip() or 'no port printed'}")


def _abandon(p: subprocess.Popen) -> None:
    """Stops a device that did not start (or whose start was interrupted): its stdin closed, then
    killed if it does not end; no zombie left."""
    try:
        p.stdin.close()
        p.wait(timeout=3.0)
    except (OSError, subprocess.TimeoutExpired):
        p.kill()
        p.wait()


def pose_client(path: str) -> socket.socket:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    s.connect(path)
    return s


def run_vdev(speed: float, observer: str, as_json: bool, duration: float | None = None,
             exit_with_stdin: bool = False, cfg=None, eeprom: str | None = None) -> None:
    vd = VirtualDevice(speed=speed, observer=observer, cfg=cfg, eeprom_path=eeprom)

    def _term(*_):
        vd.stop()

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, _term)
    if exit_with_stdin:
        def _lifeline():
            while sys.stdin.buffer.read(4096):
                pass
            vd.stop()

        threading.Thread(target=_lifeline, name="stdin-lifeline", daemon=True).start()
    info = vd.info()
    if as_json:
        print(json.dumps(info), flush=True)
    else:
        print(f"virtual device on {vd.port}  (config {vd.dev.cfg.name} {vd.dev.cfg.hash32:08x}, pose side channel: "
              f"{vd.pose_socket}, speed x{speed:g}); Ctrl-C stops", flush=True)
    try:
        vd.serve(duration)
    finally:
        vd.close()


def _click_command():
    import click

    from .cli_types import FiniteRange

    @click.command("vdev")
    @click.option("--speed", default=1.0, show_default=True, type=float, help="simulated seconds per wall second")
    @click.option("--observer", default="realistic", show_default=True, type=click.Choice(OBSERVERS),
                  help="estimator gains of the firmware build: for a 60 Hz camera (realistic) or a 1 kHz ideal one")
    @click.option("--duration", default=None, type=FiniteRange(min=0.001, max=1e7), help="stop after this many simulated seconds")
    @click.option("--json", "as_json", is_flag=True, help="print one JSON line with the port and the side channel")
    @click.option("--exit-with-stdin", is_flag=True,
                  help="stop when standard input closes (how `--port sim` ties the device to the command that started it)")
    @click.option("--config", "config_path", default=None,
                  help="wrist config the device is built from: its tables, parameter defaults, config hash and plant "
                       "(default: the embedded prisma-wrist)")
    @click.option("--eeprom", "eeprom_path", default=None, type=click.Path(dir_okay=False),
                  help="keep the device's EEPROM in this file, as a Mega keeps its own: it boots from it (the "
                       "parameters `params save` wrote) and writes it when it changes (default: a fresh EEPROM each start)")
    def vdev(speed, observer, duration, as_json, exit_with_stdin, config_path, eeprom_path):
        """Serve the native firmware + simulated wrist on a pseudo-terminal (a virtual board).

        \b
        Examples:
          wristctl vdev                        # prints its port; Ctrl-C stops
          wristctl vdev --json --speed 2       # one JSON line (port, pose side channel), twice real time
          wristctl vdev --config my-wrist.toml # a device built from another wrist config
          wristctl vdev --eeprom bench.eep     # its saved parameters kept from one start to the next
          wristctl hello --port /dev/pts/5     # from another terminal, with the port it printed
        """
        from .cli_types import warn_config
        from .config import ConfigError, load_config

        try:
            cfg = load_config(config_path)
            warn_config(cfg)
            run_vdev(speed, observer, as_json, duration, exit_with_stdin, cfg, eeprom_path)
        except (ValueError, ConfigError, OSError) as exc:
            raise click.ClickException(str(exc)) from None

    return vdev


vdev = _click_command()

if __name__ == "__main__":
    vdev()
