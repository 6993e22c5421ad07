"""Where the service's CPU goes, thread by thread, from /proc (Linux): for `ctl status` and
the benchmark, which must tell the service's own work from the virtual Kinect's emulated
device and bus (threads of the same process, done by the hardware on a real Kinect)."""

from __future__ import annotations

import os
import threading

_TICK = os.sysconf("SC_CLK_TCK")


def thread_cpu_s() -> dict[str, float]:
    """{thread name: user + system CPU seconds so far} for this process's live Python threads."""
    spent: dict[str, float] = {}
    for thread in threading.enumerate():
        try:
            with open(f"/proc/self/task/{thread.native_id}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except (OSError, TypeError):        # gone meanwhile, or not started
            continue
        spent[thread.name] = spent.get(thread.name, 0.0) + (int(fields[11]) + int(fields[12])) / _TICK
    return spent
