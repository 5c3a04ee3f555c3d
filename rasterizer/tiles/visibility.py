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
