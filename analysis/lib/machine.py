"""Facts about the machine and the software a measurement comes from.

The scripts record them next to their timings (BENCHMARK.md quotes them): the
CPU, the number of cores, the load average, the versions and OpenMM's
platforms, the resident memory of the process.
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
from pathlib import Path


def cpu_name() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``), ``unknown`` elsewhere."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def machine() -> dict:
    """The machine and software the numbers come from: cores, CPU, versions of Python,
    OpenMM, NumPy and SciPy, OpenMM's installed platforms, the load average and the BLAS
    threads (``OPENBLAS_NUM_THREADS``)."""
    import numpy
    import openmm
    import scipy

    from mdwrinkle.model.openmm_system import available_platforms

    return {"nproc": os.cpu_count(), "cpu": cpu_name(), "python": platform.python_version(),
            "openmm": openmm.__version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "platforms": available_platforms(), "load_average": list(os.getloadavg()),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def load_average() -> float:
    """The one-minute load average."""
    return os.getloadavg()[0]


def uptime() -> str:
    """The output of ``uptime`` (the load of the last 1, 5, 15 minutes), or the load average."""
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load %.2f %.2f %.2f" % os.getloadavg()


def resident_kib() -> float:
    """Resident set size of this process, KiB (Linux /proc; NaN elsewhere)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except OSError:
        return math.nan
    return pages * os.sysconf("SC_PAGE_SIZE") / 1024.0
