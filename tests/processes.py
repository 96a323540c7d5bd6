"""Process checks the lifecycle tests share (not a test module)."""
from __future__ import annotations

import os
import time


def gone(pid: int, within_s: float) -> bool:
    """Whether process `pid` ends within `within_s` (a zombie of this process's own child counts as gone)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:
            if os.waitpid(pid, os.WNOHANG)[0] == pid:
                return True
        except ChildProcessError:
            pass
        time.sleep(0.05)
    return False
