"""Machine description and load averages for the report header."""
import os
import platform
import subprocess
from pathlib import Path


def loadavg():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _cpuinfo():
    model, cores = None, set()
    phys = core = None
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or None, None
    for line in text.splitlines():
        key, _, val = line.partition(":")
        key, val = key.strip(), val.strip()
        if key == "model name" and model is None:
            model = val
        elif key == "physical id":
            phys = val
        elif key == "core id":
            core = val
        elif not key and core is not None:
            cores.add((phys, core))
            phys = core = None
    if core is not None:
        cores.add((phys, core))
    return model, (len(cores) or None)


def _git(repo):
    try:
        rev = subprocess.run(["git", "-C", str(repo), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (rev + ("+dirty" if dirty else "")) if rev else None
    except (OSError, subprocess.SubprocessError):
        return None


def describe(repo):
    """Static facts; the numba threading layer is filled in after the first parallel kernel ran."""
    import numba
    import llvmlite
    import numpy
    import rasterizer
    model, cores = _cpuinfo()
    try:
        affinity = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        affinity = None
    return {
        "cpu": model,
        "logical_cpus": os.cpu_count(),
        "physical_cores": cores,
        "usable_cpus": affinity,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
        "raster": getattr(rasterizer, "__version__", None),
        "git": _git(repo),
        "numba_num_threads": numba.config.NUMBA_NUM_THREADS,
        "numba_threading_layer": None,
        "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR"),
    }


def threading_layer():
    import numba
    try:
        return numba.threading_layer()
    except ValueError:            # no parallel region has run yet
        return None
