"""How many worker processes this machine can run: cores and memory.

:func:`cap_workers` caps a requested number of processes at the cores this process may
run on (``os.sched_getaffinity``: a container or ``taskset`` gives fewer than
``os.cpu_count()``) and at the memory available (``MemAvailable`` of ``/proc/meminfo``:
free memory plus what the kernel can reclaim) divided by what one worker costs. Forking
more processes than that only makes them compete for the cores or swap.
"""

from __future__ import annotations

import os

#: Peak resident memory of one grasp-search worker [bytes]: the Allegro hex-prism search
#: measures 185–190 MB max RSS per process (``/usr/bin/time -v``, 1 and 2 workers).
SEARCH_WORKER_BYTES = 200 * 2**20


def cores() -> int:
    """The CPUs this process may run on (its affinity mask; else ``os.cpu_count()``), >= 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def memory_available() -> int | None:
    """Bytes the system can give new processes without swapping (MemAvailable), or None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:  # no /proc: free pages only (an underestimate: no page cache)
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def cap_workers(requested: int, per_worker_bytes: int) -> tuple[int, str | None]:
    """(processes to start, why fewer than ``requested`` or None) for ``requested`` >= 1.

    n = min(requested, cores, max(1, MemAvailable // per_worker_bytes)); the reason is
    ``"cores"`` or ``"memory: X GiB available, Y MiB per worker"``.
    """
    n, reason = int(requested), None
    available = cores()
    if n > available:
        n, reason = available, "cores"
    memory = memory_available()
    if memory is not None:
        fit = max(1, memory // per_worker_bytes)
        if n > fit:
            n, reason = fit, (f"memory: {memory / 2**30:.1f} GiB available, "
                              f"{per_worker_bytes / 2**20:.0f} MiB per worker")
    return n, reason


__all__ = ["SEARCH_WORKER_BYTES", "cap_workers", "cores", "memory_available"]
