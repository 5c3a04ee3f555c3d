"""Kernel dispatch bookkeeping: which compiled variants ran, and JIT compile vs cache-load time.

Before a kernel runs with argument types it has not seen in this process, the variant is compiled
(or loaded from the on-disk cache) explicitly so that its cost is measured apart from frame time.
"""
import os
import sys
import threading
import time

from rasterizer.core import env as _env

if _env.OWN_PROCESS and "numba" not in sys.modules and "scipy" not in sys.modules:
    # numba imports SciPy only to check its version (~13 ms of the command's start); hidden
    # while numba is imported, importable again afterwards
    sys.modules["scipy"] = None
    try:
        import numba
    finally:
        del sys.modules["scipy"]
import numba
import numpy as np
from numba._dispatcher import compute_fingerprint as _fingerprint

# numba options of a kernel only ever called from other kernels (stages, helpers): no Python or
# C entry wrapper (never called from Python: ~30 % of a small kernel's compile time), no reference
# counting (it never allocates; see rasterizer.tiles.loop). INTERNAL_NRT: the same for the few setup
# helpers that allocate small scratch arrays.
INTERNAL_NRT = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True, "cache": True,
                "error_model": "numpy"}
INTERNAL = dict(INTERNAL_NRT, _nrt=False)

def heal_kernel_cache():
    """Make numba's on-disk kernel cache heal instead of failing a render: an index (.nbi) or
    data (.nbc) file that is truncated, empty or garbage (any error unpickling it: EOFError,
    UnpicklingError, ValueError...) is removed and read as a cache miss, so the kernel is compiled
    again and its entry rewritten. One warning line per process on stderr. Installed when this
    module is imported (every module with kernels imports it)."""
    import sys
    from numba.core import caching
    cls = caching.IndexDataCacheFile
    if getattr(cls, "_raster_heals", False):
        return
    load_index, load_data = cls._load_index, cls._load_data
    warned = []

    def drop(path, exc):
        try:
            os.unlink(path)
        except OSError:
            pass
        if not warned:
            warned.append(path)
            sys.stderr.write(f"raster: warning: {path}: unreadable kernel cache entry "
                             f"({type(exc).__name__}); dropped, the kernel is compiled again\n")

    def _load_index(self):
        try:
            return load_index(self)
        except Exception as e:  # noqa: BLE001 - any unreadable index is a miss
            drop(self._index_path, e)
            return {}

    def _load_data(self, name):
        try:
            return load_data(self, name)
        except OSError:
            raise                   # numba's own "file removed meanwhile" case
        except Exception as e:  # noqa: BLE001 - any unreadable entry is a miss
            drop(self._data_path(name), e)
            return None

    cls._load_index, cls._load_data = _load_index, _load_data
    cls._raster_heals = True


heal_kernel_cache()

_seen: dict = {}          # (name, signature) -> {"seconds": float, "source": "compiled"|"cache"}
_used: set = set()        # (name, signature) used since the last reset_used()
_new: set = set()         # variants first compiled/loaded since the last reset_used()
_jit_total = [0.0]        # seconds spent compiling/loading in this process


_target = {"ready": False, "no_blas": False}


def _refresh_target():
    """numba's full CPU target set-up (typing and target registries, the BLAS-backed functions
    unless init_target_without_blas() asked for none): what compiling a kernel needs."""
    import sys
    from numba.core.registry import cpu_target
    if _target["ready"]:
        return
    # cffi likewise: numba's cffi typing imports cffi and pycparser (~40 ms) for kernels that
    # call cffi functions, which the renderer has none of
    hidden = [name for name in ("scipy.linalg.cython_blas", "cffi")
              if _target["no_blas"] and name not in sys.modules]
    for name in hidden:
        sys.modules[name] = None        # "import <name>" raises ImportError
    try:
        cpu_target.target_context.refresh()
    finally:
        for name in hidden:
            del sys.modules[name]
    if _target["no_blas"]:
        _plain_shape_errors()
    _target["ready"] = True


def _plain_shape_errors():
    """An array assigned to a slice (a[i:j] = b) checks the shapes, and numba's CPU message for a
    mismatch formats both shapes with its string functions: compiling that error path (str,
    repr, concatenation of integers) costs ~1 s of a cold start, for a message no render ever
    shows. The command-line processes (init_target_without_blas) use numba's generic message
    instead ("cannot assign slice from input of different size")."""
    from numba.core.typing.templates import builtin_registry
    from numba.np import arrayobj
    for t in builtin_registry.functions:
        if getattr(t, "key", None) is arrayobj.raise_with_shape_context and \
                t._overload_func is arrayobj.ol_raise_with_shape_context_cpu:
            t._overload_func = staticmethod(arrayobj.ol_raise_with_shape_context_generic)


def lazy_cache_loads():
    """Load cached kernels without numba's target set-up. numba refreshes its whole CPU target
    (imports and installs every typing and lowering registry: ~0.3 s of a warm process, and the
    BLAS bindings with SciPy) before it loads a kernel from its on-disk cache, though a cached
    kernel is machine code that needs only the runtime (NRT) it calls into. Here a load
    initialises the runtime alone; on a miss the full set-up runs before numba compiles.
    Installed when this module is imported."""
    from numba.core import caching
    from numba.core.runtime import nrt
    cls = caching.Cache
    if getattr(cls, "_raster_lazy", False):
        return

    def load_overload(self, sig, target_context):
        if _target["ready"]:
            target_context.refresh()        # numba's own path (cheap once set up)
        nrt.rtsys.initialize(target_context)
        res = None
        with self._guard_against_spurious_io_errors():
            res = self._load_overload(sig, target_context)
        if res is None:
            _refresh_target()               # a miss: the compile that follows needs it all
        return res

    cls.load_overload = load_overload
    cls._raster_lazy = True


lazy_cache_loads()


def typeof_arrays_without_numpy_ma():
    """numba types an ndarray argument only after checking it is no numpy.ma.MaskedArray, and
    that check imports numpy.ma (~40 ms: its docstrings are built from inspect.signature) in
    every process that calls a kernel. No masked array exists before numpy.ma is imported, so
    until then the check is skipped; afterwards numba's own function runs. Installed when this
    module is imported."""
    import sys
    from numba.core import types
    from numba.core.typing.typeof import typeof_impl
    from numba.np import numpy_support
    own = typeof_impl.dispatch(np.ndarray)
    if getattr(own, "_raster_no_ma", False):
        return

    def typeof_ndarray(val, c):
        if "numpy.ma" in sys.modules:
            return own(val, c)
        try:
            dtype = numpy_support.from_dtype(val.dtype)
        except numba.core.errors.NumbaNotImplementedError:
            return own(val, c)                          # numba's own error message
        return types.Array(dtype, val.ndim, numpy_support.map_layout(val),
                           readonly=not val.flags.writeable)

    typeof_ndarray._raster_no_ma = True
    typeof_impl.register(np.ndarray)(typeof_ndarray)


typeof_arrays_without_numpy_ma()


def lazy_function_caches():
    """Make a kernel's on-disk cache handle when the kernel is first compiled or loaded, not
    when the module defining it is imported. numba's FunctionCache finds and checks the cache
    folder (it creates and removes a temporary file there to see it is writable) for each of
    the ~140 kernels a render's imports define, though a frame loads only its ~12 from the
    cache. Only this package's kernels; installed when this module is imported."""
    from numba.core import caching
    from numba.core.dispatcher import Dispatcher
    if getattr(Dispatcher, "_raster_lazy_cache", False):
        return
    own = Dispatcher.enable_caching

    class LazyCache:
        def __init__(self, py_func):
            self._py_func, self._real = py_func, None

        def __getattr__(self, name):        # load_overload, save_overload, flush, cache_path
            if self._real is None:
                self._real = caching.FunctionCache(self._py_func)
            return getattr(self._real, name)

    def enable_caching(self):
        if getattr(self.py_func, "__module__", "").startswith("rasterizer."):
            self._cache = LazyCache(self.py_func)
        else:
            own(self)

    Dispatcher.enable_caching = enable_caching
    Dispatcher._raster_lazy_cache = True


lazy_function_caches()


def _stub_numba_envs():
    """A cached kernel holds the environments (globals and constants for the Python objects it
    may touch) of every function linked into it, numba's own included; loading one imports the
    module of each, and numba.np.arrayobj (with the string, hashing and sorting modules it
    pulls in) costs ~30-40 ms of the first frame. Machine code compiled in nopython mode reads
    an environment's constants, never its globals (object mode does; no kernel here uses it),
    and numba itself saves a kernel without such an environment when the collector freed it
    before the save. So an environment without constants of a numba module not imported yet
    is rebuilt with a globals dict that names the module only; anything else by numba."""
    from numba.core import environment
    own = environment._rebuild_env
    if getattr(own, "_raster_stub", False):
        return

    def _rebuild_env(modname, consts, env_name):
        if consts or not (modname or "").startswith("numba.") or modname in sys.modules or \
                environment.lookup_environment(env_name) is not None:
            return own(modname, consts, env_name)
        env = environment.Environment({"__name__": modname})
        env.env_name = env_name
        environment.Environment._memo[env_name] = env
        return env

    _rebuild_env._raster_stub = True
    environment._rebuild_env = _rebuild_env


def fast_target_flags():
    """numba looks each overload up in a cache keyed by, among others, the compile flags
    (a TargetConfig), whose hash and equality build a dict of all ~40 options through
    properties on every lookup: ~6 % of a cold start's compile time. The hash is that of the
    sorted option names (constant per class) and two flag sets with the same explicitly set
    values are equal; both answered here without building the dicts, anything else by numba
    (same results). Installed when this module is imported."""
    from numba.core.targetconfig import TargetConfig
    own_eq = TargetConfig.__eq__
    if getattr(own_eq, "_raster_fast", False):
        return
    hashes: dict = {}

    def __hash__(self):
        cls = type(self)
        h = hashes.get(cls)
        if h is None:
            h = hashes[cls] = hash(tuple(sorted(self.values())))
        return h

    def __eq__(self, other):
        if self is other or (type(other) is type(self) and self._values == other._values):
            return True
        return own_eq(self, other)

    __eq__._raster_fast = True
    TargetConfig.__hash__, TargetConfig.__eq__ = __hash__, __eq__


fast_target_flags()


def _plain_error_messages():
    """numba formats the message of every typing or lowering error it raises, most of which it
    catches itself while it tries overloads, through colorama when that is installed: each
    message wraps and unwraps sys.stdout and sys.stderr (~3 % of a cold start). The messages'
    text is kept, without the terminal colours."""
    from numba.core import errors

    class Plain(errors._DummyColorScheme):
        def _same(self, msg):
            return msg
        code = errmsg = filename = indicate = highlight = reset = _same

    errors._termcolor_inst = Plain()


def own_process():
    """Trim numba for a process that runs only this package's kernels: the `raster` command
    (env.OWN_PROCESS, set by its entry point), applied when this module is imported there.
    - numba's target is set up without BLAS (init_target_without_blas);
    - numba's "numba:llvm_lock" events are switched off: two Python events around each LLVM
      call (~2,300 calls load a frame's cached kernels), which only time numba's own compiles;
    - the entry points of every installed distribution are not scanned for numba extensions
      at the first kernel call: these kernels use none;
    - numba's own modules that cached kernels name only for unused globals are not imported
      (_stub_numba_envs);
    - numba's error messages, mostly raised and caught inside its overload search, are made
      without terminal colours (_plain_error_messages)."""
    import llvmlite.binding as ll
    from numba.core import entrypoints
    init_target_without_blas()
    lock = ll.ffi.lib._lock
    for acq, rel in list(getattr(lock, "_cblist", ())):
        if getattr(acq, "__module__", "") == "numba.core.base":
            ll.ffi.unregister_lock_callback(acq, rel)
    entrypoints._already_initialized = True
    _stub_numba_envs()
    _plain_error_messages()


def init_target_without_blas():
    """Set numba's CPU target up without its BLAS/LAPACK bindings, when it is set up: the first
    compile of the process (cached kernels load without it, see lazy_cache_loads) would import
    scipy.linalg for numba's np.dot/linalg support when SciPy is installed, 0.2-0.3 s. The
    renderer's kernels use no BLAS, so command-line processes (cli, the cold-start helper) call
    this first: scipy.linalg.cython_blas is hidden while the target is set up (numba then leaves
    out its BLAS-backed functions) and visible again afterwards, for anything else in the
    process. Library users are not affected: import rasterizer does not call it."""
    _target["no_blas"] = True


if _env.OWN_PROCESS:
    own_process()


def clock() -> float:
    """perf_counter() minus all JIT compile/cache-load time so far: stage timers built on it
    report execution time only, even on a frame that had to compile."""
    return time.perf_counter() - _jit_total[0]


def _signature(args):
    return tuple(numba.typeof(a) for a in args)


def _cheap_key(args):
    # what numba dispatches on, without numba.typeof (~6 us per argument): numba's own C
    # fingerprint of the argument tuple (types, ranks, layouts, read-only flags, tuple contents;
    # ~0.2 us for a whole kernel's arguments); values it has no fingerprint for fall back to
    # dtype, rank, layout and read-only flag
    try:
        return _fingerprint(args)
    except (NotImplementedError, ValueError, TypeError):
        return tuple((a.dtype.num, a.ndim, a.flags.c_contiguous, a.flags.writeable)
                     if isinstance(a, np.ndarray) else type(a) for a in args)


_keys: dict = {}          # (name, cheap key) -> ((name, signature string), signature)


_deferred: list = []      # [_Helper]: helper processes and the kernels they compile


class _Helper:
    def __init__(self, process, prefixes):
        self.process = process
        self.prefixes = tuple(prefixes)
        self.done = set()                     # kernel names it reported finished
        self.plan = None                      # the names it will compile, once it said so
        self.cv = threading.Condition()

    def owes(self, name) -> bool:
        """Whether the helper has still to compile `name` (or may: no plan yet)."""
        return name.startswith(self.prefixes) and name not in self.done and \
            (self.plan is None or name in self.plan)


def defer(process, prefixes):
    """Kernels whose name starts with one of `prefixes` are being compiled into the on-disk cache
    by `process` (a subprocess.Popen; rasterizer.frame.precompile), which reports each one it finished
    through helper_done(): before compiling one of them here, wait until the helper has it (or
    has exited), so the variant is loaded instead of compiled twice. The wait counts as JIT
    compile time. -> a handle for helper_done."""
    h = _Helper(process, prefixes)
    _deferred.append(h)
    return h


def helper_plan(handle, names):
    """The helper process will compile the kernels `names` next: kernels of its prefixes in
    none of its plans are not waited for."""
    with handle.cv:
        handle.plan = (handle.plan or set()) | set(names)
        handle.cv.notify_all()


def helper_done(handle, name):
    """The helper process finished compiling kernel `name` (None: it exited)."""
    with handle.cv:
        if name is not None:
            handle.done.add(name)
        handle.cv.notify_all()
    if name is not None:
        report_progress(name, "helper", 0.0)


def _wait_for_helpers(name):
    for h in list(_deferred):
        if not h.owes(name):
            continue
        t0 = time.perf_counter()
        with h.cv:
            ok = h.cv.wait_for(lambda: not h.owes(name) or h.process.poll() is not None,
                               timeout=600)
        if not ok:                  # stuck: compile here instead
            h.process.kill()
        if h.process.poll() is not None:
            _deferred.remove(h)
        dt = time.perf_counter() - t0
        if dt > 1e-3:
            key = ("precompile.helper", f"wait {len(_seen)}")
            _seen[key] = {"seconds": dt, "source": "compiled"}
            _new.add(key)
            _jit_total[0] += dt


def helpers_running() -> bool:
    """Whether any cold-start helper process is registered (defer); False: deferred() is
    False for every kernel."""
    return bool(_deferred)


_helper_process = [False]


def cold_start() -> bool:
    """A cold start is under way: this process started a cold-start helper process
    (helpers_running) or is that helper (set by rasterizer.frame.precompile)."""
    return _helper_process[0] or bool(_deferred)


def deferred(name) -> bool:
    """True when a helper process is (still) to compile kernel `name`."""
    return any(h.owes(name) for h in _deferred)


try:
    import fcntl
except ImportError:         # not POSIX: no inter-process lock
    fcntl = None


class _CompileLock:
    """Exclusive inter-process lock per kernel name in the cache folder, held while a variant is
    compiled (or loaded). numba's cache index is not safe against two processes saving different
    variants of one function at the same time (both pick the same data file name, so one index
    entry can end up pointing at the other's code); with the lock the second process waits and
    then loads the first one's variant from the cache. Kernels of different names share no
    cached callee with a different signature, so they need not wait for each other (the
    cold-start helper process relies on that)."""

    def __init__(self, name):
        self.fd = None
        if fcntl is None or not _env.CACHE_DIR:
            return
        try:
            self.fd = os.open(os.path.join(_env.CACHE_DIR, f".compile-{name}.lock"),
                              os.O_CREAT | os.O_RDWR, 0o644)
            fcntl.flock(self.fd, fcntl.LOCK_EX)
        except OSError:
            self.close()

    def close(self):
        if self.fd is not None:
            try:
                os.close(self.fd)       # closing releases the flock
            finally:
                self.fd = None


def call(name, dispatcher, *args):
    ck = (name, _cheap_key(args))
    hit = _keys.get(ck)
    if hit is None:
        sig = _signature(args)
        hit = _keys[ck] = ((name, str(sig)), sig)
    key, sig = hit
    if key not in _seen:
        compile_variant(name, dispatcher, sig, key)
    _used.add(key)
    return dispatcher(*args)


def call_parallel(name, kernel, workers, *args):
    """kernel(state, w, *args) on `workers` threads of the worker pool (rasterizer.core.sched)."""
    from rasterizer.core import sched
    compile_parallel(name, kernel, *args)
    sched.POOL.run(kernel, args, workers)


def compile_parallel(name, kernel, *args):
    """Compile (or load) the variant call_parallel(name, kernel, ..., *args) runs; count it used."""
    from rasterizer.core import sched
    ck = (name, _cheap_key(args))
    hit = _keys.get(ck)
    if hit is None:
        sig = (numba.typeof(sched.new_state()), numba.typeof(0)) + _signature(args)
        hit = _keys[ck] = ((name, str(sig)), sig)
    key, sig = hit
    if key not in _seen:
        compile_variant(name, kernel, sig, key)
    _used.add(key)


def compile_variant(name, dispatcher, sig, key=None):
    """Compile (or load from the cache) dispatcher's variant for the argument types `sig`,
    timed and under the inter-process lock; -> numba's CompileResult."""
    sig = tuple(sig)
    key = key or (name, str(sig))
    if key in _seen:
        _used.add(key)
        return dispatcher.overloads[sig]
    if _deferred:
        _wait_for_helpers(name)
    hits = sum(dispatcher.stats.cache_hits.values())
    t0, c0 = time.perf_counter(), time.thread_time()
    lock = _CompileLock(name.split("/")[0])
    try:
        dispatcher.compile(sig)
    finally:
        lock.close()
    dt = time.perf_counter() - t0
    source = "cache" if sum(dispatcher.stats.cache_hits.values()) > hits else "compiled"
    _seen[key] = {"seconds": dt, "source": source, "cpu": time.thread_time() - c0}
    if os.environ.get("RASTER_JIT_TRACE"):
        with open(os.environ["RASTER_JIT_TRACE"], "a") as fh:
            fh.write(f"{os.getpid()} {name} {source} {t0:.3f} {t0 + dt:.3f} {_seen[key]['cpu']:.3f}\n")
    _new.add(key)
    _used.add(key)
    _jit_total[0] += dt
    report_progress(name, source, dt)
    return dispatcher.overloads[sig]


_progress: list = []        # callbacks fn(kernel name, "compiled"|"cache"|"helper", seconds)


def on_progress(fn):
    """fn(kernel name, source, seconds) after each kernel variant is compiled or loaded here
    ("compiled", "cache") or by the cold-start helper process ("helper")."""
    _progress.append(fn)


def off_progress(fn):
    """Stop calling fn (registered with on_progress)."""
    if fn in _progress:
        _progress.remove(fn)


def report_progress(name, source, seconds):
    for fn in list(_progress):
        fn(name, source, seconds)


def mark_used(keys):
    """Count variants compiled earlier (their (name, signature string) keys) as used by the
    current frame."""
    _used.update(keys)


def reset_used():
    _used.clear()
    _new.clear()


def new_variants():
    """Variants compiled or loaded from the cache since reset_used()."""
    return sorted(_new)


def used_variants():
    """[(kernel name, signature string)] used since reset_used(), sorted."""
    return sorted(_used)


def jit_times(keys=None):
    """(compile seconds, cache-load seconds) over the given variant keys (default: all seen)."""
    keys = _seen.keys() if keys is None else keys
    comp = sum((_seen[k]["seconds"] for k in keys if k in _seen and _seen[k]["source"] == "compiled"), 0.0)
    load = sum((_seen[k]["seconds"] for k in keys if k in _seen and _seen[k]["source"] == "cache"), 0.0)
    return comp, load


def seen():
    return dict(_seen)


def records(keys):
    """[{"kernel", "source", "seconds"}] of the given variant keys (see new_variants)."""
    return [{"kernel": k[0], "source": _seen[k]["source"], "seconds": round(_seen[k]["seconds"], 4),
             "cpu_s": round(_seen[k].get("cpu", 0.0), 4)} for k in keys if k in _seen]
