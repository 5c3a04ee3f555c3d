"""Cold-start progress: how many kernel variants a renderer's first frame compiles or loads
(expected_kernels, right from the start: the camera's clipping path is predicted from the
vertices' outcodes), and the report the Python API gives while they compile (first_frame:
logging, or a count on stderr in an interactive session). The CLI's
progress bar uses the same total (cli.common.CompileProgress). Imports no renderer, so the
renderer can call it.
"""
import sys

from rasterizer.core import jit


def expected_kernels(R, encode8=True, camera=None):
    """How many kernel variants a first frame of R (seen through `camera`, default the scene's)
    compiles or loads (the progress total, right from the start): the front end's kernels, the
    tile loop's worker and stages, and the clipping path's when a vertex lies outside the near
    or far plane or the guard band (_clip_kernels)."""
    from rasterizer.frame import pipeline
    from rasterizer.tiles import loop
    packed = R._packed()
    r = R.scene.render
    slots = loop.stages_for(packed.mat_i, packed.tex_i, True if R.aovs else None,
                             True if encode8 else None,
                             True if r.coverage == "float" else None, None,
                             light_table=_light_table(R), oit=_oit(R))
    # a small mesh: the serial front end and the setup stage; else vertex, setup + its stage,
    # prefix, fill; and the tile order and worker
    front = 2 + (2 if pipeline.serial_front(R.prepared.faces.shape[0],
                                            R.prepared.positions.shape[0]) else 5)
    return front + len(slots) + (1 if R.aovs else 0) + _light_kernels(R, packed) + \
        _clip_kernels(R, camera, serial=front == 4)


def _clip_kernels(R, camera, serial):
    """The clipping path's kernels for R's first frame, predicted with NumPy from the outcodes
    the vertex stage will compute (setup._outcode on float64 clip coordinates M @ (p, 1)), for
    the camera: classify and entry_offsets when a vertex is outside, clip_triangles when a
    triangle crosses, and for a small mesh the general front end (setup worker, prefix, fill)
    after the serial call's vertex stage. (The shadow maps' front ends have kernels of their
    own, rasterizer.front.maps, with the clipper inside: _light_kernels.)"""
    import numpy as np
    geo = R.geometry
    pos = np.asarray(geo.positions, np.float64)
    if pos.shape[0] == 0 or geo.faces.shape[0] == 0:
        return 0
    view, proj, _ = R.matrices(camera)
    r = R.scene.render
    m = np.asarray(proj, np.float64) @ np.asarray(view, np.float64)
    outside, crossing = _outcodes(pos, m, r.width, r.height, np.asarray(geo.faces))
    if not outside:
        return 0
    return 2 + (1 if crossing else 0) + (3 if serial else 0)


def _outcodes(pos, m, width, height, faces):
    """(any vertex outside, any triangle to clip) for the clip matrix m (setup._outcode)."""
    import numpy as np
    from rasterizer.core.limits import GUARD_BAND_PX
    c = pos @ m[:, :3].T + m[:, 3]
    x, y, z, w = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    gx, gy = 2.0 * GUARD_BAND_PX / width, 2.0 * GUARD_BAND_PX / height
    with np.errstate(invalid="ignore", over="ignore"):
        code = ((z + w < 0) * 1 | (w - z < 0) * 2 | (gx * w - x < 0) * 4 | (gx * w + x < 0) * 8 |
                (gy * w - y < 0) * 16 | (gy * w + y < 0) * 32).astype(np.int64)
        code[~np.isfinite(c.astype(np.float32)).all(axis=1)] = 64
    if not code.any():
        return False, False
    f = code[faces]
    any_ = f[:, 0] | f[:, 1] | f[:, 2]
    all_ = f[:, 0] & f[:, 1] & f[:, 2]
    return True, bool(((any_ != 0) & (all_ == 0) & ((any_ & 64) == 0)).any())


def _oit(R):
    """True when R's frames run the transparency stages (mask or blend materials), else None."""
    return True if (R.effects.mask or R.effects.blend) else None


def _light_table(R) -> bool:
    """Whether R's Blinn-Phong runs through rasterizer.tiles.lighting (see loop.stages_for)."""
    from rasterizer.tiles.lighting import needs_table
    pbr = any(m.shader == "pbr" for m in R.effects.materials)
    return bool(R.effects.lights) and needs_table(R.scene.lights, pbr)


def _light_slots(R, packed) -> list:
    """rasterizer.tiles.lighting's stages a frame of R calls (one per specular flag of the Blinn-Phong
    materials; the shadow-lookup variants when a light casts shadows)."""
    from rasterizer.tiles.lighting import slots_for
    from rasterizer.core.limits import MI_SHADER, MI_SPECULAR, SHADER_BLINN_PHONG
    if not _light_table(R):
        return []
    flags = {int(row[MI_SPECULAR]) for row in packed.mat_i if row[MI_SHADER] == SHADER_BLINN_PHONG}
    areas = R.scene.lights.areas
    out = slots_for(sorted(flags), R.scene.lights.shadowed(), bool(areas),
                    any(a.shadow is not None for a in areas))
    if any(m.shader == "pbr" for m in R.effects.materials):
        from rasterizer.tiles import pbr
        out = sorted(set(out) | set(pbr.slots_for(bool(R.scene.lights.shadowed()))))
    return out


def _light_kernels(R, packed):
    """The lighting stages and, for shadows, the maps' front end (rasterizer.front.maps: three
    phases), the depth-only map loop and the receivers' map rectangles (frame.receivers.map_rects,
    run when some object has vertices)."""
    if not _light_table(R):
        return 0
    maps = 0
    if R.scene.lights.shadowed():
        maps = 4 + (1 if R.prepared.positions.shape[0] > 0 else 0)
    return len(_light_slots(R, packed)) + maps


# ----------------------------------------------------------------------------- from Python

LOG = "rasterizer"          # the logger the API reports cold-start compiling on
_api_started = False


def _interactive() -> bool:
    """An interactive interpreter or a Jupyter kernel (where nobody configured logging)."""
    return hasattr(sys, "ps1") or bool(sys.flags.interactive) or "ipykernel" in sys.modules


def first_frame(R, camera=None, encode8=False):
    """Before a process's first frame on a cold kernel cache (Renderer.render calls this): say
    so and count the kernels as they compile, with the total known from the start
    (expected_kernels). Through logging (logger "rasterizer", INFO: the notice and one record
    per kernel); in an interactive session or a notebook with no logging configured, a
    one-line count on stderr as well. -> a callable that ends the report, or None (warm cache,
    or not the first frame)."""
    global _api_started
    if _api_started:
        return None
    _api_started = True
    if jit.seen() or not cache_is_cold():
        return None
    import logging
    import time
    log = logging.getLogger(LOG)
    total = expected_kernels(R, encode8, camera)
    show = _interactive() and not log.hasHandlers()
    done, t0 = set(), time.perf_counter()
    text = (f"compiling {total} kernels (first run, cached afterwards in {jit_cache_dir()}; "
            f"rasterizer.warmup() does it ahead)")
    log.info(text)
    if show:
        sys.stderr.write(text + "\n")

    def update(name, source, seconds):
        if source not in ("compiled", "helper", "cache") or name in done:
            return
        done.add(name)
        log.info("kernel %d/%d %s: %s (%.1f s)", len(done), max(total, len(done)), source, name,
                 seconds)
        if show:
            sys.stderr.write(f"\r  {len(done)}/{max(total, len(done))} kernels")
            sys.stderr.flush()

    jit.on_progress(update)

    def finish():
        jit.off_progress(update)
        msg = f"compiled {len(done)} kernels in {time.perf_counter() - t0:.1f} s"
        log.info(msg)
        if show:
            sys.stderr.write(f"\r{msg}\n")
    return finish


def jit_cache_dir() -> str:
    from rasterizer.core import env as _env
    return str(_env.CACHE_DIR)


def cache_is_cold() -> bool:
    """True when the kernel cache folder holds no numba index file (kernels will compile)."""
    from pathlib import Path
    from rasterizer.core import env as _env
    d = Path(_env.CACHE_DIR) if _env.CACHE_DIR else None
    return d is None or not d.is_dir() or not any(d.rglob("*.nbi"))
