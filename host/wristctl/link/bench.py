"""`bench_link()`: the link through the virtual device, measured on this machine."""
from __future__ import annotations

import statistics

from . import messages
from .frame import OVERHEAD


def bench_link(pings: int = 500, speed: float = 1.0) -> dict:
    """Round-trip time of a ping (host -> pty -> native firmware -> pty -> host, real time) and
    the framing overhead of the stream frames. One virtual device in a subprocess."""
    from .client import Client

    rtts = []
    with Client.open("sim", speed=speed) as c:
        for _ in range(20):  # warm up
            c.ping()
        for _ in range(pings):
            t0, _, t1 = c.ping()
            rtts.append((t1 - t0) / 1000.0)
        retransmits = c.stats.get("retransmits", 0)
    rtts.sort()
    p99 = rtts[min(len(rtts) - 1, int(round(0.99 * (len(rtts) - 1))))]
    tel, fb = messages.wire_size("telemetry"), messages.wire_size("feedback")
    return {
        "bench": "link",
        "port": "sim",
        "pings": pings,
        "rtt_ms_median": statistics.median(rtts),
        "rtt_ms_p99": p99,
        "rtt_ms_min": rtts[0],
        "rtt_ms_max": rtts[-1],
        "retransmits": retransmits,
        "telemetry_frame_bytes": tel,
        "telemetry_overhead_bytes": OVERHEAD,
        "feedback_frame_bytes": fb,
        "feedback_overhead_bytes": OVERHEAD,
        "telemetry_bytes_per_s_at_1khz": tel * 1000,
        "link_load_at_1mbaud_1khz_telemetry": tel * 1000 * 10 / 1_000_000,
    }
