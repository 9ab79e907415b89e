"""What this machine offers a run: the cores this process may use and the memory available
(one reading of each for every command that sizes or refuses a run by them)."""
from __future__ import annotations

import math
import os
from pathlib import Path


def cores() -> int:
    """Cores this process may run on (its scheduler affinity, else the CPU count)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not Linux
        return max(os.cpu_count() or 1, 1)


def _meminfo(field: str) -> float:
    """A ``/proc/meminfo`` field in bytes (inf where it cannot be read)."""
    try:
        with open("/proc/meminfo") as stream:
            for line in stream:
                if line.startswith(f"{field}:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return math.inf


def total_memory() -> float:
    """Bytes of memory this machine has (MemTotal; inf where unknown)."""
    return _meminfo("MemTotal")


def available_memory() -> float:
    """Bytes of memory available now (MemAvailable; the cgroup limit where lower)."""
    available = _meminfo("MemAvailable")
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            available = min(available, float(text))
    return available
