"""What the machine offers the numerical work: the cores this process may run on."""

from __future__ import annotations

import os


def cores() -> int:
    """The cores this process may use (its affinity where the system says, else the CPU count)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
