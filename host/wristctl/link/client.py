"""The host side of the link: a reader thread, request/response with timeouts and retries,
the telemetry stream with drop counting, hello checks, the ping clock offset, reconnect.

    with Client.open("sim", config=cfg) as c:        # or "/dev/ttyACM0", "socket://...", "pil"
        c.hello_info                                  # checked against the host's config
        c.command("arm")                              # ack, or DeviceError naming the nack
        c.query("get_param", param_id=0x0101)["value"]
        c.stream("feedback", capture_us=..., ulnar_radial=..., flexion_extension=0.0, quality=1.0)
        for msg in c.telemetry(timeout=0.1): ...

Rules (protocol/README.md section 4): stop-and-wait, one outstanding command or query; a
timeout sends 0x00 and the identical frame again (same seq), up to `retries` times; a
reply is matched by `req_seq` (and `req_id` for ack/nack). MCU frames lost in the stream are
counted from gaps in the MCU's sequence numbers (`stats["mcu_frames_lost"]`).
"""
from __future__ import annotations

import collections
import math
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from . import messages
from .messages import Message
from .table_gen import PROTOCOL_HASH, PROTOCOL_VERSION
from .transport import DEFAULT_BAUD, LinkError, Transport, open_transport

QUERY_REPLIES = {"hello": "hello_reply", "ping": "pong", "get_param": "param_value", "get_counters": "error_counters"}


def fault_names(mask: int) -> list[str]:
    return messages.flag_names("fault", mask)


class DeviceError(RuntimeError):
    """The device refused a command (nack) or sent something unexpected."""

    def __init__(self, msg: str, error: str | None = None, detail: int | None = None):
        super().__init__(msg)
        self.error = error
        self.detail = detail


class HelloMismatch(LinkError):
    """The firmware speaks another protocol or was built for another wrist config."""


def config_mismatch(info: dict, config, transport) -> str:
    """The hello's config hash is not `config`'s: which config the firmware has when it is a
    shipped one, and how to give it the user's (a device's tables are generated and flashed,
    a virtual device is started from the config)."""
    from ..config import ConfigError, builtin_names, load_config

    theirs, other = f"{info['config_hash']:08x}", "the --config the firmware was built from"
    for name in builtin_names():
        try:
            if load_config(name).hash32 == info["config_hash"]:
                theirs, other = f"{theirs} (the shipped {name}'s)", f"--config {name}"
                break
        except ConfigError:
            continue
    builtin = getattr(config, "label", config.name) == config.name
    src = config.name if builtin else config.source
    twin = getattr(transport.twin, "kind", None)
    if twin == "pil":
        fix = f"`wristctl firmware tables --config {src}` (writes firmware/core/tables_gen.h), then `make avr`"
    elif info.get("board") == "native":
        fix = f"start the virtual device from it: `wristctl vdev --config {src}`"
    else:
        fix = (f"`wristctl firmware tables --config {src}` (writes firmware/core/tables_gen.h), then `wristctl flash "
               f"--port {transport.url}` (it builds the image: make avr)")
    return (f"wrist config hash {theirs} != host config {getattr(config, 'label', config.name)} {config.hash32:08x}: "
            f"the firmware's tables were generated from another config; to put yours in, {fix}; or pass {other}")


def _describe_nack(req: str, error: str, detail: int, fields: dict) -> str:
    if error == "out_of_range" and req == "targets":
        pts = fields.get("points") or []
        if 0 <= detail < len(pts):
            u, f = pts[detail]
            return (f"target {detail} ({math.degrees(u):+.1f} deg ulnar, {math.degrees(f):+.1f} deg flexion) is beyond "
                    f"the firmware's angle limit (its parameter limit.angle_max; +-50 deg by default): refused, nothing applied")
        return f"a target is beyond the firmware's angle limit (point {detail}): refused"
    if error == "bad_state" and req == "clear_fault" and detail:
        # (the device refuses only while a cause persists: angle_limit's is the estimate that tripped
        # it, which the device holds in the fault state, where its estimator does not run)
        return (f"clear_fault refused: the cause of {', '.join(fault_names(detail))} persists: the device's angle "
                "estimate, held since the fault, is beyond limit.angle_max; raise the limit above it (wristctl params "
                "set --port PORT limit.angle_max=RAD), clear, then set it back (docs/real-wrist.md, Faults)")
    if error in ("fault_latched", "bad_state") and detail:
        names = fault_names(detail)
        if names:
            return (f"{req} refused ({error}): latched faults {', '.join(names)}; clear them with clear_fault "
                    "(wristctl estop --clear --port PORT); what each fault means: docs/real-wrist.md, Faults")
    if error in ("unknown_param", "readonly_param", "out_of_range") and req in ("set_param", "get_param"):
        from . import params

        try:
            p = params.param(int(detail))
            if error == "out_of_range":
                return f"set_param {p.name}: value out of range {p.min:g} .. {p.max:g} {p.unit} (or beyond the firmware's format)"
            return f"{req} {p.name}: {error.replace('_', ' ')}"
        except Exception:
            return f"{req}: {error.replace('_', ' ')} (id 0x{int(detail):04X})"
    return f"{req} refused by the device: {error} (detail {detail})"


@dataclass
class ClockOffset:
    offset_us: float  # MCU time = host time + offset (mod 2^32)
    error_us: float
    rtt_us: float
    samples: int


@dataclass
class _Pending:
    name: str
    seq: int
    reply_name: str | None  # None: ack/nack
    req_id: int
    event: threading.Event = field(default_factory=threading.Event)
    reply: Message | None = None


class Client:
    """One link to one device (or twin)."""

    def __init__(self, transport: Transport, timeout_s: float = 0.08, retries: int = 5):
        self.transport = transport
        self.timeout_s = timeout_s
        self.retries = retries
        self._dec = messages.MessageDecoder("mcu->host")
        self._seq = 0
        self._lock = threading.Lock()  # one outstanding request
        self._wlock = threading.Lock()
        self._pending: _Pending | None = None
        self._telemetry: queue.Queue[Message] = queue.Queue(maxsize=200000)
        self.faults_seen: list[Message] = []
        self.stats = collections.Counter()
        self._last_mcu_seq: int | None = None
        self._stop = threading.Event()
        self._down: str | None = None
        self.hello_info: dict[str, Any] | None = None
        self.last_telemetry: Message | None = None
        self._thread = threading.Thread(target=self._reader, name="wristctl-link", daemon=True)
        self._thread.start()
        self._send_raw(b"\x00")

    # ---- opening ------------------------------------------------------------------------------
    @classmethod
    def open(cls, port: str, baud: int = DEFAULT_BAUD, config=None, force: bool = False, hello_timeout_s: float = 2.0,
             exclusive: bool = True, **twin_options: Any) -> "Client":
        t = open_transport(port, baud, exclusive=exclusive, **twin_options)
        c = cls(t)
        try:
            c.hello(config=config, force=force, timeout_s=hello_timeout_s)
        except Exception:
            c.close()
            raise
        return c

    @property
    def twin(self):
        return self.transport.twin

    @property
    def link_down(self) -> str | None:
        """Why the reader cannot read the port right now (it keeps trying to reopen), else None."""
        return self._down

    def device_state(self) -> tuple[str, int]:
        """Ask the device for its state now (a hello exchange): (state name, latched fault bits).

        Works in every state (telemetry stops when the device is idle). Raises LinkError when
        the device does not answer."""
        r = self.request("hello", protocol_version=PROTOCOL_VERSION)
        if r.name != "hello_reply":
            raise DeviceError(f"hello refused by the device: {r['error']}", r["error"], r["detail"])
        if self.hello_info is not None and "state" in self.hello_info:
            self.hello_info["state"] = r["state"]
            self.hello_info["faults"] = r["faults"]
        return r["state"], r["faults"]

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self.transport.close()

    # ---- reader -------------------------------------------------------------------------------
    def _reader(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.transport.read()
            except LinkError as exc:
                self._down = str(exc)
                if self._stop.is_set():
                    return
                if not self.transport.reopen(deadline_s=1.0):
                    time.sleep(0.1)
                    continue
                self._down = None
                self.stats["reconnects"] += 1
                continue
            if not data:
                continue
            self.stats["bytes_in"] += len(data)
            for m in self._dec.feed(data):
                self._on_message(m)

    def _on_message(self, m: Message) -> None:
        if self._last_mcu_seq is not None:
            gap = (m.seq - self._last_mcu_seq - 1) & 0xFF
            if gap:
                self.stats["mcu_frames_lost"] += gap
        self._last_mcu_seq = m.seq
        if m.name == "telemetry":
            self.stats["telemetry"] += 1
            self.last_telemetry = m
            try:
                self._telemetry.put_nowait(m)
            except queue.Full:
                self.stats["telemetry_overflow"] += 1
            return
        if m.name == "fault_report":
            self.faults_seen.append(m)
            return
        p = self._pending
        if p is None or m["req_seq"] != p.seq:
            self.stats["unmatched_replies"] += 1
            return
        if p.reply_name is None:
            if m.name not in ("ack", "nack") or m["req_id"] != p.req_id:
                if not (m.name == "nack" and m["req_id"] == p.req_id):
                    self.stats["unmatched_replies"] += 1
                    return
        elif m.name != p.reply_name and not (m.name == "nack" and m["req_id"] == p.req_id):
            self.stats["unmatched_replies"] += 1
            return
        p.reply = m
        p.event.set()

    # ---- sending ------------------------------------------------------------------------------
    def _send_raw(self, data: bytes) -> None:
        with self._wlock:
            self.transport.write(data)
        self.stats["bytes_out"] += len(data)

    def next_seq(self) -> int:
        s = self._seq
        self._seq = (self._seq + 1) & 0xFF
        return s

    def request(self, name: str, _frame: bytes | None = None, **fields: Any) -> Message:
        """Send a command or query and wait for its reply (retransmitting on timeout)."""
        spec = messages.spec(name)
        reply_name = QUERY_REPLIES.get(name)
        if reply_name is None and spec.reply != "ack":
            raise ValueError(f"{name} is a stream, not a request: use stream()")
        with self._lock:
            seq = self.next_seq()
            frame = _frame if _frame is not None else messages.encode(name, seq, **fields)
            p = _Pending(name, seq, reply_name, spec.id)
            self._pending = p
            try:
                for attempt in range(self.retries + 1):
                    if attempt:
                        self.stats["retransmits"] += 1
                    try:
                        self._send_raw(b"\x00" + frame if attempt else frame)
                    except LinkError:
                        if self._down is None and self.transport.is_open:
                            raise
                        self.stats["writes_while_down"] += 1  # (the reader is reopening the port: a lost try)
                    if p.event.wait(self.timeout_s):
                        break
                else:
                    why = f" ({self._down})" if self._down else ""
                    raise LinkError(f"no reply to {name} from {self.transport.name} after {self.retries + 1} tries{why}: link down")
            finally:
                self._pending = None
        return p.reply

    def command(self, name: str, **fields: Any) -> Message:
        r = self.request(name, **fields)
        if r.name == "nack":
            raise DeviceError(_describe_nack(name, r["error"], r["detail"], fields), r["error"], r["detail"])
        return r

    def query(self, name: str, **fields: Any) -> Message:
        r = self.request(name, **fields)
        if r.name == "nack":
            raise DeviceError(_describe_nack(name, r["error"], r["detail"], fields), r["error"], r["detail"])
        return r

    def stream(self, name: str, **fields: Any) -> None:
        self._send_raw(messages.encode(name, self.next_seq(), **fields))

    # ---- hello, ping ---------------------------------------------------------------------------
    def hello(self, config=None, force: bool = False, timeout_s: float = 2.0) -> dict:
        t_end = time.monotonic() + timeout_s
        last: Exception | None = None
        while time.monotonic() < t_end:
            try:
                old = self.retries
                self.retries = 0
                try:
                    r = self.request("hello", protocol_version=PROTOCOL_VERSION)
                finally:
                    self.retries = old
                break
            except LinkError as exc:
                last = exc
                self._send_raw(b"\x00")
        else:
            raise LinkError(f"no hello from {self.transport.url} after {timeout_s:g} s: is the firmware flashed? "
                            f"is the baud rate {self.transport.baud}?") from last
        if r.name == "nack":
            msg = f"the firmware on {self.transport.url} does not speak protocol version {PROTOCOL_VERSION} (it answers version_mismatch, its version {r['detail']})"
            if not force:
                raise HelloMismatch(msg + "; use --force to talk to it anyway")
            self.hello_info = {"mismatch": msg}
            return self.hello_info
        info = dict(r.fields)
        problems = []
        if info["protocol_version"] != PROTOCOL_VERSION or info["protocol_hash"] != PROTOCOL_HASH:
            problems.append(f"protocol {info['protocol_version']}/{info['protocol_hash']:08x} != host {PROTOCOL_VERSION}/{PROTOCOL_HASH:08x}")
        if config is not None and info["config_hash"] != config.hash32:
            problems.append(config_mismatch(info, config, self.transport))
        info["problems"] = problems
        if problems and not force:
            raise HelloMismatch(f"refusing to run against {self.transport.name}: " + "; ".join(problems) + " (use --force to override)")
        self.hello_info = info
        return info

    def ping(self) -> tuple[int, int, int]:
        """One ping: (host t0 us, mcu us, host t1 us)."""
        t0 = time.monotonic_ns() // 1000
        r = self.query("ping", host_time_us=t0 & 0xFFFFFFFF)
        t1 = time.monotonic_ns() // 1000
        return t0, r["mcu_time_us"], t1

    def clock_offset(self, n: int = 8) -> ClockOffset:
        best = None
        for _ in range(n):
            t0, m, t1 = self.ping()
            if best is None or (t1 - t0) < (best[2] - best[0]):
                best = (t0, m, t1)
        t0, m, t1 = best
        off = ((m - (t0 + t1) / 2.0) + 2**31) % 2**32 - 2**31
        return ClockOffset(off, (t1 - t0) / 2.0, float(t1 - t0), n)

    # ---- telemetry ------------------------------------------------------------------------------
    def telemetry(self, timeout: float = 0.0) -> list[Message]:
        out = []
        try:
            out.append(self._telemetry.get(timeout=timeout) if timeout > 0 else self._telemetry.get_nowait())
            while True:
                out.append(self._telemetry.get_nowait())
        except queue.Empty:
            pass
        return out

    def drain_telemetry(self) -> None:
        self.telemetry()

    # ---- conveniences ---------------------------------------------------------------------------
    def get_param(self, name: str) -> float | int:
        from . import params

        p = params.param(name)
        return p.from_raw(self.query("get_param", param_id=p.id)["value"])

    def set_param(self, name: str, value: float) -> None:
        from . import params

        p = params.param(name)
        self.command("set_param", param_id=p.id, value=p.to_raw(value))

    def counters(self) -> dict:
        return dict(self.query("get_counters").fields)
