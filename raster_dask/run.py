"""The client side: submit tasks whose file blobs are Dask tasks of their own (one per content
hash, shared by every task that needs the file, recomputable when a worker dies), collect results
as they complete, tally per-worker work, cancel everything on Ctrl-C.

Lost workers are Dask's business: the scheduler reassigns the tasks a dead worker held (up to
distributed.scheduler.allowed-failures deaths per task), and a task that raised is retried
`retries` times on any worker. A scene or render error comes back as a value and is not retried.
"""
from __future__ import annotations

import dataclasses
import math
import pickle
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from . import worker
from .cluster import ClusterError

NO_WORKER_TIMEOUT = 60.0       # seconds without any worker before a run gives up


@dataclass
class Task:
    index: int                 # position of the result
    fn: object                 # a function of raster_dask.worker
    job: dict                  # its payload; job["bundle"] is the scene bundle
    local: dict                # sha256 -> local file with that content
    frames: int = 1            # frames it renders (for frames/s)
    # several scenes in one task (worker.render_images): job["items"] are their jobs, parts the
    # index of each; on_result is then called once per item, with a Task of that index
    parts: list | None = None


@dataclass
class WorkerTally:
    host: str | None = None
    pids: set = field(default_factory=set)
    tasks: int = 0
    frames: int = 0
    busy_s: float = 0.0


class Runner:
    """Submit Tasks; on_result(task, result_dict) is called in this thread as each finishes."""

    def __init__(self, client, on_result, retries=2, on_progress=None):
        self.client = client
        self.on_result = on_result
        self.on_progress = on_progress
        self.retries = retries
        self.run_id = uuid.uuid4().hex[:10]
        self.blob_futures: dict = {}
        self.pending: dict = {}            # future key -> (future, task)
        from distributed import as_completed
        self.ac = as_completed(loop=client.loop)
        self.blob_bytes = 0
        self.result_bytes = 0
        self.payload_bytes = 0
        self.tasks_submitted = 0
        self.scenes_submitted = 0              # jobs (a batch task carries several)
        self.workers: dict = {}
        self._last_worker_seen = time.monotonic()
        self._last_check = 0.0

    def _blob(self, sha: str, path) -> object:
        fut = self.blob_futures.get(sha)
        if fut is None:
            data = Path(path).read_bytes()
            self.blob_bytes += len(data)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")           # "large object in task graph"
                fut = self.client.submit(worker.blob, data, key=f"raster-blob-{sha}", pure=False,
                                         retries=self.retries)
            self.blob_futures[sha] = fut
        return fut

    def submit(self, task: Task):
        items = task.job["items"] if task.parts is not None else [task.job]
        for job in items:
            # so that worker-side errors name the client's files
            job.setdefault("origins", {rel: str(task.local[sha])
                                       for rel, sha in job["bundle"].files})
        shas = sorted({sha for job in items for sha in job["bundle"].blobs()})
        if task.parts is not None:
            task.job["shas"] = shas
        blobs = [self._blob(sha, task.local[sha]) for sha in shas]
        name = task.fn.__name__.replace("_", "-")
        fut = self.client.submit(task.fn, task.job, *blobs, pure=False, retries=self.retries,
                                 key=f"raster-{name}-{self.run_id}-{task.index}")
        self.pending[fut.key] = (fut, task)
        self.ac.add(fut)
        self.tasks_submitted += 1
        self.scenes_submitted += len(items)
        self.payload_bytes += len(pickle.dumps(task.job, protocol=pickle.HIGHEST_PROTOCOL))
        self.drain(block=False)

    def _handle(self, fut):
        _, task = self.pending.pop(fut.key)
        try:
            res = fut.result()
        except Exception as e:  # noqa: BLE001 - the task's own error after retries, or lost
            res = {"ok": False, "exit_code": 1,
                   "error": f"task failed on the cluster: {type(e).__name__}: "
                            f"{' '.join(str(e).split())}"}
        fut.release()
        if task.parts is None:
            pieces = [(task, res)]
        else:           # a batch: each item's result, or the task's failure for every item
            per = res["results"] if res.get("ok") else [res] * len(task.parts)
            pieces = [(dataclasses.replace(task, index=i, job=job, parts=None, frames=1), r)
                      for i, job, r in zip(task.parts, task.job["items"], per)]
        w = res.get("worker") or {}
        if w.get("address"):
            t = self.workers.setdefault(w["address"], WorkerTally(host=w.get("host")))
            t.pids.add(w.get("pid"))
            t.tasks += 1
            t.frames += sum(p.frames for p, r in pieces if r.get("ok"))
            t.busy_s += float(res.get("seconds", 0.0))
        for part, r in pieces:
            self.result_bytes += len(r.get("data", b"")) + sum(len(x) for x in r.get("frames", ()))
            self.on_result(part, r)
            if self.on_progress is not None:
                self.on_progress(part, r)

    def _watch_workers(self):
        now = time.monotonic()
        if now - self._last_check < 2.0:
            return
        self._last_check = now
        try:
            n = len(self.client.nthreads())
        except Exception:  # noqa: BLE001 - a scheduler hiccup: check again later
            return
        if n:
            self._last_worker_seen = now
        elif now - self._last_worker_seen > NO_WORKER_TIMEOUT:
            raise ClusterError(f"no Dask worker connected for {NO_WORKER_TIMEOUT:.0f} s; "
                               f"{len(self.pending)} task(s) not done")

    def drain(self, block=True):
        """Handle finished tasks; with block, until none is pending."""
        while self.pending:
            batch = self.ac.next_batch(block=False)
            for fut in batch:
                self._handle(fut)
            if not block:
                return
            if not batch:
                self._watch_workers()
                time.sleep(0.02)

    def cancel(self):
        """Cancel every task of this run on the cluster. File blobs are only released: another
        client of the same cluster may share them (their keys are content hashes)."""
        futs = [f for f, _ in self.pending.values()]
        self.pending.clear()
        if futs:
            try:
                self.client.cancel(futs, force=True)
            except Exception:  # noqa: BLE001 - the cluster is going away anyway
                pass
        self.close()

    def close(self):
        for f in self.blob_futures.values():
            try:
                f.release()
            except Exception:  # noqa: BLE001
                pass
        self.blob_futures.clear()

    def worker_summary(self) -> dict:
        """Per worker that returned results: host, pids, tasks, frames, busy seconds and whether
        it was still connected at the end (False: lost during the run)."""
        try:
            alive = set(self.client.nthreads())
        except Exception:  # noqa: BLE001 - scheduler gone: report what we know
            alive = set(self.workers)
        return {a: {"host": t.host, "pids": sorted(p for p in t.pids if p is not None),
                    "tasks": t.tasks, "frames": t.frames, "busy_s": round(t.busy_s, 4),
                    "connected": a in alive}
                for a, t in sorted(self.workers.items())}

    def traffic(self) -> dict:
        n = max(1, self.tasks_submitted)
        return {"tasks": self.tasks_submitted, "scenes": self.scenes_submitted,
                "blob_bytes": self.blob_bytes,
                "payload_bytes": self.payload_bytes, "result_bytes": self.result_bytes,
                "payload_bytes_per_task": self.payload_bytes / n,
                "blob_bytes_per_task": self.blob_bytes / n,
                "result_bytes_per_task": self.result_bytes / n}


class Batcher:
    """Scenes (one job each, for worker.render_images) grouped into tasks as they arrive.
    Guided sizes: ~1/3 of a worker's share of what is left, at most `cap`, ramping up from 2
    so that every worker starts at once; a group is also sent when its first scene has waited
    `wait_s` (a client slow to check the next scenes). Near the end tasks are single scenes, so
    workers finish together."""

    def __init__(self, runner: Runner, fn, total: int, workers: int, cap: int = 8,
                 wait_s: float = 0.1):
        self.runner, self.fn, self.cap, self.wait_s = runner, fn, cap, wait_s
        self.workers = max(1, int(workers))
        self.left = int(total)             # scenes not yet given to add() or skip()
        self.sent = 0                      # tasks submitted
        self.items: list = []              # (index, job, local) waiting for a task
        self.t_first = 0.0

    def _size(self) -> int:
        share = math.ceil((len(self.items) + self.left) / (3 * self.workers))
        return max(1, min(self.cap, share, 2 * (self.sent // self.workers + 1)))

    def skip(self):
        """A scene that needs no task (failed on the client, or up to date)."""
        self.left -= 1
        if self.items and time.monotonic() - self.t_first > self.wait_s:
            self.flush()

    def add(self, index: int, job: dict, local: dict):
        self.left -= 1
        if not self.items:
            self.t_first = time.monotonic()
        self.items.append((index, job, local))
        if len(self.items) >= self._size() or time.monotonic() - self.t_first > self.wait_s:
            self.flush()

    def flush(self):
        if not self.items:
            return
        items, self.items = self.items, []
        local = {}
        for _, _, loc in items:
            local.update(loc)
        self.runner.submit(Task(items[0][0], self.fn, {"items": [j for _, j, _ in items]},
                                local, frames=len(items), parts=[i for i, _, _ in items]))
        self.sent += 1
