"""Per-vertex tangent frames for normal mapping (GAMES101 seed §4: "TBN").

For a triangle with corners p0, p1, p2 and texture coordinates (u_i, v_i) the edge vectors are
e1 = p1 − p0, e2 = p2 − p0 and the UV deltas (x1, y1) = uv1 − uv0, (x2, y2) = uv2 − uv0.  The
tangent t = ∂p/∂u and bitangent b = ∂p/∂v satisfy [e1 e2] = [t b]·[[x1, x2], [y1, y2]], so

    [t b] = [e1 e2]·[[y2, −x2], [−y1, x1]] / det,    det = x1·y2 − x2·y1.

Vertex tangents are the area-weighted sum of the per-triangle directions, "squared up" against the
vertex normal with one Gram–Schmidt step; the handedness w = ±1 records whether the UV mapping is
mirrored, so a shader rebuilds the bitangent as  b = w·cross(n, t).

Pure NumPy (float64 maths, float32 results): this module never imports numba.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TangentResult", "compute_tangents", "frame_from_normal", "UV_SIN_EPS", "AREA_SIN_EPS"]

#: A triangle is UV-degenerate when |det| <= UV_SIN_EPS·|(x1,y1)|·|(x2,y2)|, i.e. when the sine of
#: the angle between its two UV edges is below this (covers det == 0, duplicate and collinear UVs).
UV_SIN_EPS = 1e-6
#: A triangle is geometrically degenerate when |e1 × e2| <= AREA_SIN_EPS·|e1|·|e2| (zero area).
AREA_SIN_EPS = 1e-7
#: A vertex falls back to `frame_from_normal` when its squared-up tangent is shorter than this
#: fraction of the total weight (sum of incident triangle areas) that was accumulated into it,
#: i.e. the contributions cancelled out or were (anti)parallel to the normal.
FALLBACK_REL_EPS = 1e-7


@dataclass(eq=False)
class TangentResult:
    tangents: np.ndarray          # (V,4) float32: xyz unit tangent ⟂ n, w = handedness ±1
    degenerate_triangles: int     # triangles that contributed nothing (UV or area degenerate)
    fallback_vertices: int        # vertices given the arbitrary frame_from_normal() tangent
    repaired_normals: int = 0     # vertices whose input normal was zero/non-finite (see docstring)


def frame_from_normal(n):
    """Orthonormal (t, b) around unit normals n (..., 3), branchless (Duff et al. 2017,
    "Building an orthonormal basis, revisited", JCGT 6(1)).

    s = copysign(1, n_z), a = −1/(s + n_z), c = n_x·n_y·a;
    t = (1 + s·n_x²·a, s·c, −s·n_x),  b = (c, s + n_y²·a, −n_y).
    (t, b, n) is right-handed: cross(n, t) = b, so a fallback frame has handedness +1.
    Returns two float64 arrays shaped like n.  n must be unit length (not checked).
    """
    n = np.asarray(n, dtype=np.float64)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    s = np.copysign(1.0, z)
    a = -1.0 / (s + z)
    c = x * y * a
    t = np.stack([1.0 + s * x * x * a, s * c, -s * x], axis=-1)
    b = np.stack([c, s + y * y * a, -y], axis=-1)
    return t, b


def _bincount3(idx, w, n):
    return np.stack([np.bincount(idx, weights=w[:, k], minlength=n) for k in range(3)], axis=1)


def _unit(v, eps=0.0):
    """(N,3) -> (unit vectors, lengths, ok mask); rows with length <= eps or non-finite are zero."""
    length = np.linalg.norm(v, axis=1)
    ok = np.isfinite(length) & (length > eps)
    out = np.zeros_like(v)
    out[ok] = v[ok] / length[ok, None]
    return out, length, ok


def compute_tangents(positions, normals, uvs, faces) -> TangentResult:
    """Per-vertex tangents (V,4) float32 with xyz ⟂ normal and w = handedness ±1.  Never NaN.

    Per triangle (float64): e1, e2, (x1, y1), (x2, y2), det as in the module docstring and
        t_f = (e1·y2 − e2·y1)/det,   b_f = (e2·x1 − e1·x2)/det,   A_f = |e1 × e2|/2.
    Weighting (exact): every corner vertex of triangle f receives
        A_f · t_f/|t_f|   into its tangent sum T  and   A_f · b_f/|b_f|   into its bitangent sum B,
    i.e. unit directions weighted by the triangle's world-space area.  (Scaling the raw t_f by the
    area alone would also weight by the UV stretch |∂p/∂u|, letting triangles with tiny UV extent
    dominate; normalising first makes the weights pure area.)
    Degenerate triangles contribute nothing and are counted: |det| <= UV_SIN_EPS·|(x1,y1)|·|(x2,y2)|
    (det == 0, duplicate or collinear UVs), zero world area |e1×e2| <= AREA_SIN_EPS·|e1|·|e2|
    (duplicate/collinear corners, repeated indices), or any non-finite input.
    Normals: n = normalise(normals); a zero-length or non-finite normal is replaced by the
    area-weighted geometric normal of the incident faces, else (0, 1, 0) (counted in
    repaired_normals).
    Squaring up: t = T − n·(n·T); if |t| <= FALLBACK_REL_EPS·ΣA_f (no valid incident triangle, the
    contributions cancelled, or T ∥ n) the vertex takes frame_from_normal(n)[0] (counted in
    fallback_vertices); otherwise t/|t|.
    Handedness: w = −1 if dot(cross(n, t), B) < 0 else +1 (so w = +1 when B is zero).
    """
    p = np.asarray(positions, dtype=np.float64)
    uv = np.asarray(uvs, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    nv = p.shape[0]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (V, 3), got {p.shape}")
    if uv.shape != (nv, 2):
        raise ValueError(f"uvs must have shape ({nv}, 2), got {uv.shape}")
    nrm_in = np.asarray(normals, dtype=np.float64) if normals is not None else np.zeros((nv, 3))
    if nrm_in.shape != (nv, 3):
        raise ValueError(f"normals must have shape ({nv}, 3), got {nrm_in.shape}")
    if f.size and (f.min() < 0 or f.max() >= nv):
        raise ValueError("face index out of range")

    with np.errstate(all="ignore"):
        p0, p1, p2 = p[f[:, 0]], p[f[:, 1]], p[f[:, 2]]
        e1, e2 = p1 - p0, p2 - p0
        d1, d2 = uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]
        x1, y1, x2, y2 = d1[:, 0], d1[:, 1], d2[:, 0], d2[:, 1]
        det = x1 * y2 - x2 * y1
        cr = np.cross(e1, e2)
        two_area = np.linalg.norm(cr, axis=1)
        ok = (np.isfinite(det) & (np.abs(det) > UV_SIN_EPS * np.hypot(x1, y1) * np.hypot(x2, y2))
              & np.isfinite(two_area)
              & (two_area > AREA_SIN_EPS * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)))
        safe_det = np.where(ok, det, 1.0)
        tf = (e1 * y2[:, None] - e2 * y1[:, None]) / safe_det[:, None]
        bf = (e2 * x1[:, None] - e1 * x2[:, None]) / safe_det[:, None]
        tf, _, okt = _unit(tf)
        bf, _, okb = _unit(bf)
        ok &= okt & okb
        area = np.where(ok, 0.5 * two_area, 0.0)
        tw = tf * area[:, None]
        bw = bf * area[:, None]
        tw[~ok] = 0.0
        bw[~ok] = 0.0

        idx = f.ravel()                                  # corner-major: face 0 corners 0,1,2, ...
        T = _bincount3(idx, np.repeat(tw, 3, axis=0), nv)
        B = _bincount3(idx, np.repeat(bw, 3, axis=0), nv)
        wsum = np.bincount(idx, weights=np.repeat(area, 3), minlength=nv)

        # normals, repaired where unusable
        n, _, okn = _unit(nrm_in)
        repaired = int(np.count_nonzero(~okn))
        if repaired:
            cr_ok = np.where((np.isfinite(two_area) & (two_area > 0))[:, None], cr, 0.0)
            G = _bincount3(idx, np.repeat(cr_ok, 3, axis=0), nv)
            g, _, okg = _unit(G)
            fix = ~okn
            n[fix] = np.where(okg[fix, None], g[fix], np.array([0.0, 1.0, 0.0]))

        t = T - n * np.einsum("ij,ij->i", n, T)[:, None]
        tlen = np.linalg.norm(t, axis=1)
        good = np.isfinite(tlen) & (tlen > FALLBACK_REL_EPS * wsum) & (tlen > 0)
        out_t = np.zeros((nv, 3))
        out_t[good] = t[good] / tlen[good, None]
        bad = ~good
        if bad.any():
            out_t[bad] = frame_from_normal(n[bad])[0]
        hand = np.einsum("ij,ij->i", np.cross(n, out_t), B)
        w = np.where(hand < 0, -1.0, 1.0)

    out = np.empty((nv, 4), dtype=np.float32)
    out[:, :3] = out_t
    out[:, 3] = w
    return TangentResult(out, int(np.count_nonzero(~ok)), int(np.count_nonzero(bad)), repaired)
