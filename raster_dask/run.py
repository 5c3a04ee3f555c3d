"""The client side: submit tasks whose file blobs are Dask tasks of their own (one per content
hash, shared by every task that needs the file, recomputable when a worker dies), collect results
as they complete, tally per-worker work, cancel everything on Ctrl-C.

Lost workers are Dask's business: the scheduler reassigns the tasks a dead worker held (up to
distributed.scheduler.allowed-failures deaths per task), and a task that raised is retried
`retries` times on any worker. A scene or render error comes back as a value and is not retried.
"""
from __future__ import annotations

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
        b = task.job["bundle"]
        # so that worker-side errors name the client's files
        task.job.setdefault("origins", {rel: str(task.local[sha]) for rel, sha in b.files})
        blobs = [self._blob(sha, task.local[sha]) for sha in b.blobs()]
        name = task.fn.__name__.replace("_", "-")
        fut = self.client.submit(task.fn, task.job, *blobs, pure=False, retries=self.retries,
                                 key=f"raster-{name}-{self.run_id}-{task.index}")
        self.pending[fut.key] = (fut, task)
        self.ac.add(fut)
        self.tasks_submitted += 1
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
        w = res.get("worker") or {}
        if w.get("address"):
            t = self.workers.setdefault(w["address"], WorkerTally(host=w.get("host")))
            t.pids.add(w.get("pid"))
            t.tasks += 1
            t.frames += task.frames if res.get("ok") else 0
            t.busy_s += float(res.get("seconds", 0.0))
        self.result_bytes += len(res.get("data", b"")) + sum(len(x) for x in res.get("frames", ()))
        self.on_result(task, res)
        if self.on_progress is not None:
            self.on_progress(task, res)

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
        return {"tasks": self.tasks_submitted, "blob_bytes": self.blob_bytes,
                "payload_bytes": self.payload_bytes, "result_bytes": self.result_bytes,
                "payload_bytes_per_task": self.payload_bytes / n,
                "blob_bytes_per_task": self.blob_bytes / n,
                "result_bytes_per_task": self.result_bytes / n}
