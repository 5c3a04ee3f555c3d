"""Process set-up that must happen before numba is imported anywhere.

numba reads NUMBA_CACHE_DIR (and the threading-layer priority) when it is first imported. The
in-tree __pycache__ default breaks on read-only installs, so compiled kernels go to the user cache
folder (RASTER_CACHE_DIR overrides it; an explicit NUMBA_CACHE_DIR is left alone).

The kernel folder is keyed by a hash of every .py file of this package: numba's own cache checks
only the source file of the function it compiled, so an edit to a helper or a constant in another
module (limits.py, a shared @njit helper) would otherwise load stale machine code. With the key,
any edit anywhere in the package gives a fresh folder, and modules may share jitted helpers and
constants freely. Old folders beyond the newest few are removed when a new one is created.
"""
import hashlib
import os
import sys
import time

PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # rasterizer/
KEEP_FOLDERS = 3                  # kernel folders of other source versions kept for a while
_STALE_SECONDS = 3600.0           # ... and never removed while younger than this


_HASHES: dict = {}


def source_hash(package_dir: str = PACKAGE_DIR) -> str:
    """16 hex digits over the relative paths and bytes of every .py file under package_dir, and
    of the .npz tables kernels freeze as globals (rasterizer.area_light's LTC fit); this
    package's once per process (the kernel folder chosen at import is keyed by it as well)."""
    if package_dir != PACKAGE_DIR:
        return _source_hash(package_dir)
    if package_dir not in _HASHES:
        _HASHES[package_dir] = _source_hash(package_dir)
    return _HASHES[package_dir]


def _source_hash(package_dir):
    h = hashlib.sha256()
    for root, dirs, files in os.walk(package_dir):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        for name in sorted(files):
            if not name.endswith((".py", ".npz")):
                continue
            path = os.path.join(root, name)
            h.update(os.path.relpath(path, package_dir).replace(os.sep, "/").encode())
            h.update(b"\0")
            with open(path, "rb") as f:
                h.update(f.read())
            h.update(b"\0")
    return h.hexdigest()[:16]


def _base_dir() -> str:
    explicit = os.environ.get("RASTER_CACHE_DIR")
    if explicit:
        return explicit
    try:
        from platformdirs import user_cache_dir
        base = user_cache_dir("raster", appauthor=False)
    except Exception:  # platformdirs missing: fall back to ~/.cache
        base = os.path.join(os.path.expanduser("~"), ".cache", "raster")
    return os.path.join(base, "numba")


def _prune(base: str, keep: str):
    """Remove kernel folders of other source versions: all but the newest KEEP_FOLDERS, and only
    those untouched for an hour (another process of an older version may still be using one)."""
    import shutil
    try:
        entries = [e for e in os.scandir(base) if e.is_dir() and e.name != keep
                   and len(e.name) == 16 and all(c in "0123456789abcdef" for c in e.name)]
    except OSError:
        return
    entries.sort(key=lambda e: e.stat().st_mtime, reverse=True)
    now = time.time()
    for e in entries[KEEP_FOLDERS:]:
        if now - e.stat().st_mtime > _STALE_SECONDS:
            shutil.rmtree(e.path, ignore_errors=True)


def _cache_dir() -> str:
    base = _base_dir()
    key = source_hash()
    folder = os.path.join(base, key)
    if not os.path.isdir(folder):
        os.makedirs(folder, exist_ok=True)
        _prune(base, key)
    return folder


def _writable_cache_dir() -> str:
    try:
        folder = _cache_dir()
        if not os.access(folder, os.W_OK):
            raise OSError
        return folder
    except OSError:
        import tempfile
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        folder = os.path.join(tempfile.gettempdir(), f"raster-numba-{uid}", source_hash())
        os.makedirs(folder, exist_ok=True)
        return folder


if "NUMBA_CACHE_DIR" not in os.environ:
    _dir = _writable_cache_dir()
    os.environ["NUMBA_CACHE_DIR"] = _dir
    if "numba" in sys.modules:
        # numba was imported first (e.g. by a test): its config is already read, so set it
        # directly; the cache locator reads config.CACHE_DIR when each kernel is decorated
        sys.modules["numba"].config.CACHE_DIR = _dir

# NumPy's OpenBLAS starts a thread per core when numpy is imported and splits even an (N, 3) @
# (3, 3) product over them; on a busy machine the threads wait for cores and the products the
# prepare stage and the front end make (transforms of every vertex) take ~10x longer (160 ms
# instead of 14 ms for 190k points on the loaded 2-core machine). The renderer's own threads do
# its parallel work, so BLAS gets one thread, unless the variable is set or numpy was imported
# first (then its threads are already started). Same products: OpenBLAS splits the rows and
# columns of a product over its threads, never the sum of one element.
if "numpy" not in sys.modules:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

def usable_cpus(proc_cgroup="/proc/self/cgroup", cgroup_root="/sys/fs/cgroup") -> int:
    """The CPUs this process may run on: its affinity mask (taskset, cpusets), capped by a
    cgroup CPU quota (containers: cgroup v2 cpu.max, v1 cpu.cfs_quota_us / cfs_period_us),
    rounded up. Not os.cpu_count(), which counts the machine's CPUs."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        n = os.cpu_count() or 1
    quota = cgroup_quota(proc_cgroup, cgroup_root)
    if quota is not None:
        n = min(n, max(1, int(-(-quota // 1))))
    return max(1, n)


def cgroup_quota(proc_cgroup="/proc/self/cgroup", cgroup_root="/sys/fs/cgroup"):
    """CPU quota of this process's cgroup (and its parents, the smallest) in CPUs, or None."""
    best = None
    for ctrl, path in cgroup_entries(proc_cgroup):
        if ctrl == "":                                   # cgroup v2
            roots, files = [cgroup_root], ("cpu.max",)
        elif "cpu" in ctrl.split(","):                   # cgroup v1
            roots = [os.path.join(cgroup_root, c) for c in (ctrl, "cpu", "cpu,cpuacct")]
            files = ("cpu.cfs_quota_us", "cpu.cfs_period_us")
        else:
            continue
        for root in roots:
            if not os.path.isdir(root):
                continue
            for folder in cgroup_chain(root, path):
                q = _read_quota(folder, files)
                if q is not None:
                    best = q if best is None else min(best, q)
            break
    return best


def cgroup_entries(proc_cgroup="/proc/self/cgroup"):
    """[(controllers, path)] of this process's cgroup file (controllers "" on the v2 line); []
    when it cannot be read."""
    try:
        with open(proc_cgroup) as f:
            lines = f.read(65536).splitlines()
    except OSError:
        return []
    out = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) == 3:
            out.append((parts[1], parts[2]))
    return out


def cgroup_chain(base, path):
    """The folders of cgroup `path` under the hierarchy `base`: its own, then each parent's."""
    p = path
    while True:
        yield os.path.join(base, p.lstrip("/"))
        if p in ("/", ""):
            break
        p = os.path.dirname(p)


def _read_quota(folder, files):
    try:
        if len(files) == 1:
            with open(os.path.join(folder, files[0])) as f:
                quota, period = f.read().split()[:2]
            if quota == "max":
                return None
        else:
            with open(os.path.join(folder, files[0])) as f:
                quota = f.read().strip()
            with open(os.path.join(folder, files[1])) as f:
                period = f.read().strip()
            if int(quota) <= 0:
                return None
        return int(quota) / int(period)
    except (OSError, ValueError):
        return None


# --- the environment variables this program depends on, checked in one place ----------------
# Checked when this module is first imported (before numba reads its variables); a bad value is
# recorded in PROBLEMS and, for numba's own variables, replaced so that importing numba cannot
# fail. rasterizer.core.errors.check_environment() (called by the CLI at start-up and by
# Renderer) raises the first as a SceneError naming the variable
# (`raster: error: NUMBA_NUM_THREADS: expected ...`).
MAX_THREADS = 1024
THREADING_LAYERS = ("default", "safe", "forksafe", "threadsafe", "omp", "tbb", "workqueue")
PROBLEMS: list = []               # (variable, message) in the order checked


def _whole(name, lo, hi, environ):
    v = environ.get(name)
    if v is None or v.strip() == "":
        return None
    try:
        n = int(v.strip())
    except ValueError:
        n = None
    if n is None or not lo <= n <= hi:
        PROBLEMS.append((name, f"expected a whole number from {lo} to {hi}, got {v!r}"))
        return None
    return n


def _number(name, lo, hi, default, environ):
    v = environ.get(name)
    if v is None or v.strip() == "":
        return default
    try:
        x = float(v.strip())
    except ValueError:
        x = float("nan")
    if not lo < x <= hi:                 # NaN fails too
        PROBLEMS.append((name, f"expected a number of seconds > {lo:g} and <= {hi:g}, "
                               f"got {v!r}"))
        return default
    return x


def _choice(name, choices, environ):
    v = environ.get(name)
    if v is not None and v.strip() != "" and v.strip() not in choices:
        PROBLEMS.append((name, f"expected one of {', '.join(choices)}, got {v!r}"))
        return False
    return True


def _check_variables(environ=os.environ):
    """Validate the variables (module doc above); -> {name: parsed value} for RASTER_* ones."""
    out = {}
    if _whole("NUMBA_NUM_THREADS", 1, MAX_THREADS, environ) is None:
        environ.pop("NUMBA_NUM_THREADS", None)          # numba would fail on import
    jit_off = environ.get("NUMBA_DISABLE_JIT", "").strip()
    if jit_off not in ("", "0"):
        PROBLEMS.append(("NUMBA_DISABLE_JIT", f"raster's kernels are compiled with numba and "
                                              f"cannot run uncompiled; unset it or set 0, got "
                                              f"{jit_off!r}"))
        environ["NUMBA_DISABLE_JIT"] = "0"
    if not _choice("NUMBA_THREADING_LAYER", THREADING_LAYERS, environ):
        environ.pop("NUMBA_THREADING_LAYER", None)
    out["RASTER_CONNECT_TIMEOUT"] = _number("RASTER_CONNECT_TIMEOUT", 0.0, 86400.0, 30.0, environ)
    _choice("RASTER_PRECOMPILE", ("0", "1"), environ)
    memo = _whole("RASTER_MEMO_BYTES", 0, 1 << 50, environ)
    out["RASTER_MEMO_BYTES"] = memo
    out["RASTER_ASSET_CACHE_BYTES"] = _whole("RASTER_ASSET_CACHE_BYTES", 0, 1 << 50, environ)
    return out


SETTINGS = _check_variables() if "numba" not in sys.modules else {}
if "numba" in sys.modules:           # numba already read its variables: check only ours
    SETTINGS = _check_variables(dict(os.environ))


def connect_timeout() -> float:
    """RASTER_CONNECT_TIMEOUT in seconds (checked above; 30 when unset or bad)."""
    return SETTINGS.get("RASTER_CONNECT_TIMEOUT", 30.0)


# Render threads: NUMBA_NUM_THREADS when the user set it, else the CPUs this process may use
# (numba itself would take every CPU of the machine). --threads / render.threads lower it per
# render.
DEFAULT_THREADS = usable_cpus()
if "numba" not in sys.modules:
    # OpenMP first when present: the lowest launch cost, and no failed TBB probe (~5-80 ms) in
    # every process on machines without TBB; tbb and workqueue stay as fallbacks
    os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp tbb workqueue")
    # Idle OpenMP threads sleep instead of spinning: one parallel region per frame, so waking
    # them costs microseconds, while spinning threads take the cores a neighbour needs and stall
    # every region when the machine is shared (see docs/performance.md, "Shared cores")
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    os.environ.setdefault("NUMBA_NUM_THREADS", str(DEFAULT_THREADS))
if os.environ.get("NUMBA_NUM_THREADS", "").strip().isdigit():
    DEFAULT_THREADS = max(1, int(os.environ["NUMBA_NUM_THREADS"]))

CACHE_DIR = os.environ.get("NUMBA_CACHE_DIR", "")

# True when this process is the `raster` command (claim_process, called by its entry point
# cli.main.main before any kernel module is imported): rasterizer.core.jit then trims numba's
# start-up for a process that runs only this package's kernels (jit.own_process). A library
# user's process keeps numba as it is.
OWN_PROCESS = False
GC_YOUNG_THRESHOLD = 20000


def claim_process():
    """The `raster` command's process set-up, before any kernel module is imported: numba
    trimmed (OWN_PROCESS), and the cyclic garbage collector run less often. A command's start-up
    builds ~85,000 long-lived container objects (numba's types and registries, the kernels'
    dispatchers, the loaded kernels) and next to no cyclic garbage; at CPython's default
    thresholds the collector traverses that growing heap again and again (~30 ms of a warm
    `raster render`), and once more while the interpreter shuts down (~0.1 s, avoided by the
    entry point's gc.freeze() at the end). So young objects are collected every
    GC_YOUNG_THRESHOLD allocations instead of 700."""
    import gc
    global OWN_PROCESS
    OWN_PROCESS = True
    gc.set_threshold(GC_YOUNG_THRESHOLD, *gc.get_threshold()[1:])

