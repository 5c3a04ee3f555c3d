"""A frame's output buffers and what their tiles hold, pooled across renderers of the process.

A FrameBuffers is the linear colour image (H, W, 3) float32, the optional 8-bit image and
visibility buffer, and per tile whether it already holds the background (so a tile that stays
empty is not written again). A renderer takes one from the pool for its size and keeps it; when
nothing outside the pool references its arrays any more (the renderer and its frames are gone -
CPython's reference counts say so exactly, views included), the next renderer of the same size
takes it over with its tile state: `rasterizer.render(scene)` in a loop then pays neither page
faults on fresh memory nor a full background fill per call. A new allocation is zeroed memory
(calloc), which already holds a black background in every tile.
"""
import sys

import numpy as np

from rasterizer.core.limits import TS_COLUMNS
from rasterizer.frame.pipeline import VisibilityBuffers

POOL_LIMIT_BYTES = 1 << 29          # idle buffers kept beyond this are dropped, oldest first
F32 = np.float32


class FrameBuffers:
    def __init__(self, width, height, spp):
        self.key = (width, height, spp)
        self.color = np.zeros((height, width, 3), F32)
        self.image = None                   # (H, W, 3) uint8, on first use
        self.vis = VisibilityBuffers(width, height, spp)
        self.tiling = None                  # (tile, tiles, background key) the flags are for
        self.bg = None
        self.color_clean = None             # per tile: 1 = holds the background
        self.image_clean = None
        self.transfer = None                # (color space, exposure) image_clean is for
        self.zeroed = True                  # color (and image) not written since allocation
        self.tstats = None                  # per-tile counters (tiles.render_tile)
        self.kept = False                   # last handed to a frame rendered without reuse

    def arrays(self):
        out = [self.color, self.image, self.color_clean, self.image_clean, self.tstats]
        v = self.vis
        out += [v.tri_id, v.zkey, v.b0, v.b1]
        return [a for a in out if a is not None]

    def nbytes(self):
        return sum(a.nbytes for a in self.arrays())

    def outputs(self, tile, ntiles, background, transfer):
        """Clean flags valid for this tiling and background, and for the 8-bit image also for
        this transfer (color space, exposure); reset to "unknown" when they change (a zeroed
        buffer holds a black background everywhere)."""
        key = (tile, ntiles, tuple(np.ravel(background).tolist()))
        if self.tiling != key:
            self.bg = np.ascontiguousarray(np.broadcast_to(np.asarray(background, np.float64),
                                                           (3,)), dtype=F32)
            zero = self.zeroed and not self.bg.any()
            self.color_clean = np.full(ntiles, 1 if zero else 0, np.int8)
            self.image_clean = np.full(ntiles, 1 if zero and self.image is not None else 0,
                                       np.int8)
            self.tiling = key
            self.tstats = None      # a clean tile's counters are zero (its tile is skipped)
        elif self.transfer != transfer:
            self.image_clean[:] = 0
        self.transfer = transfer
        self.zeroed = False
        if self.tstats is None or self.tstats.shape[0] != ntiles:
            self.tstats = np.zeros((ntiles, TS_COLUMNS), np.int64)
        return self.color_clean, self.image_clean

    def image8(self, zero_is_background):
        """The 8-bit image buffer; a new (zeroed) one holds the background where it encodes to 0."""
        if self.image is None:
            self.image = np.zeros(self.color.shape, np.uint8)
            if self.image_clean is not None:
                self.image_clean[:] = 1 if zero_is_background else 0
        return self.image


_POOL: list = []


def _idle(fb) -> bool:
    # an array is referenced by its FrameBuffers attribute, the list arrays() builds, the loop
    # variable and getrefcount's argument (4); fb by the pool, this parameter and getrefcount's
    # argument (3): anything more is a renderer, a Frame or a view (views reference their base
    # array) still using it
    return sys.getrefcount(fb) <= 3 and all(sys.getrefcount(a) <= 4 for a in fb.arrays())


def held_outside(fb) -> bool:
    """True when something besides `fb` itself (a Frame, a view of an array) still references
    one of its arrays: a frame the caller keeps."""
    # the array's FrameBuffers attribute, the list arrays() builds, the loop variable and
    # getrefcount's argument account for 4 references
    return any(sys.getrefcount(a) > 4 for a in fb.arrays())


def acquire(width, height, spp) -> FrameBuffers:
    """An idle FrameBuffers of this size from the pool, or a new one (added to the pool)."""
    key = (width, height, spp)
    # the most recently used idle one (its memory is the warmest): a loop that keeps each frame
    # until it has the next alternates between two buffer sets
    for i in range(len(_POOL) - 1, -1, -1):   # (not enumerate: its tuple holds a reference)
        if _POOL[i].key == key and _idle(_POOL[i]):
            fb = _POOL.pop(i)
            _POOL.append(fb)                    # most recently used last
            return fb
    fb = FrameBuffers(width, height, spp)
    _POOL.append(fb)
    _trim()
    return fb


def _trim():
    total = sum(fb.nbytes() for fb in _POOL)
    i = 0
    while total > POOL_LIMIT_BYTES and i < len(_POOL):
        if _idle(_POOL[i]):
            total -= _POOL.pop(i).nbytes()
        else:
            i += 1
