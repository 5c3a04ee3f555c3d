"""Running a frame's parallel phases: a pool of worker threads, a shared work counter, a gate.

numba's prange splits its iterations statically (one contiguous share per thread on the omp and
workqueue layers; set_parallel_chunksize rebalances only on TBB) and ends with a join that waits
for every thread: a thread that loses its core for a moment holds up its whole share, and one
that has not been scheduled yet holds up the frame. Here a parallel phase is a `nogil` kernel
`fn(state, w, *args)` that every worker runs: it takes the next work item (a tile, a chunk of
triangles) from a shared counter (`fetch_add`, an LLVM atomicrmw) until none is left, so a
descheduled worker delays at most the item it holds. The calling thread is worker 0; the others
are pool threads that sleep on a queue between phases (they never spin). When the calling
thread runs out of items it closes the gate: workers that had not entered yet (not scheduled
in time) leave at once when they do, and only workers that entered are waited for. Which worker
takes an item never changes what the item writes (each tile writes only its own pixels), so
images are bitwise identical for any thread count.

`order_tiles()` is the kernel of the tile loop's list (tiles.loop.tile_order): tiles by estimated
cost, split so that the two ends of the list (take_two_ended) finish together.

`cycles()` reads the CPU's time-stamp counter (llvm.readcyclecounter) for the optional per-phase
profile of the tile loop; `cycles_per_second()` calibrates it against perf_counter.
"""
from rasterizer.core import env as _env  # noqa: F401

import queue
import threading
import time

import numpy as np

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def fetch_add(typingctx, arr, index, value):
    """old = arr[index]; arr[index] += value, atomically (sequentially consistent); -> old.
    arr: a C-contiguous int64 array, index and value: integers."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64 and arr.layout == "C"
            and isinstance(index, types.Integer) and isinstance(value, types.Integer)):
        return None
    sig = types.int64(arr, index, value)

    def codegen(context, builder, signature, args):
        aryty, idxty, valty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = context.cast(builder, args[1], idxty, types.intp)
        val = context.cast(builder, args[2], valty, types.int64)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [idx])
        return builder.atomic_rmw("add", ptr, val, "seq_cst")

    return sig, codegen


@intrinsic
def cycles(typingctx):
    """The CPU time-stamp counter (llvm.readcyclecounter): int64 ticks at a constant rate."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


@njit(cache=True)
def read_cycles():
    """cycles() callable from Python (for calibration)."""
    return cycles()


_RATE = []


def cycles_per_second() -> float:
    """Ticks of cycles() per second, measured once per process over ~20 ms of perf_counter."""
    if not _RATE:
        c0 = read_cycles()
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 0.02:
            pass
        c1 = read_cycles()
        t1 = time.perf_counter()
        _RATE.append((c1 - c0) / (t1 - t0) if c1 > c0 else 0.0)
    return _RATE[0]


# ---------------------------------------------------------------------------------------------
# the gate and the pool
# ---------------------------------------------------------------------------------------------
GATE = 0                # state[GATE]: workers that entered (+ CLOSED once closed)
NEXT = 8                # state[NEXT]: the next work item (own cache line)
CLOSED = 1 << 40
STATE_SIZE = 16


@njit(no_cpython_wrapper=True, no_cfunc_wrapper=True, nogil=True, cache=True)
def enter(state):
    """A worker's first step: True if it may take items (the gate is still open)."""
    return fetch_add(state, GATE, 1) < CLOSED


@njit(nogil=True, cache=True)
def close(state):
    """Close the gate -> the number of workers that entered before it closed."""
    return fetch_add(state, GATE, CLOSED)


BACK = 1 << 32           # state[NEXT]'s high half: items taken from the end of the list


@njit(no_cpython_wrapper=True, no_cfunc_wrapper=True, nogil=True, cache=True, _nrt=False)
def take_two_ended(state, w, n):
    """The next of n items for worker w, or -1 when none is left. Even workers take items
    0, 1, .. from the front, odd ones n-1, n-2, .. from the back, counted in the two halves of
    state[NEXT] by one atomic add (so front and back never hand out the same item); an order
    that is the same every frame then gives each worker mostly the same items every frame."""
    if w % 2 == 0:
        old = fetch_add(state, NEXT, 1)
    else:
        old = fetch_add(state, NEXT, BACK)
    f = old & (BACK - 1)
    b = old >> 32
    if f + b >= n:
        return -1
    return f if w % 2 == 0 else n - 1 - b


def new_state():
    return np.zeros(STATE_SIZE, np.int64)


class Pool:
    """Worker threads for the parallel phases (created on first use, kept for the process)."""

    def __init__(self):
        self._threads = []
        self._queues = []
        self._lock = threading.Lock()          # one phase at a time (renders from several threads)
        self._cv = threading.Condition()
        self._done = {}                        # id(state) -> workers done after entering
        self._errors = []
        self.last_entered = 0                  # workers that entered the last phase's gate

    def _grow(self, n):
        while len(self._threads) < n:
            q = queue.SimpleQueue()
            t = threading.Thread(target=self._loop, args=(q,), daemon=True,
                                 name=f"raster-worker-{len(self._threads) + 1}")
            self._queues.append(q)
            self._threads.append(t)
            t.start()

    def _loop(self, q):
        while True:
            fn, state, w, args, key = q.get()
            try:
                entered = int(fn(state, w, *args))
            except BaseException as e:          # noqa: BLE001 - reported by run()
                entered = 1
                self._errors.append(e)
            if entered:                         # run() is waiting for this worker
                with self._cv:
                    self._done[key] += entered
                    self._cv.notify_all()

    def run(self, fn, args, workers):
        """fn(state, w, *args) on `workers` threads (this one is w = 0); returns when every
        worker that entered the gate is done. fn must be a nogil kernel that calls enter(state)
        first and returns whether it entered; workers that find the gate closed return at once,
        touching nothing."""
        state = new_state()
        workers = max(1, int(workers))
        if workers == 1:
            fn(state, 0, *args)
            self.last_entered = 1
            return
        with self._lock:
            self._grow(workers - 1)
            key = id(state)
            self._done[key] = 0
            for w in range(1, workers):
                self._queues[w - 1].put((fn, state, w, args, key))
            try:
                fn(state, 0, *args)
            finally:
                entered = int(close(state))     # this thread entered too
                with self._cv:
                    self._cv.wait_for(lambda: self._done[key] + 1 >= entered)
                    del self._done[key]
                self.last_entered = entered
            if self._errors:
                raise self._errors.pop()


POOL = Pool()


@njit(cache=True, inline="always")
def _stable_order_desc(key):
    # np.argsort(-key, kind="mergesort") as a bottom-up merge sort of indices: a stable order is
    # unique, so the result is the same; written out because numba's argsort costs ~2.5 s of
    # compile on a cold start for a list of at most a few thousand tiles
    n = key.shape[0]
    a = np.arange(n)
    b = np.empty(n, np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):
                if i < mid and (j >= hi or key[a[i]] >= key[a[j]]):
                    b[k] = a[i]
                    i += 1
                else:
                    b[k] = a[j]
                    j += 1
        a, b = b, a
        width *= 2
    return a


@njit(cache=True, error_model="numpy")
def order_tiles(bin_off, c0, c1, c2):
    # tile_order: cost = entries + 8 if any; the tiles by cost, dearest first (stable); the
    # split at the first tile (row-major) whose running cost reaches half the total; tiles
    # with no entries that are clean in c0, c1 and c2 left out
    n = bin_off.shape[0] - 1
    cost = np.empty(n, np.int64)
    for t in range(n):
        w = bin_off[t + 1] - bin_off[t]
        cost[t] = w + 8 if w > 0 else 0
    order = _stable_order_desc(cost)
    half2 = cost.sum() / 2.0
    half, run = 0, 0
    for t in range(n):
        run += cost[t]
        if run >= half2:
            half = t
            break
    out = np.empty(n, np.int64)
    k = 0
    for back in range(2):
        for i in range(n):
            t = order[i] if back == 0 else order[n - 1 - i]
            if cost[t] == 0 and c0[t] != 0 and c1[t] != 0 and c2[t] != 0:
                continue
            if (t <= half) == (back == 0):
                out[k] = t
                k += 1
    return out[:k]
