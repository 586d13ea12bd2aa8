"""A run's peak memory, estimated before it starts, and the memory it may use.

The estimate is linear in the particle count N: :data:`BASE_BYTES` for the
interpreter and the libraries, and the engine's declared
``bytes_per_particle`` (its arrays, the scene's, and a sample's metrics), both
measured as the peak resident memory of short runs (``benchmarks/RESULTS.md``,
*Memory*). A trajectory dump's writer is a process of its own, and adds what it
buffers."""

from __future__ import annotations

import os
import resource
from pathlib import Path

#: The interpreter, numpy, scipy, numba's kernels and matplotlib, in bytes: 172-223 MB
#: measured for the smallest beds (pymunk, spring-dashpot), so 250 MB.
BASE_BYTES = 250e6


def estimate(n: int, bytes_per_particle: float | None) -> float | None:
    """The peak memory (bytes) of a run of ``n`` particles, or None for an engine
    that declares no figure."""
    if bytes_per_particle is None:
        return None
    return BASE_BYTES + n * float(bytes_per_particle)


def available() -> tuple[float, str] | None:
    """(bytes this process may still use, what bounds it): the least of the memory
    the kernel calls available, this process's address-space limit and its cgroup's
    limit; None where none of them can be read."""
    found = []
    meminfo = _meminfo_available()
    if meminfo is not None:
        found.append((meminfo, "available memory"))
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        found.append((float(soft), "the address-space limit (ulimit -v)"))
    cgroup = _cgroup_limit()
    if cgroup is not None:
        found.append((cgroup, "the container's memory limit"))
    return min(found) if found else None


def _meminfo_available() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_limit() -> float | None:
    """cgroup v2's memory.max less what the group already uses, or None."""
    try:
        text = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if text == "max":
            return None
        used = float(Path("/sys/fs/cgroup/memory.current").read_text())
        return float(text) - used
    except (OSError, ValueError):
        return None


def size(nbytes: float) -> str:
    """Bytes in the unit that reads best (MB, GB: powers of 1000)."""
    if nbytes >= 1e9:
        return f"{nbytes / 1e9:.3g} GB"
    return f"{nbytes / 1e6:.3g} MB"
