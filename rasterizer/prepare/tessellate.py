"""Tessellation and displacement (GAMES101 seed §5–6): uniform and screen-adaptive midpoint
subdivision, and displacement along smooth normals, all crack-free.

Crack-freedom rests on one rule: topology decisions and new positions are made on the *welded*
surface.  Vertices are welded by exact position (`weld_positions`), so split attribute vertices at a
UV/normal seam (same position, different uv/normal) belong to one group.  An edge is identified by
its pair of group ids; its midpoint position is computed once per such positional edge, from the
group representatives in canonical (smaller id first) order, and copied to every attribute vertex
created on it — the two midpoint vertices of a seam edge are bit-identical.  Split decisions
(`adaptive`) and displacement offsets (`displace`) are likewise per positional edge / per group.

Pure NumPy: this module never imports numba.
"""
from __future__ import annotations

import numpy as np

from rasterizer.assets.meshes import Mesh

__all__ = ["weld_positions", "subdivide", "adaptive", "displace", "perspective_projector",
           "NORMAL_WEIGHTINGS"]


# ----------------------------------------------------------------------------- welding

def _weld(positions):
    """(group id per vertex int64, number of groups, index of each group's first vertex)."""
    p = np.ascontiguousarray(positions)
    if p.ndim != 2:
        raise ValueError(f"positions must be (N, D), got shape {p.shape}")
    if p.shape[0] == 0:
        return np.zeros(0, np.int64), 0, np.zeros(0, np.int64)
    if p.dtype.kind == "f":
        p = p + p.dtype.type(0.0)          # -0.0 -> +0.0, so grouping is float equality
    rows = np.ascontiguousarray(p).view(np.dtype((np.void, p.dtype.itemsize * p.shape[1]))).ravel()
    _, first, inverse = np.unique(rows, return_index=True, return_inverse=True)
    return inverse.reshape(-1).astype(np.int64), int(first.size), first.astype(np.int64)


def weld_positions(positions):
    """Group vertices with exactly equal positions: returns (group_id (V,) int64, n_groups).

    Equality is exact float equality of whole rows (the raw bytes after mapping −0.0 to +0.0; no
    tolerance), found with np.unique on a void view of the rows.  Group ids follow the sorted order
    of those byte strings (deterministic for given positions).
    """
    g, n, _ = _weld(positions)
    return g, n


# ----------------------------------------------------------------------------- refinement core

def _face_edges(faces):
    """Edge k of face i runs from faces[i, k] to faces[i, (k+1) % 3]; flattened i-major."""
    return faces.ravel(), faces[:, [1, 2, 0]].ravel()


class _Edges:
    """Attribute edges (vertex-index pairs) and positional edges (group-id pairs) of a mesh."""

    def __init__(self, mesh: Mesh):
        self.mesh = mesh
        f = mesh.faces.astype(np.int64)
        nv = mesh.positions.shape[0]
        self.g, self.ng, self.rep = _weld(mesh.positions)
        a, b = _face_edges(f)
        # attribute edges
        alo, ahi = np.minimum(a, b), np.maximum(a, b)
        akey, self.a_inv = np.unique(alo * nv + ahi, return_inverse=True)
        self.a_inv = self.a_inv.reshape(-1)
        self.alo, self.ahi = akey // nv, akey % nv
        # positional edges
        ga, gb = self.g[a], self.g[b]
        glo, ghi = np.minimum(ga, gb), np.maximum(ga, gb)
        pkey, p_inv = np.unique(glo * max(self.ng, 1) + ghi, return_inverse=True)
        p_inv = p_inv.reshape(-1)
        self.plo, self.phi = pkey // max(self.ng, 1), pkey % max(self.ng, 1)
        self.p_of_corner = p_inv                          # (3F,) positional edge of face edge
        self.p_of_attr = np.empty(akey.size, np.int64)
        self.p_of_attr[self.a_inv] = p_inv
        self.rep_pos = mesh.positions[self.rep].astype(np.float64)   # (G,3)

    @property
    def n_pos_edges(self):
        return self.plo.size

    def pos_edge_vectors(self):
        return self.rep_pos[self.phi] - self.rep_pos[self.plo]


def _midpoint_attrs(mesh: Mesh, lo, hi):
    out = {}
    if mesh.uvs is not None:
        uv = mesh.uvs.astype(np.float64)
        out["uvs"] = ((uv[lo] + uv[hi]) * 0.5).astype(np.float32)
    if mesh.colors is not None:
        c = mesh.colors.astype(np.float64)
        out["colors"] = ((c[lo] + c[hi]) * 0.5).astype(np.float32)
    if mesh.normals is not None:
        n0 = mesh.normals[lo].astype(np.float64)
        n = n0 + mesh.normals[hi]
        length = np.linalg.norm(n, axis=1)
        ok = np.isfinite(length) & (length > 1e-12)
        n[ok] /= length[ok, None]
        n[~ok] = n0[~ok]                                  # opposite normals: keep the lower one
        out["normals"] = n.astype(np.float32)
    return out


PHONG_ALPHA = 0.5     # Phong-tessellation shape factor: 1/2 puts sphere midpoints on the sphere
                      # to O(theta^4), where 3/4 (the paper's default) overshoots


def _curved_midpoints(mesh: Mesh, E: _Edges, psel):
    """Phong tessellation (Boubekeur & Alexa 2008) at edge midpoints: m + alpha * mean of the
    projections of m onto the tangent planes of both ends, minus m. Only edges whose two ends are
    smooth (every split vertex of the position has the same normal) are curved, so creases such
    as cube edges stay straight; the correction depends only on the welded edge (crack-free)."""
    n = mesh.normals.astype(np.float64)
    gsum = np.zeros((E.ng, 3))
    np.add.at(gsum, E.g, n)
    cnt = np.bincount(E.g, minlength=E.ng)
    gn = gsum / np.maximum(cnt, 1)[:, None]
    spread = np.zeros(E.ng)
    np.maximum.at(spread, E.g, np.linalg.norm(n - gn[E.g], axis=1))
    ln = np.linalg.norm(gn, axis=1)
    smooth = (spread < 1e-4) & (ln > 0.5)
    gn = np.divide(gn, ln[:, None], out=np.zeros_like(gn), where=ln[:, None] > 0)
    lo, hi = E.plo[psel], E.phi[psel]
    a, b = E.rep_pos[lo], E.rep_pos[hi]
    d = b - a
    na, nb = gn[lo], gn[hi]
    corr = -PHONG_ALPHA / 4.0 * ((d * na).sum(1)[:, None] * na - (d * nb).sum(1)[:, None] * nb)
    corr[~(smooth[lo] & smooth[hi])] = 0.0
    return (a + b) * 0.5 + corr


def _refine(mesh: Mesh, E: _Edges, split_pos: np.ndarray, curved: bool = False) -> Mesh:
    """Split the positional edges flagged in split_pos (bool per positional edge) and
    re-triangulate every face by red–green rules (1/2/3/4 children).  Children of a face stay
    contiguous and in parent order. curved: Phong-tessellated midpoints (needs normals)."""
    nv = mesh.positions.shape[0]
    f = mesh.faces.astype(np.int64)
    nf = f.shape[0]
    split_attr = split_pos[E.p_of_attr]
    sel = np.flatnonzero(split_attr)
    new_index = np.full(split_attr.size, -1, np.int64)
    new_index[sel] = nv + np.arange(sel.size)

    # midpoint positions: once per positional edge, canonical order (plo < phi)
    psel = np.flatnonzero(split_pos)
    pmid = np.zeros((split_pos.size, 3), np.float32)
    if curved and mesh.normals is not None:
        pmid[psel] = _curved_midpoints(mesh, E, psel).astype(np.float32)
    else:
        pmid[psel] = ((E.rep_pos[E.plo[psel]] + E.rep_pos[E.phi[psel]]) * 0.5).astype(np.float32)

    lo, hi = E.alo[sel], E.ahi[sel]
    positions = np.concatenate([mesh.positions, pmid[E.p_of_attr[sel]]])
    extra = _midpoint_attrs(mesh, lo, hi)
    attrs = {}
    for name in ("normals", "uvs", "colors"):
        val = getattr(mesh, name)
        attrs[name] = None if val is None else np.concatenate([val, extra[name]])

    m = new_index[E.a_inv].reshape(nf, 3)                  # midpoint vertex of edge k, or -1
    s = m >= 0
    k = s.sum(axis=1)
    kids, parents = [], []

    def emit(tris, par):
        kids.append(tris)
        parents.append(par)

    # k = 0: unchanged
    i0 = np.flatnonzero(k == 0)
    emit(f[i0], i0)
    # k = 3: red (4 children)
    i3 = np.flatnonzero(k == 3)
    if i3.size:
        v, mm = f[i3], m[i3]
        a, b, c = v[:, 0], v[:, 1], v[:, 2]
        ab, bc, ca = mm[:, 0], mm[:, 1], mm[:, 2]
        for tri in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)):
            emit(np.stack(tri, 1), i3)
    rows = np.arange(3)
    # k = 1: rotate so the split edge is edge 0, then (v0, m0, v2), (m0, v1, v2)
    i1 = np.flatnonzero(k == 1)
    if i1.size:
        r = np.argmax(s[i1], axis=1)
        idx = (rows[None, :] + r[:, None]) % 3
        v = np.take_along_axis(f[i1], idx, 1)
        m0 = np.take_along_axis(m[i1], idx, 1)[:, 0]
        emit(np.stack([v[:, 0], m0, v[:, 2]], 1), i1)
        emit(np.stack([m0, v[:, 1], v[:, 2]], 1), i1)
    # k = 2: rotate so the unsplit edge is edge 2 (v2 -> v0); corner (m0, v1, m1) plus a quad
    # (v0, m0, m1, v2) cut from the midpoint of the "larger" split edge to its opposite corner.
    i2 = np.flatnonzero(k == 2)
    if i2.size:
        r = np.argmin(s[i2], axis=1)
        idx = (rows[None, :] + (r[:, None] + 1)) % 3
        v = np.take_along_axis(f[i2], idx, 1)
        mm = np.take_along_axis(m[i2], idx, 1)
        pe = np.take_along_axis(E.p_of_corner.reshape(nf, 3)[i2], idx, 1)
        first_larger = _edge_greater(E, pe[:, 0], pe[:, 1])
        v0, v1, v2, m0, m1 = v[:, 0], v[:, 1], v[:, 2], mm[:, 0], mm[:, 1]
        emit(np.stack([m0, v1, m1], 1), i2)
        # edge 0 larger: diagonal m0–v2 -> (v0, m0, v2), (m0, m1, v2)
        # edge 1 larger: diagonal v0–m1 -> (v0, m0, m1), (v0, m1, v2)
        t1 = np.where(first_larger[:, None], np.stack([v0, m0, v2], 1), np.stack([v0, m0, m1], 1))
        t2 = np.where(first_larger[:, None], np.stack([m0, m1, v2], 1), np.stack([v0, m1, v2], 1))
        emit(t1, i2)
        emit(t2, i2)

    par = np.concatenate(parents)
    order = np.argsort(par, kind="stable")
    faces = np.concatenate(kids)[order].astype(np.int32)
    return Mesh(positions, faces, attrs["normals"], attrs["uvs"], attrs["colors"], mesh.name)


def _edge_greater(E: _Edges, pa, pb):
    """Total order on positional edges that depends only on their endpoints: world length² of the
    representative positions, ties broken by the (lo, hi) group ids.  Returns pa > pb."""
    d = E.pos_edge_vectors()
    l2 = np.einsum("ij,ij->i", d, d)
    la, lb = l2[pa], l2[pb]
    return ((la > lb) | ((la == lb) & ((E.plo[pa] > E.plo[pb])
                                      | ((E.plo[pa] == E.plo[pb]) & (E.phi[pa] > E.phi[pb])))))


# ----------------------------------------------------------------------------- public API

def subdivide(mesh: Mesh, levels: int = 1, curved: bool = False) -> Mesh:
    """Uniform midpoint subdivision: every triangle becomes 4 per level (F·4^levels faces).

    Per level, each positional edge (pair of welded position groups) gets ONE midpoint position
    (p_lo + p_hi)/2 (float64, rounded to float32) from the group representatives in canonical order;
    each attribute edge (pair of vertex indices) gets one new vertex at that position with uv and
    colour averaged and the normal normalise(n_a + n_b) (n_a if that sum vanishes).  So a UV seam
    keeps its split vertices and their positions stay bit-identical.  Original vertices keep their
    indices; new vertices are appended; the 4 children of face i (corners a, b, c, midpoints ab, bc,
    ca) are (a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca) at rows 4i..4i+3, all CCW like the
    parent. curved=True places midpoints by Phong tessellation (see _curved_midpoints), so a
    sphere refines towards the sphere rather than towards its base polyhedron.
    """
    if isinstance(levels, bool) or int(levels) != levels or levels < 0:
        raise ValueError(f"levels must be an integer >= 0, got {levels!r}")
    for _ in range(int(levels)):
        E = _Edges(mesh)
        mesh = _refine(mesh, E, np.ones(E.n_pos_edges, bool), curved)
    return mesh


def adaptive(mesh: Mesh, project, budget_px: float, max_levels: int = 6, curved: bool = False) -> Mesh:
    """Screen-adaptive red–green refinement.

    project: callable (N,3) float64 world positions -> (N,2) window positions in pixels; it may
    return NaN/inf for points it cannot project (e.g. behind the camera, see perspective_projector).
    Per round (at most max_levels): every positional edge (welded endpoint pair) whose projected
    length |project(p_hi) − project(p_lo)| exceeds budget_px is split at its midpoint; edges with
    a non-finite projected endpoint are never split.  A triangle with k split edges gets
    k = 1: 2 children, k = 2: 3 children (the corner at the shared vertex plus a quad cut from the
    midpoint of the larger split edge — world length², ties by group ids — to its opposite corner),
    k = 3: 4 children (as `subdivide`).  Because every decision depends only on an edge's welded
    endpoints, both neighbours of an edge agree and no T-junctions appear.  Rounds stop early when
    no edge exceeds the budget.
    """
    budget = float(budget_px)
    if not (budget > 0 and np.isfinite(budget)):
        raise ValueError(f"budget_px must be a finite number > 0, got {budget_px!r}")
    if isinstance(max_levels, bool) or int(max_levels) != max_levels or max_levels < 0:
        raise ValueError(f"max_levels must be an integer >= 0, got {max_levels!r}")
    for _ in range(int(max_levels)):
        E = _Edges(mesh)
        scr = np.asarray(project(E.rep_pos), dtype=np.float64)
        if scr.shape != (E.ng, 2):
            raise ValueError(f"project must return shape ({E.ng}, 2), got {scr.shape}")
        with np.errstate(invalid="ignore"):
            length = np.linalg.norm(scr[E.phi] - scr[E.plo], axis=1)
        split = np.isfinite(length) & (length > budget)
        if not split.any():
            break
        mesh = _refine(mesh, E, split, curved)
    return mesh


def perspective_projector(mvp, width: int, height: int, near_w: float = 1e-6):
    """A `project` callable for `adaptive`: world (N,3) -> window pixels (N,2) through the 4×4
    model-view-projection matrix `mvp` (SPEC window convention); points with clip w <= near_w
    (behind or at the camera) map to NaN, so edges touching them are not split."""
    mvp = np.asarray(mvp, dtype=np.float64)

    def project(p):
        p = np.asarray(p, dtype=np.float64)
        clip = p @ mvp[:, :3].T + mvp[:, 3]
        w = clip[:, 3]
        ok = w > near_w
        with np.errstate(all="ignore"):
            x = (clip[:, 0] / w * 0.5 + 0.5) * width
            y = (0.5 - clip[:, 1] / w * 0.5) * height
        out = np.stack([x, y], axis=1)
        out[~ok] = np.nan
        return out

    return project


NORMAL_WEIGHTINGS = ("area", "max")


def _group_normals(group_pos64, group_faces, ng, weighting="area"):
    """Smooth normals per welded group, from group_pos64 (G,3) and group_faces (group ids of the face
    corners).  weighting "area": normalise Σ cross(p1−p0, p2−p0) over the faces touching the group
    (|cross| = 2·area).  "max": at corner k with edges a = p_{k+1} − p_k, b = p_{k+2} − p_k,
    normalise Σ cross(a, b)/(|a|²·|b|²) (N. Max 1999, exact for vertices on a sphere).
    Returns (normals (G,3) float64, ok mask)."""
    f = np.asarray(group_faces, dtype=np.int64)
    p = group_pos64
    with np.errstate(all="ignore"):
        if weighting == "area":
            cr = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
            w = np.repeat(cr, 3, axis=0)
        else:
            w = np.empty((f.shape[0], 3, 3))
            for k in range(3):
                a = p[f[:, (k + 1) % 3]] - p[f[:, k]]
                b = p[f[:, (k + 2) % 3]] - p[f[:, k]]
                den = np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b)
                w[:, k] = np.cross(a, b) / np.where(den > 0, den, np.inf)[:, None]
            w = w.reshape(-1, 3)
    w[~np.isfinite(w).all(axis=1)] = 0.0
    gi = f.ravel()
    acc = np.stack([np.bincount(gi, weights=w[:, k], minlength=ng) for k in range(3)], axis=1)
    length = np.linalg.norm(acc, axis=1)
    ok = np.isfinite(length) & (length > 0)
    out = np.zeros_like(acc)
    out[ok] = acc[ok] / length[ok, None]
    return out, ok


def _fallback_normals(mesh, g, ng, n, ok):
    """Groups without a usable face normal: mean of the mesh's own normals, else (0, 1, 0)."""
    if ok.all():
        return n
    n = n.copy()
    fb = np.tile([0.0, 1.0, 0.0], (ng, 1))
    if mesh.normals is not None:
        vn = mesh.normals.astype(np.float64)
        acc = np.stack([np.bincount(g, weights=vn[:, k], minlength=ng) for k in range(3)], axis=1)
        length = np.linalg.norm(acc, axis=1)
        good = np.isfinite(length) & (length > 0)
        fb[good] = acc[good] / length[good, None]
    n[~ok] = fb[~ok]
    return n


def displace(mesh: Mesh, height_fn, scale: float, midlevel: float = 0.0, weighting: str = "area"):
    """Displace vertices along smooth normals: p' = p + scale·(h − midlevel)·n.  Returns (Mesh, info).

    height_fn(uv (N,2) float64) -> (N,) heights, e.g. an analytic function or a texture lookup
    ``lambda uv: textures.sample_reference(img, uv[:, 0], uv[:, 1], "bilinear")[:, 0]``.
    Crack-free at seams: vertices are welded by exact position (`weld_positions`); each group uses
    the MEAN of its vertices' heights and ONE normal of the welded surface: weighting="area"
    (default) normalises Σ cross(p1−p0, p2−p0) over the faces touching the group (face normals
    weighted by area); weighting="max" uses N. Max's 1999 corner weights cross(a, b)/(|a|²|b|²),
    which are exact for vertices on a sphere (area weights are off by O(h·θ²) where the fan around
    a vertex is asymmetric, ~5e-5 for h = 0.1 on a 32×16 uv_sphere).  Groups with no usable face
    fall back to the mean of the mesh normals, else (0, 1, 0).  The new position is computed once
    per group (float64, from the group representative, rounded to float32) and copied to every
    vertex of the group, so seam vertices stay bit-identical.  Shading normals are then recomputed
    the same way from the displaced positions (per group, written to every split vertex).
    A height equal to midlevel everywhere leaves positions unchanged (value-exact).
    info: {"vertices", "triangles", "welded_vertices", "seam_groups" (groups with > 1 vertex),
    "max_displacement" (largest |p' − p|), "height_min", "height_max"}.
    """
    if weighting not in NORMAL_WEIGHTINGS:
        raise ValueError(f"weighting must be one of {NORMAL_WEIGHTINGS}, got {weighting!r}")
    if mesh.uvs is None:
        raise ValueError("displace needs texture coordinates (mesh.uvs is None)")
    scale = float(scale)
    midlevel = float(midlevel)
    if not (np.isfinite(scale) and np.isfinite(midlevel)):
        raise ValueError("scale and midlevel must be finite")
    nv = mesh.positions.shape[0]
    h = np.asarray(height_fn(mesh.uvs.astype(np.float64)), dtype=np.float64)
    if h.shape != (nv,):
        h = h.reshape(-1) if h.size == nv else h
    if h.shape != (nv,):
        raise ValueError(f"height_fn must return shape ({nv},), got {np.shape(h)}")
    if not np.isfinite(h).all():
        raise ValueError("height_fn returned NaN or infinite heights")
    g, ng, rep = _weld(mesh.positions)
    count = np.bincount(g, minlength=ng)
    hmean = np.bincount(g, weights=h, minlength=ng) / count
    p64 = mesh.positions.astype(np.float64)
    gf = g[mesh.faces]
    n, ok = _group_normals(p64[rep], gf, ng, weighting)
    n = _fallback_normals(mesh, g, ng, n, ok)
    offset = (scale * (hmean - midlevel))[:, None] * n                     # (G,3)
    newpos_g = (p64[rep] + offset).astype(np.float32)
    positions = newpos_g[g]
    n2, ok2 = _group_normals(newpos_g.astype(np.float64), gf, ng, weighting)
    n2 = _fallback_normals(mesh, g, ng, n2, ok2)
    normals = n2.astype(np.float32)[g]
    out = Mesh(positions, mesh.faces.copy(), normals, mesh.uvs.copy(),
               None if mesh.colors is None else mesh.colors.copy(), mesh.name)
    moved = np.linalg.norm(newpos_g.astype(np.float64) - p64[rep], axis=1)
    info = {
        "vertices": int(nv),
        "triangles": int(mesh.faces.shape[0]),
        "welded_vertices": int(ng),
        "seam_groups": int(np.count_nonzero(count > 1)),
        "max_displacement": float(moved.max()) if ng else 0.0,
        "height_min": float(h.min()) if nv else 0.0,
        "height_max": float(h.max()) if nv else 0.0,
    }
    return out, info
