"""Stages called through the address table (rasterizer.core.stages) and the worker pool (sched).

invoke must call exactly the stage it was compiled against: wrong argument types fail at compile
time, a table that does not hold the stage (stale, or another stage's) raises instead of jumping
into the wrong code, and slots do not depend on which module was imported first. The pool's
gate: a frame never waits for a worker that had not started."""
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from rasterizer.core import sched, stages
from rasterizer.tiles import loop
from rasterizer.core.stages import invoke
from rasterizer.tiles.loop import S_NORMAL

ROOT = Path(__file__).resolve().parent.parent
F = np.float32


@njit
def _normal_via_table(tab, m, nrm, rgb):
    invoke(tab, S_NORMAL, (m, nrm, rgb))


@njit
def _normal_wrong_types(tab, m, nrm, rgb):
    invoke(tab, S_NORMAL, (m, nrm, rgb, m))


def test_invoke_calls_the_declared_stage():
    nrm = np.array([[0.0, 3.0], [0.0, 0.0], [2.0, 0.0]], F)
    rgb = np.zeros((3, 2), F)
    _normal_via_table(stages.table_for([loop.S_NORMAL]), 2, nrm, rgb)
    # (n + 1) / 2 of the unit normals (0, 0, 1) and (1, 0, 0)
    assert np.array_equal(rgb, np.array([[0.5, 1.0], [0.5, 0.5], [1.0, 0.5]], F))


def test_invoke_rejects_other_argument_types_at_compile_time():
    with pytest.raises(TypingError, match="stage shade.shade_normal"):
        _normal_wrong_types(stages.table_for([loop.S_NORMAL]), 1, np.zeros((3, 1), F),
                            np.zeros((3, 1), F))


def test_a_table_without_the_stage_raises_instead_of_calling_it():
    rgb = np.zeros((3, 1), F)
    with pytest.raises(RuntimeError, match="does not hold shade.shade_normal"):
        _normal_via_table(stages.table_for([loop.S_DEPTH]), 1, np.ones((3, 1), F), rgb)
    # another stage's entry in this slot: its tag does not match either
    tab = stages.table_for([loop.S_NORMAL]).copy()
    tab[2 * loop.S_NORMAL] = stages.address(loop.S_DEPTH)
    tab[2 * loop.S_NORMAL + 1] = stages.STAGES[loop.S_DEPTH].tag
    with pytest.raises(RuntimeError):
        _normal_via_table(tab, 1, np.ones((3, 1), F), rgb)
    assert not rgb.any()


def test_slots_do_not_depend_on_import_order():
    code = ("import sys; import importlib; [importlib.import_module(m) for m in sys.argv[1:]]; "
            "from rasterizer.core import stages; "
            "print([None if s is None else s.name for s in stages.STAGES])")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for order in (["rasterizer.tiles.loop", "rasterizer.front.setup"],
                  ["rasterizer.front.setup", "rasterizer.front.binning", "rasterizer.tiles.loop"],
                  ["rasterizer.front.setup"], ["rasterizer"]):
        out = subprocess.run([sys.executable, "-c", code, *order], capture_output=True,
                             text=True, env=env, check=True).stdout
        names = eval(out)
        assert len(names) == len(stages.SLOT_NAMES)
        assert all(n is None or n == want for n, want in zip(names, stages.SLOT_NAMES)), order


# ----------------------------------------------------------------------------- the pool

@njit(nogil=True)
def _count_items(state, w, n, owner):
    if not sched.enter(state):
        return False
    while True:
        i = sched.fetch_add(state, sched.NEXT, 1)
        if i >= n:
            break
        owner[i] = w
    return True


def test_pool_runs_every_item_exactly_once_on_the_workers():
    n = 500
    owner = np.full(n, -1, np.int64)
    sched.POOL.run(_count_items, (n, owner), 2)
    assert (owner >= 0).all() and set(np.unique(owner)) <= {0, 1}


def test_a_worker_that_has_not_started_is_not_waited_for():
    """The pool thread is held up (it cannot take the job before this test releases it): the
    calling thread does every item itself and returns without waiting for it; the late worker
    then finds the gate closed and touches nothing."""
    sched.POOL._grow(1)
    release = threading.Event()
    q = sched.POOL._queues[0]
    q.put((_block, None, 0, (release,), None))      # occupies the worker thread
    n = 64
    owner = np.full(n, -1, np.int64)
    t0 = time.perf_counter()
    sched.POOL.run(_count_items, (n, owner), 2)
    assert time.perf_counter() - t0 < 5
    assert (owner == 0).all()
    release.set()
    time.sleep(0.2)
    assert (owner == 0).all()


def _block(state, w, release):
    release.wait(30)
    return 0
