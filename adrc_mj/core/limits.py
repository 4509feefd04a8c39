"""Limits on the size of the work a command accepts, checked before anything is computed.

A request beyond one of these is refused up front with a ``ValueError`` naming the limit
(the command line turns it into exit status 2 and one line), instead of a ``MemoryError``
or an out-of-memory kill midway, or hours spent on a typo such as ``samples = 1e12``.

* :data:`MAX_RUNS` runs per study (a sweep, each study of ``adrc-mj robustness``);
* :data:`MAX_SAMPLES` samples per run (``duration / ts + 1``);
* :func:`memory_budget` bytes for the signals a batch keeps (``keep="all"``: lanes x
  samples x signals x 8 bytes);
* :func:`max_workers` local worker processes (4 per CPU);
* :data:`MAX_SEEDS` noise seeds of ``adrc-mj compare``;
* :data:`MAX_DELAY_SAMPLES` samples of sensor delay.
"""

from __future__ import annotations

import os
import resource

__all__ = ["MAX_RUNS", "MAX_SAMPLES", "MAX_SEEDS", "MAX_DELAY_SAMPLES", "MEMORY_CAP",
           "WORKERS_PER_CPU", "memory_budget", "max_workers", "check_kept_bytes"]

#: Runs per study.
MAX_RUNS = 10**7
#: Samples per run (10**7: 2.8 h of simulated time at 1 ms).
MAX_SAMPLES = 10**7
#: Noise seeds of one comparison.
MAX_SEEDS = 10**4
#: Samples of sensor delay (100 s at 1 ms).
MAX_DELAY_SAMPLES = 10**5
#: Upper end of :func:`memory_budget` (bytes): 4 GiB.
MEMORY_CAP = 4 * 2**30
#: Local worker processes per CPU (:func:`max_workers`).
WORKERS_PER_CPU = 4


def _available_ram() -> int | None:
    """``MemAvailable`` of /proc/meminfo (bytes), None where there is none."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _address_space_left() -> int | None:
    """Bytes this process may still map under ``RLIMIT_AS`` (None: no limit)."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        with open("/proc/self/statm") as f:
            used = int(f.read().split()[0]) * resource.getpagesize()
    except (OSError, ValueError, IndexError):
        used = 0
    return max(0, soft - used)


def memory_budget() -> int:
    """Bytes a batch may keep: the smallest of :data:`MEMORY_CAP`, half the available RAM
    and half of what ``RLIMIT_AS`` leaves this process."""
    budget = MEMORY_CAP
    for free in (_available_ram(), _address_space_left()):
        if free is not None:
            budget = min(budget, free // 2)
    return budget


def max_workers() -> int:
    """Most local worker processes a study may start: :data:`WORKERS_PER_CPU` per CPU."""
    return WORKERS_PER_CPU * (os.cpu_count() or 1)


def check_kept_bytes(lanes: int, samples: int, signals: int) -> None:
    """ValueError unless ``lanes x samples x signals`` float64 values fit
    :func:`memory_budget`."""
    need, budget = 8 * lanes * samples * signals, memory_budget()
    if need > budget:
        raise ValueError(f"keep='all' of {lanes} lanes x {samples} samples x {signals} signals "
                         f"needs {need / 2**30:.3g} GiB, over the memory budget of "
                         f"{budget / 2**30:.3g} GiB (adrc_mj.core.limits.memory_budget: the least of "
                         f"4 GiB and half the free memory): keep fewer lanes or samples, or "
                         f"keep='none' with on_block")
