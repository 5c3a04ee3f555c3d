"""Cold-cache start-up on two cores: a helper process compiles the shading half of the kernels.

Numba compiles one kernel at a time per process (a global compiler lock), and a cold first run
spends ~20 s doing so. start() launches `python -m rasterizer.precompile`, which loads the same
scenes and runs Renderer.compile_shading(with_compaction=False) - interpolation, uv derivatives,
texture sampling, surface detail, shading, resolve and 8-bit encode, over an empty visibility
buffer - while this process renders and compiles vertex, setup, binning, raster and compaction.
jit.call() waits for the helper before it would compile one of the helper's kernels, so each
variant is compiled once, by one process, and then loaded from the cache. The two halves share
no jitted function, so the two processes never write the same cache index.
"""
import atexit
import json
import os
import subprocess
import sys

from . import jit

HELPER_KERNELS = ("interpolate.interpolate", "interpolate.uv_derivatives", "shade.", "resolve.")


def start(specs):
    """specs: [(scene source path or None for the built-in scene, overrides, asset dirs)].
    -> the helper process, or None when it could not be started (then nothing changes)."""
    payload = json.dumps([[None if s is None else str(s), list(o), [str(a) for a in a_]]
                          for s, o, a_ in specs])
    try:
        proc = subprocess.Popen([sys.executable, "-m", "rasterizer.precompile"],
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, env=os.environ.copy())
        proc.stdin.write(payload.encode())
        proc.stdin.close()
    except Exception:
        return None
    jit.defer(proc, HELPER_KERNELS)
    atexit.register(_stop, proc)      # an interrupted render leaves no helper behind
    return proc


def _stop(proc):
    if proc.poll() is None:
        proc.kill()


def _main():
    from . import load_scene
    from .renderer import Renderer
    for source, overrides, assets in json.load(sys.stdin):
        try:
            Renderer(load_scene(source, overrides=overrides, assets=assets)).compile_shading(
                with_compaction=False)
        except Exception:           # the main process reports scene errors itself
            continue
    return 0


if __name__ == "__main__":
    sys.exit(_main())
