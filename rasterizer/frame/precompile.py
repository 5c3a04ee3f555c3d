"""Cold-cache start-up on two cores: a helper process compiles half of a frame's kernels.

Numba compiles one kernel at a time per process (a global compiler lock). A frame's kernels are
separately compiled units (the tile loop's stages, rasterizer.core.stages, and the front end's
kernels), so two processes can compile them at the same time into the shared on-disk cache.
start() launches `python -m rasterizer.frame.precompile`, which prepares the same scenes and compiles
the shading stages their materials use (HELPER_KERNELS: interpolation, texture sampling, surface
detail, shaders and the light-type kernels, resolve, 8-bit encode) straight from their declared
signatures - no frame is rendered - while this process renders and compiles the front end,
raster, sample listing and the tile loop itself. jit.compile_variant() waits for the helper
before it would compile one of the helper's kernels, so each is compiled once, by one process,
and then loaded from the cache. The helper reports each kernel it finished on its stdout, which
feeds this process's progress count.
"""
import atexit
import json
import os
import subprocess
import sys
import threading

from rasterizer.core import jit

HELPER_KERNELS = ("tile_shade.interpolate_rows", "tile_shade.shade_material",
                  "tile_shade.shade_depth", "tiles.resolve_tile", "tiles.encode_tile", "shade.",
                  "lighting.", "area_light.", "aniso.", "pbr.")


def helper_slots(R, encode8=True):
    """The stages of renderer R's frames that the helper compiles (declared signatures)."""
    from rasterizer.tiles import loop
    from rasterizer.core.stages import STAGES
    packed = R._packed()
    slots = loop.stages_for(packed.mat_i, packed.tables[2], None, True if encode8 else None,
                            None, None, light_table=_light_table(R), oit=_oit(R)) + \
        _light_slots(R, packed)
    return [s for s in slots if STAGES[s].name.startswith(HELPER_KERNELS)]


def expected_kernels(R, encode8=True):
    """How many kernel variants a first frame of R compiles or loads (the progress total): the
    front end's kernels, the tile loop's worker and stages; the kernels of the clipping path
    are not counted (whether a frame needs them shows only once its vertices are projected)."""
    from rasterizer.frame import pipeline
    from rasterizer.tiles import loop
    packed = R._packed()
    r = R.scene.render
    slots = loop.stages_for(packed.mat_i, packed.tables[2], True if R.aovs else None,
                             True if encode8 else None,
                             True if r.coverage == "float" else None, None,
                             light_table=_light_table(R), oit=_oit(R))
    # a small mesh: the serial front end and the setup stage; else vertex, setup + its stage,
    # prefix, fill; and the tile worker
    front = 1 + (2 if pipeline.serial_front(R.prepared.faces.shape[0],
                                            R.prepared.positions.shape[0]) else 5)
    return front + len(slots) + (1 if R.aovs else 0) + _light_kernels(R, packed)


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
    out = slots_for(sorted(flags), R.scene.lights.shadowed(), bool(R.scene.lights.areas))
    if any(m.shader == "pbr" for m in R.effects.materials):
        from rasterizer.tiles import pbr
        out = sorted(set(out) | set(pbr.slots_for(bool(R.scene.lights.shadowed()))))
    return out


def _light_kernels(R, packed):
    """The lighting stages and, for shadows, the depth-only map loop."""
    if not _light_table(R):
        return 0
    return len(_light_slots(R, packed)) + (1 if R.scene.lights.shadowed() else 0)


def start(specs):
    """specs: [(scene source path or None for the built-in scene, overrides, asset dirs)].
    -> the helper process, or None when it could not be started (then nothing changes)."""
    payload = json.dumps([[None if s is None else str(s), list(o), [str(a) for a in a_]]
                          for s, o, a_ in specs])
    try:
        proc = subprocess.Popen([sys.executable, "-m", "rasterizer.frame.precompile"],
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
    """Each "done <kernel>" line of the helper -> jit (waiting compiles, progress)."""
    try:
        for line in proc.stdout:
            parts = line.split()
            if len(parts) == 2 and parts[0] == "done":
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
    from rasterizer.scene import load_scene
    from rasterizer.frame.renderer import Renderer
    jit.init_target_without_blas()
    done = set()
    for source, overrides, assets in json.load(sys.stdin):
        try:
            R = Renderer(load_scene(source, overrides=overrides, assets=assets))
        except Exception:           # the main process reports scene errors itself
            continue
        for slot in helper_slots(R):
            if slot not in done:
                stages.address(slot)
                done.add(slot)
                print("done", stages.STAGES[slot].name, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
