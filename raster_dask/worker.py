"""What runs on a Dask worker: rebuild a scene bundle (rasterizer.scene.bundle) in the worker's private
folder from content-addressed blobs, render it single-threaded and return encoded bytes (PNG
images, or turntable frames), never writing anything the client will read from disk.

Every task returns {"ok": False, "error", "exit_code"} for a scene or render error (deterministic:
retrying would fail again); anything else raises, and Dask retries the task elsewhere.
"""
from __future__ import annotations

import io
import os
import socket
import tempfile
import threading
import time
from collections import OrderedDict
from pathlib import Path

# One render at a time per process, whatever the worker's thread count: renders use one numba
# thread each, and the kernels' bookkeeping (rasterizer.core.jit) is per process.
_LOCK = threading.Lock()
_RENDERERS: OrderedDict = OrderedDict()      # (bundle key, what) -> (scene, Renderer)
_KEEP_RENDERERS = 2
_BASE: list = []


def forget_renderers() -> int:
    """Drop the Renderers kept for turntable chunks (benchmarks start each round cold)."""
    n = len(_RENDERERS)
    _RENDERERS.clear()
    return n


def noop(x=None):
    """An empty task (measures the scheduler's per-task overhead)."""
    return x


def blob(data: bytes) -> bytes:
    """The task behind each file blob: its run spec carries the bytes, so the scheduler can
    recompute a copy lost with a worker."""
    return data


def _workdir() -> Path:
    if not _BASE:
        try:
            from distributed import get_worker
            base = Path(get_worker().local_directory)     # removed by Dask with the worker
        except (ImportError, ValueError):
            base = Path(tempfile.mkdtemp(prefix="raster-worker-"))
        _BASE.append(base / "raster")
    return _BASE[0]


def worker_info() -> dict:
    try:
        from distributed import get_worker
        addr = get_worker().address
    except (ImportError, ValueError):
        addr = None
    return {"address": addr, "host": socket.gethostname(), "pid": os.getpid()}


def _store(sha: str, data: bytes) -> Path:
    """The blob in this worker's content-addressed store (written once per worker process)."""
    import hashlib
    path = _workdir() / "blobs" / sha
    if not path.is_file():
        if hashlib.sha256(data).hexdigest() != sha:
            raise RuntimeError(f"blob {sha[:12]} arrived corrupted")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{sha}.{os.getpid()}.{threading.get_ident()}")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    return path


_COLD_CHECKED: list = []


def _cold_cache_helper(scene_file: str):
    """Once per worker process: on a machine whose kernel cache is empty, start the precompile
    helper (rasterizer.frame.precompile) for this scene, so the shading half of the kernels compiles
    in parallel with the raster half this worker compiles; workers on one host share the cache
    and its per-kernel compile lock, so every variant is compiled once per machine."""
    if _COLD_CHECKED:
        return
    _COLD_CHECKED.append(True)
    from rasterizer.core import env as _env, jit
    d = Path(_env.CACHE_DIR) if _env.CACHE_DIR else None
    cold = d is None or not d.is_dir() or not any(d.rglob("*.nbi"))
    if cold and not jit.seen() and os.environ.get("RASTER_PRECOMPILE", "1") != "0":
        from rasterizer.frame import precompile
        precompile.start([(scene_file, [], [])])


def _root(bundle) -> Path:
    return _workdir() / "scenes" / bundle.key[:32]


def load(bundle, blobs, label=None):
    """The scene of a bundle, from blob bytes given in bundle.blobs() order, built from its data
    (errors located by the client's line map when it has one, else by `label`)."""
    import copy

    from rasterizer.scene import bundle as bmod
    from rasterizer.scene.build import check_data
    from rasterizer.scene.yamlmap import Ctx
    paths = {sha: _store(sha, data) for sha, data in zip(bundle.blobs(), blobs)}
    root = _root(bundle)
    scene_file = bmod.materialize(bundle, root, paths.__getitem__)
    file, lines, tags = bundle.origin if bundle.origin is not None else (label, {}, {})
    ctx = Ctx(file, dict(lines))
    ctx.tags = dict(tags)
    scene = check_data(copy.deepcopy(bundle.data), ctx, scene_file).load()
    _cold_cache_helper(str(scene_file))
    return scene, str(scene_file)


def _client_names(text: str, job) -> str:
    """`text` with the worker's paths of the job's files replaced by the client's names."""
    from rasterizer.scene.bundle import SCENE_FILE
    root = _root(job["bundle"])
    names = {str(root / SCENE_FILE): job.get("label", "scene")}
    names.update({str(root / rel): orig for rel, orig in (job.get("origins") or {}).items()})
    for path in sorted(names, key=len, reverse=True):
        text = text.replace(path, names[path])
    return text


def _notes(scene, job) -> list:
    """The one-line notes of the meshes whose loading repaired or dropped something (what the
    in-process command prints as a warning), naming the client's files."""
    from rasterizer.assets.mesh_files import report_line
    return [_client_names(f"{src}: {line}", job) for src, rep in scene.load_reports()
            if (line := report_line(rep))]


def _failure(exc, job) -> dict:
    """A scene/render error as a result, its worker paths replaced by the client's names."""
    from rasterizer.core.errors import SceneError
    msg = _client_names(" ".join(str(exc).split()), job)
    return {"ok": False, "error": msg, "exit_code": 2 if isinstance(exc, SceneError) else 1,
            "worker": worker_info()}


def _frame_stats(scene, frame) -> dict:
    st = frame.stats
    return {"width": scene.render.width, "height": scene.render.height,
            "samples": scene.render.samples, "triangles": int(st.get("triangles_in", 0)),
            "frame_ms": float(st.get("timings", {}).get("frame", 0.0)) * 1000,
            "jit_compile_s": float(st.get("jit_compile_s", 0.0)),
            "jit_cache_load_s": float(st.get("jit_cache_load_s", 0.0))}


def _render_one(job: dict, blobs) -> dict:
    """One scene (see render_image), the caller holding _LOCK."""
    from rasterizer import Renderer
    from rasterizer.frame import output
    from rasterizer.core.errors import RenderError, SceneError
    t0 = time.perf_counter()
    try:
        scene, _ = load(job["bundle"], blobs, job.get("label"))
        ext = job.get("ext", ".png")
        eight = output.is_8bit("out" + ext)
        # the in-process command's frame: with an 8-bit output only the 8-bit image is made,
        # in the tile loop
        frame = Renderer(scene).render(threads=job.get("threads", 1), encode8=eight,
                                       linear=not eight)
        if ext == ".png":         # the bytes save_image writes, made in memory
            buf = io.BytesIO()
            output._save_png(buf, frame.image8)
            data = buf.getvalue()
        else:
            tmp = _workdir() / f"out-{os.getpid()}-{threading.get_ident()}{ext}"
            try:
                output.save_image(tmp, None if eight else frame.color,
                                  scene.render.color_space, scene.render.exposure, frame.image8)
                data = tmp.read_bytes()
            finally:
                tmp.unlink(missing_ok=True)
    except (SceneError, RenderError) as e:
        return _failure(e, job)
    return {"ok": True, "data": data, "stats": _frame_stats(scene, frame),
            "notes": _notes(scene, job), "seconds": time.perf_counter() - t0,
            "worker": worker_info()}


def render_image(job: dict, *blobs) -> dict:
    """Render job["bundle"] once and return the image encoded for job["ext"] (".png" unless
    given) as bytes, with the frame's statistics."""
    with _LOCK:
        return _render_one(job, blobs)


def render_images(job: dict, *blobs) -> dict:
    """Several scenes in one task: job["items"] are render_image jobs, the blobs those of
    job["shas"] (every file of every item, once); -> {"ok", "results": [render_image's result
    per item, in order], "seconds", "worker"}. One task per scene would pay the scheduler's
    round trip (~3 ms idle, tens of ms on a loaded machine) for each ~20 ms scene."""
    t0 = time.perf_counter()
    by_sha = dict(zip(job["shas"], blobs))
    with _LOCK:
        results = [_render_one(item, [by_sha[s] for s in item["bundle"].blobs()])
                   for item in job["items"]]
    return {"ok": True, "results": results, "seconds": time.perf_counter() - t0,
            "worker": worker_info()}


def _renderer(bundle, blobs, label=None):
    from rasterizer import Renderer
    key = bundle.key
    if key in _RENDERERS:
        _RENDERERS.move_to_end(key)
        return _RENDERERS[key]
    scene, scene_file = load(bundle, blobs, label)
    entry = (scene, Renderer(scene), scene_file)
    _RENDERERS[key] = entry
    while len(_RENDERERS) > _KEEP_RENDERERS:
        _RENDERERS.popitem(last=False)
    return entry


def gif_frame_png(rgb8) -> bytes:
    """A frame as Pillow's GIF writer would quantise it (adaptive palette), stored losslessly as
    a palette PNG: assembling these gives the same GIF bytes as writing the RGB frames."""
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(rgb8).convert("P", palette=Image.Palette.ADAPTIVE).save(
        buf, format="PNG", compress_level=1)
    return buf.getvalue()


def rgb_frame_png(rgb8) -> bytes:
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(rgb8).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


def render_frames(job: dict, *blobs) -> dict:
    """Turntable frames job["start"]..job["stop"]-1 of job["frames"] over job["degrees"], with
    one Renderer kept per scene in this process; -> PNG bytes per frame (palette-quantised for
    GIF when job["gif"], else RGB)."""
    import dataclasses
    import math

    from rasterizer.core.transforms import orbit_eye
    from rasterizer.frame import output
    from rasterizer.core.errors import RenderError, SceneError
    t0 = time.perf_counter()
    encode = gif_frame_png if job.get("gif", True) else rgb_frame_png
    out, frame_s = [], 0.0
    with _LOCK:
        try:
            scene, R, _ = _renderer(job["bundle"], blobs, job.get("label"))
            cam = scene.camera
            for i in range(job["start"], job["stop"]):
                ang = math.radians(job["degrees"]) * i / job["frames"]
                c = dataclasses.replace(cam, eye=orbit_eye(cam.eye, cam.target, cam.up, ang))
                f = R.render(camera=c, threads=job.get("threads", 1), encode8=True,
                             reuse=True)
                frame_s += f.stats.get("timings", {}).get("frame", 0.0)
                out.append(encode(f.image8))
        except (SceneError, RenderError) as e:
            return _failure(e, job)
    return {"ok": True, "frames": out, "frame_s": frame_s, "seconds": time.perf_counter() - t0,
            "worker": worker_info()}


def accuracy_task(job: dict, *blobs) -> dict:
    """One configuration of the accuracy study (job["changes"]: knob settings applied to the
    bundle's scene, timed over job["frames"] frames), or with job["reference"] the reference
    render; -> the accuracy package's measure()/render_reference() result."""
    import copy

    from accuracy.knobs import apply_knob, reference_scene
    from accuracy.measure import measure
    from accuracy.reference import render_reference
    from rasterizer.core.errors import RenderError, SceneError
    t0 = time.perf_counter()
    with _LOCK:
        try:
            base, _ = load(job["bundle"], blobs, job.get("label"))
            if job.get("reference"):
                res = render_reference(reference_scene(base))
            else:
                sc = copy.deepcopy(base)
                for k, v in job["changes"]:
                    apply_knob(sc, k, v)
                res = measure(sc, job["frames"], job.get("threads", 1))
        except (SceneError, RenderError) as e:
            return _failure(e, job)
    return {"ok": True, "result": res, "seconds": time.perf_counter() - t0,
            "worker": worker_info()}


def ignore_sigint_plugin():
    """A worker plugin for the embedded cluster: its worker processes share the terminal's
    process group, so Ctrl-C reaches them too; they ignore it and the client shuts them down."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        name = "raster-ignore-sigint"

        def setup(self, worker):
            import signal
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return IgnoreSigint()
