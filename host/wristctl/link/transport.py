"""Byte transport of the link: pyserial for every port, and the simulated twins.

`open_transport(spec)` takes
  - any pyserial URL or device path: `/dev/ttyACM0`, `/dev/pts/7`, `loop://`, `socket://host:port`, ...
  - `sim`: starts a virtual device (wristctl.vdev) in a subprocess and connects to its pty;
  - `pil`: starts the AVR binary in simavr through `wristctl.pil.start_pil()` (when that module
    exists) and connects to its pty.
The returned Transport owns the twin it started and stops it on close().
"""
from __future__ import annotations

import errno
import signal
import time
from dataclasses import dataclass, field
from typing import Any

DEFAULT_BAUD = 1_000_000

# An Arduino Mega resets when a program opens its USB port (DTR pulses RESET through a
# capacitor), and its stk500v2 bootloader, which gives up after about 1 s of silence, stays in
# charge while bytes keep arriving: the firmware would never start. So on a port of a USB serial
# chip nothing is sent until the board has booted (a pty, a twin or a URL does not reset).
BOOT_WAIT_S = 2.0
RESETTING_PORT_NAMES = ("ttyACM", "ttyUSB", "cu.usbmodem", "cu.usbserial", "tty.usbmodem", "tty.usbserial")


def resets_on_open(url: str) -> bool:
    """Whether opening this port resets the board behind it (the name of a USB serial port)."""
    return "://" not in url and url.rsplit("/", 1)[-1].startswith(RESETTING_PORT_NAMES)


class LinkError(RuntimeError):
    """The port cannot be opened, disappeared, or the device does not answer."""


def _serial():
    try:
        import serial  # pyserial
    except ImportError as exc:  # pragma: no cover
        raise LinkError("pyserial is not installed: pip install pyserial") from exc
    return serial


@dataclass
class Twin:
    """A simulated device this process started: kind "sim" or "pil"."""

    kind: str
    port: str
    handle: Any
    pose_socket: str | None = None
    info: dict = field(default_factory=dict)

    def stop(self) -> None:
        stop = getattr(self.handle, "stop", None) or getattr(self.handle, "close", None)
        if stop:
            stop()

    @property
    def _process(self):
        return getattr(self.handle, "process", None) or getattr(self.handle, "proc", None)

    @property
    def alive(self) -> bool:
        """Whether its process still runs (a vdev's .process, a PIL harness's .proc)."""
        proc = self._process
        return proc is None or proc.poll() is None

    @property
    def ended(self) -> str:
        """How its process ended ("killed by SIGKILL", "exit code 3"); "" while it runs."""
        rc = self._process.poll() if self._process is not None else None
        if rc is None:
            return ""
        if rc < 0:
            try:
                return f"killed by {signal.Signals(-rc).name}"
            except ValueError:
                return f"killed by signal {-rc}"
        return f"exit code {rc}" + (" (the firmware crashed in simavr)" if self.kind == "pil" and rc == 3 else "")


def start_twin(kind: str, **options: Any) -> Twin:
    if kind == "sim":
        from .. import vdev

        try:
            v = vdev.spawn(speed=float(options.get("speed", 1.0)), observer=options.get("observer", "realistic"),
                           config=options.get("config_file"))
        except RuntimeError as exc:
            raise LinkError(str(exc)) from None
        return Twin("sim", v.port, v, v.pose_socket, v.info)
    if kind == "pil":
        from .. import pil  # (here: the link needs it only for this port)

        start = pil.start_pil
        # (the harness moves the plant of the run's --config: the wrist the image's tables are for,
        # once the hello's config hash matches it)
        h = start(config=options.get("config_file"))
        port = getattr(h, "port", None) or (h.get("port") if isinstance(h, dict) else None)
        if not port:
            raise LinkError("start_pil() returned no port")
        return Twin("pil", port, h, getattr(h, "pose_socket", None), dict(getattr(h, "info", None) or {}))
    raise LinkError(f"unknown twin {kind!r}")


class PortBusy(LinkError):
    """Another program holds the port."""


class Transport:
    """A pyserial port (any URL) with reopen; read() returns whatever arrived (b"" on timeout)."""

    EMPTY_READS_MAX = 100  # (empty wake-ups in a row before a port counts as gone)

    def __init__(self, url: str, baud: int = DEFAULT_BAUD, twin: Twin | None = None, read_timeout: float = 0.005,
                 exclusive: bool = True):
        self.url = url
        self.baud = baud
        self.twin = twin
        self.read_timeout = read_timeout
        # A second program on a port reads the bytes the first expects (a run then fails with a
        # fault that never happened): a port is locked (flock) unless a caller, estop, must
        # reach the device while another holds it.
        self.exclusive = exclusive
        # (a shared open, estop's beside a run, finds DTR held already: no reset, no wait)
        self.boot_wait_s = BOOT_WAIT_S if exclusive and resets_on_open(url) else 0.0
        self._ser = None
        self._empty_reads = 0

    @property
    def name(self) -> str:
        return self.url if not self.twin else f"{self.twin.kind} ({self.url})"

    def open(self) -> None:
        serial = _serial()
        try:
            self._ser = serial.serial_for_url(self.url, baudrate=self.baud, timeout=self.read_timeout,
                                              write_timeout=1.0, exclusive=self.exclusive or None)
        except (serial.SerialException, OSError, ValueError) as exc:
            if "exclusively lock" in str(exc):
                raise PortBusy(f"{self.url} is in use by another program (another wristctl run?): one program at a "
                               "time talks to a device; `wristctl estop` still reaches it") from None
            raise LinkError(f"cannot open {self.url}: {_open_reason(exc)}") from None
        if self.boot_wait_s:
            time.sleep(self.boot_wait_s)
        try:
            self._ser.reset_input_buffer()  # (and what the bootloader said meanwhile)
        except Exception:
            pass

    @property
    def is_open(self) -> bool:
        return self._ser is not None and self._ser.is_open

    def reopen(self, deadline_s: float = 5.0) -> bool:
        """Close and open again until deadline_s passes (the port may come back, e.g. a USB re-plug)."""
        self.close_port()
        t_end = time.monotonic() + deadline_s
        while time.monotonic() < t_end:
            try:
                self.open()
                return True
            except LinkError:
                time.sleep(0.1)
        return False

    def read(self) -> bytes:
        serial = _serial()
        s = self._ser
        if s is None:
            raise LinkError(f"{self.url} is closed")
        try:
            n = s.in_waiting
            data = s.read(n if n else 1)
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
            # A port shared with another reader (an estop during a run) often wakes both and only
            # one gets the bytes: pyserial says "readiness to read but returned no data". A
            # hung-up port says it on every read, back to back.
            if "returned no data" in str(exc) and self._empty_reads < self.EMPTY_READS_MAX:
                self._empty_reads += 1
                return b""
            raise LinkError(f"{self.url} disappeared: {exc}") from None
        self._empty_reads = 0
        return data

    def write(self, data: bytes) -> None:
        serial = _serial()
        s = self._ser
        if s is None:
            raise LinkError(f"{self.url} is closed")
        try:
            s.write(data)
        except (serial.SerialException, OSError, TypeError, AttributeError) as exc:  # (TypeError: closed meanwhile)
            raise LinkError(f"{self.url} disappeared: {exc}") from None

    def close_port(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            except Exception:
                pass
            self._ser = None

    def close(self) -> None:
        self.close_port()
        if self.twin:
            self.twin.stop()
            self.twin = None


def _open_reason(exc: Exception) -> str:
    """pyserial's message repeats the port and the OS error: the OS error once, and what to do."""
    # (pyserial's SerialException is itself an OSError, its strerror the long message: the OS's
    # own error is the one it was raised from)
    os_err = exc.__context__ if isinstance(exc.__context__, OSError) else exc
    if not isinstance(os_err, OSError) or not os_err.strerror:
        return str(exc)
    hint = {errno.ENOENT: " (wristctl ports lists the serial ports)",
            errno.EACCES: " (on Linux: add yourself to the dialout group, then log in again)"}.get(os_err.errno, "")
    return os_err.strerror + hint


def open_transport(spec: str, baud: int = DEFAULT_BAUD, exclusive: bool = True, **twin_options: Any) -> Transport:
    """Open a port by name or URL; `sim` / `pil` start the twin first (twin_options: speed, observer;
    config_file, a wrist config the sim twin is built from; the PIL twin runs the AVR image's own tables
    and moves that config's plant)."""
    twin = None
    url = spec
    if spec in ("sim", "pil"):
        twin = start_twin(spec, **twin_options)
        url = twin.port
    t = Transport(url, baud, twin, exclusive=exclusive)
    try:
        t.open()
    except Exception:
        if twin:
            twin.stop()
        raise
    return t
