"""Explicit buffers passed between pipeline stages."""
from dataclasses import dataclass, field

import numpy as np

ZKEY_EMPTY = np.float32(np.finfo(np.float32).max)


@dataclass
class Visibility:
    """Per-sample visibility buffer, arrays shaped (H, W, S).

    tri_id: int32, 0 = empty, else original triangle index + 1.
    zkey:   float32 depth key, smaller = nearer (-1/w perspective, z/w orthographic); ZKEY_EMPTY if empty.
    b0, b1: float32 perspective-correct barycentric weights of the original triangle's vertices 0 and 1
            (vertex 2 gets 1 - b0 - b1); 0 where empty.
    """
    tri_id: np.ndarray
    zkey: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def shape(self):
        return self.tri_id.shape


def zkey_to_depth(zkey, cam):
    """Depth key -> view-space distance along the view axis (positive in front); 0 where empty."""
    zkey = np.asarray(zkey, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        if cam.type == "orthographic":
            d = (zkey * (cam.far - cam.near) + (cam.far + cam.near)) / 2.0
        else:
            d = -1.0 / zkey
    return np.where(zkey == ZKEY_EMPTY, 0.0, d)


class Frame:
    """One rendered frame, plain NumPy arrays.

    color: (H, W, 3) float32 linear radiance (before exposure/transfer).
    image8: (H, W, 3) uint8 with the scene's exposure and transfer, when asked for
            (Renderer.render(encode8=True)), else None.
    visibility: the per-sample visibility buffer, when asked for (render(visibility=True), any
            AOV, render.precision float64), else None.
    depth: (H, W) float32 view-space distance of each pixel's nearest sample, 0 where empty
           (computed on first access; needs the visibility buffer).
    aovs: name -> array; stats: counters, per-stage timings (seconds), effects, kernels used.
    Arrays may be views of a Renderer's reusable buffers: valid until that Renderer renders again.
    """

    def __init__(self, color, aovs, stats, visibility=None, camera=None, image8=None):
        self.color = color
        self.aovs = aovs
        self.stats = stats
        self.visibility = visibility
        self.camera = camera
        self.image8 = image8
        self._depth = None

    @property
    def depth(self):
        if self._depth is None:
            v = self.visibility
            if v is None:
                from .errors import RenderError
                raise RenderError("Frame.depth needs the visibility buffer: render with "
                                  "visibility=True or the 'depth' AOV")
            zk = v.zkey.min(axis=2)
            self._depth = zkey_to_depth(zk, self.camera).astype(np.float32)
        return self._depth
