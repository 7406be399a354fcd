"""How much memory this machine can give, so that work too big for it is refused before it
starts rather than killed halfway."""

from __future__ import annotations


def available_memory() -> int:
    """Bytes of memory this machine can give (MemAvailable, else the physical memory)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import os
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 2**63 - 1
