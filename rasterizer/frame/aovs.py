"""The AOV pass: per-pixel arbitrary output values (triangle id, depth, normal, uv, position,
alpha) from a frame's visibility buffer, after the tile loop."""
import numpy as np

from rasterizer.core.errors import RenderError
from rasterizer.core.jit import call
from rasterizer.tiles import interpolate
from rasterizer.tiles.visibility import zkey_to_depth

F32 = np.float32


def aov_pass(geo, aovs, vis, cam, threads, alpha_px=None):
    """Per-pixel AOVs {name: array} taken from each pixel's nearest sample of the visibility
    buffer `vis` (triangle_id, depth, and normal / uv / position interpolated by
    interpolate.interpolate on `threads` numba threads). geo: the prepared scene as the frame
    placed it. alpha: the pixel's coverage (share of covered samples) times opacity - the
    transparency pass's per-pixel alpha `alpha_px` where it wrote one (not NaN)."""
    H, W, S = vis.shape
    out = {}
    if "alpha" in aovs:
        a = (vis.tri_id > 0).mean(axis=2, dtype=np.float64).astype(F32)
        if alpha_px is not None:
            a = np.where(np.isnan(alpha_px), a, alpha_px).astype(F32)
        out["alpha"] = a
    zk = vis.zkey.reshape(H * W, S)
    s_near = np.argmin(zk, axis=1) if S > 1 else np.zeros(H * W, np.int64)
    flat = np.arange(H * W) * S + s_near
    tid = vis.tri_id.reshape(-1)[flat]
    if "triangle_id" in aovs:
        out["triangle_id"] = tid.reshape(H, W).astype(np.int32)
    if "depth" in aovs:
        d = zkey_to_depth(vis.zkey.reshape(-1)[flat], cam)
        out["depth"] = np.where(tid > 0, d, 0.0).astype(F32).reshape(H, W)
    want = [a for a in ("normal", "uv", "position") if a in aovs]
    if want:
        # the visibility buffer holds every covered sample's own barycentrics
        vis_idx = flat[tid > 0].astype(np.int64)
        n = vis_idx.shape[0]
        bufs = {a: np.zeros((2 if a == "uv" else 3, n), F32) for a in want}
        dummy3 = np.zeros((3, 0), F32)
        dummy2 = np.zeros((2, 0), F32)
        if "uv" in want and geo.uvs is None:
            raise RenderError("AOV 'uv' requested but no mesh in the scene has UVs")
        if "normal" in want and geo.normals is None:
            raise RenderError("AOV 'normal' needs normals, which this scene's materials do not use")
        import numba
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            _interpolate_aovs(geo, vis, vis_idx, want, bufs, dummy3, dummy2)
        finally:
            numba.set_num_threads(previous)
        mask = tid > 0
        for a in want:
            c = bufs[a].shape[0]
            img = np.zeros((H * W, c), F32)
            v = bufs[a].T
            if a == "normal":
                ln = np.linalg.norm(v, axis=1, keepdims=True)
                v = np.divide(v, ln, out=np.zeros_like(v), where=ln > 0)
            img[mask] = v
            out[a] = img.reshape(H, W, c)
    return out

def _interpolate_aovs(p, vis, vis_idx, want, bufs, dummy3, dummy2):
    """The AOV attributes at each pixel's nearest sample (interpolate.interpolate)."""
    samples = interpolate.VisSamples(vis_idx, vis.tri_id.reshape(-1), vis.b0.reshape(-1),
                                     vis.b1.reshape(-1))
    out = interpolate.AttrRows(bufs.get("position", dummy3), bufs.get("normal", dummy3),
                               bufs.get("uv", dummy2), dummy3, dummy3, dummy2)
    call("interpolate.interpolate", interpolate.interpolate, samples, p.faces, None,
         p.face_normals if "normal" in want else None,
         p.positions if "position" in want else None,
         p.normals if "normal" in want else None,
         p.uvs if "uv" in want else None, None, None, None, out)
