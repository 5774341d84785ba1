"""The machine a benchmark ran on, for its JSON: a figure measured on a shared (loaded) machine
says so.

    stamp = machine_stamp()                    # before the measurement
    ...
    result = {..., **stamp, "load_average_end": load_average()}
"""

from __future__ import annotations

import os
import platform


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages, to 0.01."""
    return [round(x, 2) for x in os.getloadavg()]


def machine_stamp() -> dict:
    """``{"machine": platform, "node": host name, "cpus", "python", "load_average_start"}``."""
    return {"machine": platform.platform(), "node": platform.node(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "load_average_start": load_average()}
