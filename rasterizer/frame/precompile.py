"""Cold-cache start-up on two cores: a helper process compiles half of a frame's kernels.

Numba compiles one kernel at a time per process (a global compiler lock). A frame's kernels are
separately compiled units (the tile loop's stages, rasterizer.core.stages, and the front end's
kernels), so two processes can compile them at the same time into the shared on-disk cache.
start() launches `python -m rasterizer.frame.precompile`, which prepares the same scenes and compiles
the shading stages their materials use and the tile function (HELPER_KERNELS: interpolation,
texture sampling, surface detail, shaders and the light-type kernels, resolve, 8-bit encode,
render_tile) straight from their declared signatures - no frame is rendered - while this
process renders and compiles the front end, the shadow maps, raster, sample listing and the
tile loop's worker. jit.compile_variant() waits for the helper before it would compile one of
the helper's kernels, so each is compiled once, by one process, and then loaded from the cache;
the helper first says which kernels it will compile (a "plan" line), and any other variant of
those names (another output type, AOVs) the main process compiles itself. The helper reports each kernel it finished on its stdout, which
feeds this process's progress count.
"""
import atexit
import json
import os
import subprocess
import sys
import threading

from rasterizer.core import jit
from rasterizer.frame.progress import (_light_slots, _light_table, _oit, cache_is_cold,  # noqa: F401
                                       expected_kernels, jit_cache_dir)

# the tile function too: the two processes then compile about the same share of the default
# scene's kernels (~19 s of CPU each; this process keeps raster, which the shadow maps' depth
# pass needs early, and the sample listing)
HELPER_KERNELS = ("tile_shade.interpolate_rows", "tile_shade.shade_material",
                  "tile_shade.shade_depth", "tiles.resolve_tile", "tiles.encode_tile", "shade.",
                  "lighting.", "area_light.", "aniso.", "pbr.", "area_pbr.", "tiles.render_tile")


def helper_slots(R, encode8=True):
    """The stages of renderer R's frames that the helper compiles (declared signatures)."""
    from rasterizer.tiles import loop
    from rasterizer.core.stages import STAGES
    packed = R._packed()
    slots = loop.stages_for(packed.mat_i, packed.tex_i, None, True if encode8 else None,
                            None, None, light_table=_light_table(R), oit=_oit(R)) + \
        _light_slots(R, packed)
    return [s for s in slots if STAGES[s].name.startswith(HELPER_KERNELS)]


HELPER_MAIN = ("from rasterizer.core import env; env.claim_process(); "
               "from rasterizer.frame import precompile; raise SystemExit(precompile._main())")


def start(specs):
    """specs: [(scene source path or None for the built-in scene, overrides, asset dirs)].
    -> the helper process, or None when it could not be started (then nothing changes)."""
    payload = json.dumps([[None if s is None else str(s), list(o), [str(a) for a in a_]]
                          for s, o, a_ in specs])
    try:
        # the helper runs only this package's kernels: numba trimmed as in the raster command
        proc = subprocess.Popen([sys.executable, "-c", HELPER_MAIN],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, env=os.environ.copy(), text=True)
        proc.stdin.write(payload)
        proc.stdin.close()
    except Exception:
        return None
    handle = jit.defer(proc, HELPER_KERNELS)
    threading.Thread(target=_relay, args=(proc, handle), daemon=True).start()
    atexit.register(_stop, proc)      # an interrupted render leaves no helper behind
    return proc


def _relay(proc, handle):
    """The helper's "plan <kernel>..." line and each "done <kernel>" line -> jit (waiting
    compiles, progress)."""
    try:
        for line in proc.stdout:
            parts = line.split()
            if parts and parts[0] == "plan":
                jit.helper_plan(handle, parts[1:])
            elif len(parts) == 2 and parts[0] == "done":
                jit.helper_done(handle, parts[1])
    except (OSError, ValueError):
        pass
    proc.wait()
    jit.helper_done(handle, None)


def _stop(proc):
    if proc.poll() is None:
        proc.kill()


def _main():
    from rasterizer.core import stages
    from rasterizer.frame.renderer import Renderer
    from rasterizer.scene import load_scene
    jit.init_target_without_blas()
    jit._helper_process[0] = True
    done = set()
    for source, overrides, assets in json.load(sys.stdin):
        try:
            R = Renderer(load_scene(source, overrides=overrides, assets=assets))
        except Exception:           # the main process reports scene errors itself
            continue
        todo = [s for s in helper_slots(R) if s not in done]
        # what it compiles next, first: the main process compiles any other variant of these
        # kernels' names (another output type, AOVs) itself instead of waiting for this one
        print("plan", *[stages.STAGES[s].name for s in todo], flush=True)
        for slot in todo:
            stages.address(slot)
            done.add(slot)
            print("done", stages.STAGES[slot].name, flush=True)
    return 0


def warmup(scenes=None, helper=True, assets=()) -> dict:
    """Compile (or load) every kernel the given scenes need, ahead of their first render:
    each scene (a path, a Scene, or None for the built-in scene; default: the built-in scene)
    is rendered once at 32x32 with its samples. On a cold cache, the shading half compiles in
    a helper process on the other core (for scenes given as paths, as `raster warmup` does).
    -> {"scenes": n, "compiled_s": ..., "loaded_s": ..., "cache": folder}."""
    import dataclasses
    from rasterizer.frame.renderer import Renderer
    from rasterizer.scene import load_scene
    scenes = [None] if scenes is None else list(scenes) if isinstance(scenes, (list, tuple)) \
        else [scenes]
    if helper and cache_is_cold() and not jit.seen() and os.environ.get("RASTER_PRECOMPILE", "1") != "0":
        ov = ["render.width=32", "render.height=32"]
        specs = [(s, ov, list(assets)) for s in scenes if s is None or isinstance(s, (str, os.PathLike))]
        if specs:
            start(specs)
    before = set(jit.seen())
    for s in scenes:
        sc = s if hasattr(s, "objects") else load_scene(s, assets=assets)
        small = dataclasses.replace(sc.render, width=32, height=32)
        import copy
        sc = copy.copy(sc)
        object.__setattr__(sc, "render", small)
        Renderer(sc).render(encode8=True)
    new = [k for k in jit.seen() if k not in before]
    comp, load = jit.jit_times(new)
    return {"scenes": len(scenes), "compiled_s": comp, "loaded_s": load, "cache": jit_cache_dir()}


if __name__ == "__main__":
    sys.exit(_main())
