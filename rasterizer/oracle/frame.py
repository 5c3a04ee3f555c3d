"""The reference frame: a whole frame shaded by the float64 oracle over the fast path's visibility
buffer (render.precision: float64, the accuracy study's converged reference)."""
import numpy as np

from rasterizer.oracle.shade import shade_samples
from rasterizer.tiles.visibility import zkey_to_depth

F32 = np.float32


def reference_frame(geo, r, vb, bg, clip, eye, cam, per_pixel, lit):
    """render.precision float64: every covered sample that is shaded (one per pixel and
    triangle with per-pixel shading) through oracle.shade.shade_samples, the depth shader as in
    the tile loop, then the box resolve in float64 in sample order (the tile loop's arithmetic)
    -> (H, W, 3) float32. geo: the prepared scene as the frame placed it; r: its render
    settings; vb: the frame's visibility buffers; bg: the background; clip: the clip-space
    vertices; lit: the frame's light table and shadow maps."""
    W, H, S = r.width, r.height, r.samples
    tri = vb.tri_id.reshape(W * H, S)
    shaded = tri > 0
    src = np.broadcast_to(np.arange(S), tri.shape).copy()
    if per_pixel:
        for s in range(1, S):
            for k in range(s - 1, -1, -1):
                same = (tri[:, k] == tri[:, s]) & shaded[:, s]
                src[same, s] = k
        shaded = shaded & (src == np.arange(S))
    idx = np.flatnonzero(shaded.reshape(-1)).astype(np.int64)
    col = np.empty((W * H * S, 3), F32)
    col[:] = bg
    mat = geo.tri_mat[vb.tri_id[idx] - 1]
    for plan in geo.plans:
        sub = idx[mat == plan.index]
        if sub.size == 0:
            continue
        if plan.effects.shader == "depth":
            d = zkey_to_depth(vb.zkey[sub], cam)
            g = np.clip(1.0 - (d - cam.near) / (cam.far - cam.near), 0.0, 1.0).astype(F32)
            col[sub] = g[:, None]
        else:
            col[sub] = shade_samples(geo, plan, vb.tri_id, sub, clip, eye,
                                     lit if lit.lights.shape[0] else None).astype(F32)
    if S == 1:
        return col.reshape(H, W, 3)
    col = col.reshape(W * H, S, 3)[np.arange(W * H)[:, None], src]
    acc = np.zeros((W * H, 3))
    for s in range(S):
        acc += col[:, s]
    return (acc * (1.0 / S)).astype(F32).reshape(H, W, 3)
