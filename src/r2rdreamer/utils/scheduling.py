"""Keep this process on the default time-sharing CPU policy.

SVT-AV1, lerobot's default video encoder, raises the thread that opens it, and its own
threads, to the real-time ``SCHED_FIFO`` policy at priority 99 whenever it may: as root, as in
most containers. Every process started from such a thread afterwards inherits the policy (a
browser, a worker, a Ray node), and a busy real-time process takes a whole core from everything
else, the kernel's own threads included. The writers call ``drop_realtime`` after each encode.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

REALTIME = tuple(getattr(os, name) for name in ("SCHED_FIFO", "SCHED_RR") if hasattr(os, name))


def drop_realtime() -> int:
    """Return every thread of this process that runs under a real-time policy to
    ``SCHED_OTHER``; the number of threads changed (0 where the platform has no such policy)."""
    if not REALTIME or not os.path.isdir("/proc/self/task"):
        return 0
    changed = 0
    for tid in os.listdir("/proc/self/task"):
        try:
            if os.sched_getscheduler(int(tid)) in REALTIME:
                os.sched_setscheduler(int(tid), os.SCHED_OTHER, os.sched_param(0))
                changed += 1
        except (ProcessLookupError, PermissionError):  # a thread that ended meanwhile
            continue
    return changed


@contextmanager
def ordinary_scheduling() -> Iterator[None]:
    """Run the block (an encode), then ``drop_realtime``, also when the block fails."""
    try:
        yield
    finally:
        drop_realtime()
