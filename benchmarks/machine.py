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


class CpuMeter:
    """Share of the machine's CPU time used by *other* processes (and stolen by the hypervisor)
    between start() and stop(): /proc/stat busy time minus this process's and its waited-for
    children's CPU time. Our own threads raise the load average, so this is the fairer signal."""

    def __init__(self):
        self.tck = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        self.start()

    @staticmethod
    def _stat():
        try:
            with open("/proc/stat") as fh:
                f = [int(x) for x in fh.readline().split()[1:9]]
        except (OSError, ValueError):
            return None
        user, nice, system, idle, iowait, irq, softirq, steal = f
        return {"busy": user + nice + system + irq + softirq, "steal": steal, "total": sum(f)}

    @staticmethod
    def _ours():
        t = os.times()
        return t.user + t.system + t.children_user + t.children_system

    def start(self):
        self.s0, self.o0 = self._stat(), self._ours()

    def stop(self):
        s1, o1 = self._stat(), self._ours()
        if not self.s0 or not s1 or s1["total"] <= self.s0["total"]:
            return None
        total = (s1["total"] - self.s0["total"]) / self.tck
        busy = (s1["busy"] - self.s0["busy"]) / self.tck
        steal = (s1["steal"] - self.s0["steal"]) / self.tck
        ours = o1 - self.o0
        return {"others_share": round(max(0.0, busy - ours) / total, 3),
                "steal_share": round(steal / total, 3), "ours_share": round(min(ours, total) / total, 3)}
