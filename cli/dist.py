"""The command-line side of distributed rendering: the --workers/--scheduler/--scheduler-file,
--shard and --resume options, folders of scenes, the resume manifest, a cluster-wide progress bar,
and the drivers that run render-batch, golden check, turntable and accuracy on Dask.

Nothing here imports Dask at module level: raster_dask (and through it dask.distributed) is
imported only when a distributed option is given.
"""
from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from pathlib import Path

import click

from .common import CliFailure, find_scenes, is_tty, stderr_console

MANIFEST = ".raster-manifest.json"
MANIFEST_SCHEMA = "raster.batch-manifest/1"


# ----------------------------------------------------------------------------- options

def _parse_shard(ctx, param, value):
    if value is None:
        return None
    try:
        i, n = (int(x) for x in value.split("/"))
    except ValueError:
        raise click.BadParameter(f"{value!r}: expected i/n, e.g. 1/4", ctx=ctx, param=param)
    if n < 1 or not 1 <= i <= n:
        raise click.BadParameter(f"{value!r}: need 1 <= i <= n", ctx=ctx, param=param)
    return i, n


def cluster_options(f):
    """--workers, --scheduler (RASTER_SCHEDULER) and --scheduler-file."""
    opts = [
        click.option("--workers", type=click.IntRange(1, 1024), default=None, metavar="N",
                     help="Render on an embedded Dask cluster of N single-threaded worker "
                          "processes on 127.0.0.1 (N = 1: in this process, no Dask)."),
        click.option("--scheduler", envvar="RASTER_SCHEDULER", default=None, metavar="ADDRESS",
                     help="Render on an existing Dask cluster (tcp://host:8786 or tls://...; "
                          "also RASTER_SCHEDULER). TLS: Dask's distributed.comm.tls config."),
        click.option("--scheduler-file", type=click.Path(dir_okay=False), default=None,
                     metavar="FILE", help="Render on the Dask cluster whose scheduler wrote FILE "
                                          "(dask scheduler --scheduler-file FILE)."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def shard_option(f):
    return click.option("--shard", callback=_parse_shard, default=None, metavar="I/N",
                        help="Render only share I of N (1-based) of the scenes: for CI matrices; "
                             "the N shards together render every scene once.")(f)


def resume_option(f):
    return click.option("--resume", is_flag=True,
                        help=f"Skip outputs whose entry in OUT_DIR/{MANIFEST} matches (same scene "
                             "data, asset bytes, overrides and renderer version, file intact).")(f)


def cap_workers(workers):
    """--workers N for the embedded cluster, at most the CPUs this process may use (but at least
    2, so that asking for a cluster gives one): each worker is a single-threaded process, so more
    of them than CPUs only adds start-up time, memory and semaphores. A capped N is said once on
    stderr."""
    if workers is None or workers <= 2:
        return workers
    from rasterizer.core.env import usable_cpus
    cap = max(2, usable_cpus())
    if workers > cap:
        click.echo(f"raster: note: --workers {workers} capped at {cap}: this process may use "
                   f"{usable_cpus()} CPU(s) and each worker renders on one", err=True)
        return cap
    return workers


class Dist:
    """Where to render: in this process (enabled False), a local cluster or a scheduler."""

    def __init__(self, workers=None, scheduler=None, scheduler_file=None):
        if scheduler and scheduler_file:
            raise click.UsageError("give --scheduler (or RASTER_SCHEDULER) or --scheduler-file, "
                                   "not both")
        if (workers or 1) > 1 and (scheduler or scheduler_file):
            raise click.UsageError("--workers starts a local cluster; it cannot be combined with "
                                   "--scheduler, RASTER_SCHEDULER or --scheduler-file")
        self.workers = cap_workers(workers)
        self.scheduler = scheduler or None
        self.scheduler_file = scheduler_file
        ctx = click.get_current_context(silent=True)
        self.from_env = bool(self.scheduler and ctx is not None and ctx.get_parameter_source(
            "scheduler") == click.core.ParameterSource.ENVIRONMENT)
        self.enabled = bool(self.scheduler or self.scheduler_file or (workers or 1) > 1)

    def where(self) -> str:
        if self.scheduler_file:
            return f"the cluster of {self.scheduler_file}"
        if self.scheduler:
            return self.scheduler
        return f"{self.workers} local workers"


@contextlib.contextmanager
def cluster(d: Dist):
    """A distributed.Client for `d`; connection problems become one-line CLI errors."""
    from raster_dask.cluster import ClusterError, connect, wait_for_workers
    try:
        with connect(d.workers, d.scheduler, d.scheduler_file) as client:
            wait_for_workers(client, 1)
            yield client
    except ClusterError as e:
        said = " (the address is RASTER_SCHEDULER's)" if d.from_env else ""
        raise CliFailure(f"{e}{said}", code=e.code) from None


# ----------------------------------------------------------------------------- scenes, shards

def expand_scenes(args) -> list[str]:
    """Scene arguments with every folder replaced by the *.yaml/*.yml files below it (sorted)."""
    out = []
    for a in args:
        p = Path(a)
        if p.is_dir():
            found = find_scenes(p)
            if not found:
                raise CliFailure(f"{a}: no *.yaml scenes in this folder", code=2)
            out += [str(s) for s in found]
        else:
            out.append(str(a))
    return out


def take_shard(items: list, shard, key=lambda x: x) -> list:
    """Share i of n: the items at positions i-1, i-1+n, ... of the list sorted by key (the order
    of the arguments does not matter; items keep their relative order)."""
    if shard is None:
        return list(items)
    i, n = shard
    order = sorted(range(len(items)), key=lambda k: (key(items[k]), k))
    mine = set(order[i - 1::n])
    return [x for k, x in enumerate(items) if k in mine]


# ----------------------------------------------------------------------------- manifest

MANIFEST_BYTES = 64 << 20           # a manifest is read only up to this size
_ENTRY_TYPES = {"key": str, "sha256": str, "scene": str, "triangles": int, "frame_ms": float}


def manifest_problem(doc) -> str | None:
    """What makes a parsed manifest unusable (its shape and types), or None when it is valid:
    {"schema": MANIFEST_SCHEMA, "outputs": {name: {key, sha256, scene, triangles, frame_ms}}}."""
    import math
    if not isinstance(doc, dict):
        return f"expected a JSON object, got {type(doc).__name__}"
    if doc.get("schema") != MANIFEST_SCHEMA:
        return f"schema is {doc.get('schema')!r}, expected {MANIFEST_SCHEMA!r}"
    outputs = doc.get("outputs")
    if not isinstance(outputs, dict):
        return "outputs: expected an object of output names"
    for name, e in outputs.items():
        if not isinstance(e, dict):
            return f"outputs.{name}: expected an object, got {type(e).__name__}"
        for k, t in _ENTRY_TYPES.items():
            v = e.get(k)
            ok = (isinstance(v, str) if t is str else
                  isinstance(v, int) and not isinstance(v, bool) and v >= 0 if t is int else
                  isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                  and v >= 0)
            if not ok:
                want = {str: "a string", int: "a whole number >= 0",
                        float: "a finite number >= 0"}[t]
                return f"outputs.{name}.{k}: expected {want}, got {v!r}"[:200]
    return None


def _output_sha256(path) -> str:
    """The sha256 of an output file (OSError when it is missing or unreadable; not an asset, so
    not under the asset loaders' checks)."""
    from rasterizer.scene.bundle import stream_sha256
    with open(path, "rb") as f:
        return stream_sha256(f)


class Manifest:
    """OUT_DIR/.raster-manifest.json: per output, the key it was rendered from (see
    rasterizer.scene.bundle.scene_key) and the SHA-256 of its bytes. Rewritten atomically, at most every
    `every` seconds while a batch runs and once at the end (also on Ctrl-C)."""

    def __init__(self, out_dir: Path, every=0.5):
        self.path = Path(out_dir) / MANIFEST
        self.every = every
        self.entries = {}
        self._dirty = False
        self._last = 0.0
        problem = self._load()
        if problem:                     # unusable: said once, ignored, rewritten at the end
            click.echo(f"raster: warning: {self.path}: {problem}; ignored (it is rebuilt)",
                       err=True)
            self._dirty = True

    def _load(self) -> str | None:
        """Read the manifest through the checked reader (a FIFO or a device is refused, not
        waited on); -> None when absent or valid (entries set), else what is wrong with it."""
        from rasterizer.core.files import BadFile, read_checked
        if not os.path.lexists(self.path):
            return None
        try:
            text = read_checked(self.path, MANIFEST_BYTES, "manifest").decode("utf-8")
            doc = json.loads(text)
        except BadFile as e:
            return e.message
        except UnicodeDecodeError:
            return "not UTF-8 text"
        except RecursionError:
            return "nested too deeply to be a manifest"
        except ValueError as e:
            return f"not JSON ({' '.join(str(e).split())})"
        why = manifest_problem(doc)
        if why:
            return why
        self.entries = dict(doc["outputs"])
        return None

    def fresh(self, name: str, key: str, out: Path):
        """The entry when `out` is up to date for `key`, else None."""
        e = self.entries.get(name)
        if not isinstance(e, dict) or e.get("key") != key:
            return None
        try:
            return e if _output_sha256(out) == e.get("sha256") else None
        except OSError:
            return None

    def record(self, name: str, key: str, data: bytes | None, out: Path, info: dict):
        import hashlib
        sha = hashlib.sha256(data).hexdigest() if data is not None else _output_sha256(out)
        self.entries[name] = {"key": key, "sha256": sha, **info}
        self._dirty = True
        self.flush(force=False)

    def drop(self, name: str):
        if self.entries.pop(name, None) is not None:
            self._dirty = True

    def flush(self, force=True):
        if not self._dirty or (not force and time.monotonic() - self._last < self.every):
            return
        from rasterizer.core.atomic import write_file
        from rasterizer.scene.bundle import renderer_version
        doc = {"schema": MANIFEST_SCHEMA, "renderer": renderer_version(),
               "outputs": dict(sorted(self.entries.items()))}
        text = json.dumps(doc, indent=1, sort_keys=False) + "\n"
        write_file(self.path, lambda t: Path(t).write_text(text, encoding="utf-8"))
        self._dirty = False
        self._last = time.monotonic()


# ----------------------------------------------------------------------------- progress

class ClusterProgress:
    """done/total, failures and frames/s across the cluster, on stderr when it is a terminal."""

    def __init__(self, what: str, total: int):
        from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                                   TimeElapsedColumn)
        self.t0 = time.perf_counter()
        self.frames = 0
        self.failed = 0
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("{task.fields[extra]}"), TimeElapsedColumn(),
                            console=stderr_console(), transient=True,
                            disable=not is_tty(sys.stderr))
        self.task = self.bar.add_task(what, total=total, extra="")

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        return self.bar.__exit__(*exc)

    def advance(self, ok=True, frames=1, n=1):
        self.frames += frames if ok else 0
        self.failed += 0 if ok else n
        dt = max(1e-9, time.perf_counter() - self.t0)
        extra = f"{self.frames / dt:.1f} frames/s" + (f"  {self.failed} failed" if self.failed else "")
        self.bar.update(self.task, advance=n, extra=extra)


def _error_text(e, out=None) -> str:
    if isinstance(e, OSError):
        return f"{getattr(e, 'filename', '') or out or ''}: {e.strerror or e}".lstrip(": ")
    return " ".join(str(e).split())


# ----------------------------------------------------------------------------- render-batch

class _Batch:
    """The bookkeeping of one render_batch: per-job results, manifest keys and progress."""

    def __init__(self, jobs, ov, assets, d: Dist, resume: bool, out_dir: Path):
        self.jobs, self.ov, self.assets, self.resume = jobs, ov, assets, resume
        self.manifest = Manifest(out_dir)
        self.results = [{"scene": p, "output": None, "ok": False} for p, _, _ in jobs]
        self.keys = {}
        self.info = {"skipped": 0}
        self.bar = ClusterProgress(f"rendering on {d.where()}" if d.enabled else "rendering",
                                   len(jobs))

    def prepared(self, i):
        """(checked scene, bundle, local files, key) of job i, or None (failed / up to date).
        The client's checks: YAML, every key and value, every file located (check_scene) and
        hashed; mesh contents and the resource budget are checked where the scene is loaded."""
        from rasterizer.scene import bundle as bmod
        from rasterizer.frame import output
        from rasterizer.core.errors import RenderError, SceneError

        from .common import check

        path, name, out = self.jobs[i]
        res = self.results[i]
        try:
            sc = check(path, self.ov, self.assets)
            output.check_output_path(out)
            b, local = bmod.bundle_scene(sc, self.assets)
        except (SceneError, RenderError, OSError) as e:
            self.failed(i, e)
            return None
        key = bmod.scene_key(b, self.ov, output=".png")
        self.keys[i] = key
        hit = self.manifest.fresh(out.name, key, out) if self.resume else None
        if hit is not None:
            res.update(ok=True, skipped=True, output=str(out), width=sc.render.width,
                       height=sc.render.height, samples=sc.render.samples,
                       triangles=hit.get("triangles", 0), frame_ms=hit.get("frame_ms", 0.0))
            self.info["skipped"] += 1
            self.bar.advance(ok=True, frames=0)
            return None
        return sc, b, local, key

    def failed(self, i, e):
        """Job i failed with a SceneError (exit 2), RenderError or OSError (exit 1)."""
        from rasterizer.core.errors import SceneError
        out = self.jobs[i][2]
        self.results[i].update(error=_error_text(e, out),
                               exit_code=2 if isinstance(e, SceneError) else 1)
        self.manifest.drop(out.name)
        self.bar.advance(ok=False)

    def done(self, i, r, data=None):
        """Record job i's result r (writing its PNG bytes `data` atomically when it succeeded)."""
        from rasterizer.core.errors import RenderError

        from .common import write_one

        path, name, out = self.jobs[i]
        res = self.results[i]
        if r.get("notes"):
            from .common import warn_repairs
            warn_repairs(r["notes"])
        if r.get("ok") and data is not None:
            try:
                write_one(out, lambda t: Path(t).write_bytes(data))
            except (RenderError, OSError) as e:
                r = {"ok": False, "error": _error_text(e, out), "exit_code": 1}
        if r.get("seconds") is not None:
            res["seconds"] = r["seconds"]
        if r.get("ok"):
            st = r["stats"]
            res.update(ok=True, output=str(out), **{k: st[k] for k in (
                "width", "height", "samples", "triangles", "frame_ms")})
            if r.get("worker"):
                res["worker"] = r["worker"].get("address")
            self.manifest.record(out.name, self.keys[i], data, out,
                                 {"scene": path, "triangles": st["triangles"],
                                  "frame_ms": st["frame_ms"]})
        else:
            res.update(error=r["error"], exit_code=r.get("exit_code", 1))
            self.manifest.drop(out.name)
        self.bar.advance(ok=bool(r.get("ok")))

    def run_local(self, threads, render_local):
        from rasterizer.core.errors import RenderError, SceneError

        from .common import loaded
        for i, (path, name, out) in enumerate(self.jobs):
            t0 = time.perf_counter()
            p = self.prepared(i)
            if p is not None:
                try:
                    self.done(i, render_local(loaded(p[0]), out, threads))
                except (SceneError, RenderError, OSError) as e:
                    self.failed(i, e)
            self.results[i]["seconds"] = time.perf_counter() - t0

    def run_cluster(self, d: Dist):
        from raster_dask import worker
        from raster_dask.cluster import describe
        from raster_dask.run import Batcher, Runner
        # the cluster is reached at the first scene that needs rendering: a --resume
        # with everything up to date (or a batch of broken scenes) never starts one
        with contextlib.ExitStack() as stack:
            runner = batcher = None
            try:
                for i, (path, name, out) in enumerate(self.jobs):
                    p = self.prepared(i)
                    if p is None:
                        if batcher is not None:
                            batcher.skip()
                        continue
                    if runner is None:
                        client = stack.enter_context(cluster(d))
                        runner = Runner(client, lambda task, r: self.done(task.index, r,
                                                                          r.get("data")))
                        batcher = Batcher(runner, worker.render_images, len(self.jobs) - i,
                                          _threads(client))
                    batcher.add(i, {"bundle": p[1], "label": path, "ext": ".png"}, p[2])
                if runner is not None:
                    batcher.flush()
                    runner.drain()
            except BaseException:
                if runner is not None:
                    runner.cancel()
                raise
            for r in self.results:
                r.setdefault("seconds", None)
            if runner is not None:
                self.info.update(cluster=describe(client), workers=runner.worker_summary(),
                                 traffic=runner.traffic())
                runner.close()
            else:
                self.info.update(cluster=None, workers={}, traffic={"tasks": 0, "scenes": 0})


def render_batch(jobs, ov, assets, threads, d: Dist, resume: bool, out_dir: Path, render_local):
    """Render [(scene path, name, output path)] in order; -> (results, info). Outputs are written
    atomically as they arrive; the manifest records each so --resume skips it next time.
    render_local(scene, out) renders in this process when `d` is not distributed."""
    batch = _Batch(jobs, ov, assets, d, resume, out_dir)
    t_start = time.perf_counter()
    try:
        with batch.bar:
            if d.enabled:
                batch.run_cluster(d)
            else:
                batch.run_local(threads, render_local)
    finally:
        batch.manifest.flush()
    info, results = batch.info, batch.results
    info["seconds"] = time.perf_counter() - t_start
    info["frames_per_s"] = (sum(1 for r in results if r["ok"] and not r.get("skipped"))
                            / max(1e-9, info["seconds"]))
    return results, info


# ----------------------------------------------------------------------------- turntable

def turntable(d: Dist, scene, assets, frames: int, degrees: float, gif: bool, label: str):
    """The frames of a turntable rendered in chunks across the cluster; -> (list of PNG bytes
    per frame in order — palette-quantised for GIF — , summed frame seconds, info)."""
    from rasterizer.scene import bundle as bmod
    from raster_dask import worker
    from raster_dask.cluster import describe
    from raster_dask.run import Runner, Task

    b, local = bmod.bundle_scene(scene, assets)
    pngs: list = [None] * frames
    frame_s = [0.0]
    errors = []
    with ClusterProgress(f"turntable on {d.where()}", frames) as bar:
        def done(task, r):
            if r.get("ok"):
                pngs[task.job["start"]:task.job["stop"]] = r["frames"]
                frame_s[0] += r["frame_s"]
            else:
                errors.append(r["error"])
            bar.advance(ok=bool(r.get("ok")), frames=task.frames, n=task.frames)

        with cluster(d) as client:
            n_workers = max(1, len(client.nthreads()))
            chunk = max(1, min(16, frames // (4 * n_workers)))
            runner = Runner(client, done)
            try:
                for k, start in enumerate(range(0, frames, chunk)):
                    stop = min(frames, start + chunk)
                    runner.submit(Task(k, worker.render_frames,
                                       {"bundle": b, "label": label, "start": start, "stop": stop,
                                        "frames": frames, "degrees": degrees, "gif": gif},
                                       local, frames=stop - start))
                runner.drain()
            except BaseException:
                runner.cancel()
                raise
            info = {"cluster": describe(client), "workers": runner.worker_summary(),
                    "traffic": runner.traffic(), "chunk": chunk}
            runner.close()
    if errors:
        raise CliFailure(errors[0], code=1)
    return pngs, frame_s[0], info


def decode_frames(pngs):
    import io

    import numpy as np
    from PIL import Image
    return np.stack([np.asarray(Image.open(io.BytesIO(p)).convert("RGB")) for p in pngs])


# ----------------------------------------------------------------------------- single images

def resized(bundle, width: int, height: int):
    """The bundle with render.width/height replaced (golden check renders at a reduced size)."""
    import copy
    import dataclasses
    import hashlib

    data = copy.deepcopy(bundle.data)
    r = data.get("render")
    data["render"] = dict(r) if isinstance(r, dict) else {}
    data["render"].update(width=int(width), height=int(height))
    key = hashlib.sha256(json.dumps({"data": data, "files": bundle.files}, sort_keys=True,
                                    default=str).encode()).hexdigest()
    return dataclasses.replace(bundle, data=data, key=key)


def _threads(client) -> int:
    """The cluster's worker threads now (at least 1)."""
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:  # noqa: BLE001 - a scheduler hiccup: assume one
        return 1


def render_images(d: Dist, items, what: str) -> list:
    """[(bundle, label, local files)] rendered once each on the cluster, several scenes per
    task; -> [(index, result)] in the order of items (result: see
    raster_dask.worker.render_image)."""
    from raster_dask import worker
    from raster_dask.run import Batcher, Runner
    out = {}
    with ClusterProgress(f"{what} on {d.where()}", len(items)) as bar:
        def done(task, r):
            out[task.index] = r
            bar.advance(ok=bool(r.get("ok")))
        with cluster(d) as client:
            runner = Runner(client, done)
            try:
                batcher = Batcher(runner, worker.render_images, len(items), _threads(client))
                for i, (b, label, local) in enumerate(items):
                    batcher.add(i, {"bundle": b, "label": label, "ext": ".png"}, local)
                batcher.flush()
                runner.drain()
            except BaseException:
                runner.cancel()
                raise
            runner.close()
    return sorted(out.items())


def decode_png(data: bytes):
    """PNG bytes -> uint8 (H, W, 3)."""
    import io

    import numpy as np
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


# ----------------------------------------------------------------------------- accuracy

def accuracy_remote(d: Dist, assets, label: str):
    """A `remote` for accuracy.study: the reference and every configuration as tasks (timed
    single-threaded on the workers)."""
    def remote(base, reference, configs, frames):
        from rasterizer.scene.bundle import bundle_scene
        from raster_dask import worker
        from raster_dask.run import Runner, Task
        b, local = bundle_scene(base, assets)
        jobs = ([{"reference": True}] if reference else []) + [
            {"changes": c, "frames": frames} for c in configs]
        out: dict = {}
        with ClusterProgress(f"accuracy on {d.where()}", len(jobs)) as bar:
            def done(task, r):
                out[task.index] = r
                bar.advance(ok=bool(r.get("ok")), frames=(frames + 1) if r.get("ok") else 0)
            with cluster(d) as client:
                runner = Runner(client, done)
                try:
                    for i, j in enumerate(jobs):
                        runner.submit(Task(i, worker.accuracy_task,
                                           {"bundle": b, "label": label, **j}, local))
                    runner.drain()
                except BaseException:
                    runner.cancel()
                    raise
                runner.close()
        bad = [r for r in out.values() if not r.get("ok")]
        if bad:
            raise CliFailure(bad[0]["error"], code=bad[0].get("exit_code", 1))
        res = [out[i]["result"] for i in range(len(jobs))]
        return (res[0] if reference else None), (res[1:] if reference else res)
    return remote
