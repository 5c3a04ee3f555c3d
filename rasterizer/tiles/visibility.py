"""The per-sample visibility buffer: the tile loop's flat buffers and the frame's view of them."""
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from rasterizer.core.stages import F32_1, I8_1, I32_1, named_of

ZKEY_EMPTY = np.float32(np.finfo(np.float32).max)


class VisBuffers(NamedTuple):
    """What the tile loop writes when a frame keeps its visibility buffer (flat, (H*W*S,) per
    sample, as Visibility describes them) and which tiles hold only empty samples."""
    tri_id: np.ndarray    # int32
    zkey: np.ndarray      # float32
    b0: np.ndarray        # float32
    b1: np.ndarray        # float32
    clean: np.ndarray     # (ntiles,) int8: 1 = every sample of the tile is empty


VIS = named_of(VisBuffers, I32_1, F32_1, F32_1, F32_1, I8_1)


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

