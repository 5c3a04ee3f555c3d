"""Triangle meshes: the `Mesh` container and the procedural primitives.

Conventions (README "Conventions"): faces are counter-clockwise when seen from the front, i.e. the right-hand-rule
normal ``cross(p1 - p0, p2 - p0)`` points outward; normals are unit per-vertex vectors; UVs have
u to the right and v = 0 at the bottom of the image.  Every primitive is built so that, seen from
outside with +Y up, u increases to the right and v upward (textures are not mirrored).

`PRIMITIVE_KEYS` declares every scene key of every primitive once (defaults are the builders' own
keyword defaults).  Mesh files are read by mesh_files.py.

Pure NumPy / trimesh: this module never imports numba.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass, field

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import Int, Key, Number, OneOrList, strict

__all__ = [
    "Mesh", "smooth_normals", "uv_sphere", "icosphere", "plane", "cube", "torus", "cylinder",
    "PRIMITIVES", "PRIMITIVE_KEYS", "make_primitive", "primitive_size",
]

from rasterizer.core.limits import F32_MAX, MAX_SEGMENTS, MAX_SUBDIVISIONS  # noqa: E402

_INT32 = np.iinfo(np.int32)


def _real_array(a, arg: str, cols: int, what: str):
    """a as an (N, cols) real array (structure only: values are checked by validate())."""
    try:
        arr = np.asarray(a)
    except (ValueError, TypeError) as exc:
        raise SceneError(f"{arg} must be an ({what}, {cols}) array of numbers ({exc})", key="Mesh") from None
    if arr.dtype.kind not in "iuf":
        raise SceneError(f"{arg} must be an ({what}, {cols}) array of numbers, got dtype {arr.dtype} "
                         f"(shape {arr.shape})", key="Mesh")
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise SceneError(f"{arg} must have shape ({what}, {cols}), got {arr.shape}", key="Mesh")
    return arr


def _check_f32(a, name):
    """SceneError when a float array holds finite values beyond float32's range (the renderer's
    type; the cast would make them infinite)."""
    if a is None:
        return
    a = np.asarray(a)
    if a.dtype.kind == "f" and a.dtype.itemsize > 4 and a.size:
        with np.errstate(invalid="ignore"):
            big = np.abs(a[np.isfinite(a)]).max(initial=0.0)
        if big > F32_MAX:
            raise SceneError(f"{name} hold {float(big):.4g}, beyond float32's range "
                             f"(|x| <= {F32_MAX:.4g}), which the renderer computes in", key="Mesh")


@strict
@dataclass(eq=False, init=False)
class Mesh:
    """A triangle mesh: positions (V, 3) float32, faces (F, 3) int32 (CCW = front), optional
    per-vertex normals (V, 3), uvs (V, 2) and linear RGB colors (V, 3), all float32.

        Mesh(vertices, faces, uvs=uvs, normals=None, colors=None)
        Mesh(positions, faces, normals, uvs, colors, name)          # the field order

    Construction checks the structure (shapes, dtypes, attribute lengths, face indices that fit
    int32) and raises SceneError naming the argument; `validate()` checks the values (finite,
    indices in range, not empty).  `load_report` holds what mesh_files.load_mesh repaired or
    dropped.
    """
    _extra_attrs = ("file_tangents",)   # (V, 4) tangents a glTF file gave (TANGENT)
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    colors: np.ndarray | None = None
    name: str = ""
    load_report: dict = field(default_factory=dict)
    _attr_hints = {"uv": ' (did you mean "uvs"?)'}

    def __init__(self, positions=None, faces=None, normals=None, uvs=None, colors=None, name="",
                 *, vertices=None, load_report=None):
        pname, uname = "positions", "uvs"
        if vertices is not None:
            if positions is not None:
                raise SceneError("give positions or vertices, not both", key="Mesh")
            positions, pname = vertices, "vertices"
        if positions is None or faces is None:
            raise SceneError("a mesh needs vertices (V, 3) and faces (F, 3)", key="Mesh")
        p = _real_array(positions, pname, 3, "V")
        f = _real_array(faces, "faces", 3, "F")
        if f.dtype.kind == "f" and f.size and not (np.isfinite(f).all() and (f == np.floor(f)).all()):
            raise SceneError(f"faces must be integer vertex indices, got non-integral values "
                             f"(dtype {f.dtype})", key="Mesh")
        if f.size and (int(f.min()) < _INT32.min or int(f.max()) > _INT32.max):
            bad = int(f.max()) if int(f.max()) > _INT32.max else int(f.min())
            raise SceneError(f"faces hold vertex index {bad}, outside int32", key="Mesh")
        for arr, arg in ((p, pname), (uvs, uname), (normals, "normals"), (colors, "colors")):
            _check_f32(arr, arg)
        # the copy rule (README "Building scenes"): a Mesh owns copies of the caller's arrays,
        # so writing into them later never changes a scene or a renderer
        with np.errstate(over="ignore"):     # beyond float32: inf, refused by validate/prepare
            self.positions = np.array(p, dtype=np.float32, order="C", copy=True)
        self.faces = np.array(f, dtype=np.int32, order="C", copy=True)
        v = self.positions.shape[0]
        for attr, arg, val, cols in (("normals", "normals", normals, 3), ("uvs", uname, uvs, 2),
                                     ("colors", "colors", colors, 3)):
            if val is not None:
                a = _real_array(val, arg, cols, "V")
                if a.shape[0] != v:
                    raise SceneError(f"{arg} must have shape ({v}, {cols}) (one row per vertex), got "
                                     f"{a.shape}", key="Mesh")
                with np.errstate(over="ignore"):
                    val = np.array(a, dtype=np.float32, order="C", copy=True)
            setattr(self, attr, val)
        self.name = "" if name is None else str(name)
        self.load_report = dict(load_report or {})

    @property
    def vertices(self) -> np.ndarray:
        """Alias of positions."""
        return self.positions

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0]) if self.positions.ndim == 2 else 0

    @property
    def triangle_count(self) -> int:
        return int(self.faces.shape[0]) if self.faces.ndim == 2 else 0

    def attributes(self) -> list[str]:
        """Names of the optional per-vertex attributes present: subset of normals, uvs, colors."""
        return [a for a in ("normals", "uvs", "colors") if getattr(self, a) is not None]

    def validate(self, file=None) -> "Mesh":
        """Check shapes, dtypes, index range and finiteness; raise SceneError naming `file`.

        Returns self so it can be chained.  Rules: positions (V,3) finite with V >= 1; faces (F,3)
        with F >= 1 and 0 <= index < V; normals (V,3) finite, uvs (V,2) finite, colors (V,3) finite.
        """
        name = file if file is not None else (self.name or None)

        def fail(msg):
            raise SceneError(msg, file=name)

        p, f = self.positions, self.faces
        if p.ndim != 2 or p.shape[1] != 3:
            fail(f"positions must have shape (V, 3), got {p.shape}")
        if p.shape[0] == 0:
            fail("mesh has no vertices")
        if f.ndim != 2 or f.shape[1] != 3:
            fail(f"faces must have shape (F, 3), got {f.shape}")
        if f.shape[0] == 0:
            fail("mesh has no faces (triangles)")
        bad = ~np.isfinite(p).all(axis=1)
        if bad.any():
            idx = np.flatnonzero(bad)
            fail(f"{idx.size} vertex position(s) are NaN or infinite (first: vertex {int(idx[0])})")
        lo, hi = int(f.min()), int(f.max())
        if lo < 0 or hi >= p.shape[0]:
            badf = int(np.flatnonzero(((f < 0) | (f >= p.shape[0])).any(axis=1))[0])
            fail(f"face {badf} references vertex index {int(lo if lo < 0 else hi)}, "
                 f"out of range 0..{p.shape[0] - 1}")
        for attr, width in (("normals", 3), ("uvs", 2), ("colors", 3)):
            a = getattr(self, attr)
            if a is None:
                continue
            if a.shape != (p.shape[0], width):
                fail(f"{attr} must have shape ({p.shape[0]}, {width}), got {a.shape}")
            if not np.isfinite(a).all():
                fail(f"{attr} contain NaN or infinite values")
        return self


# ----------------------------------------------------------------------------- helpers

def smooth_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals: normalise( sum over incident faces of cross(p1-p0, p2-p0) ).

    The un-normalised cross product has length 2·area, so summing it weights faces by area.
    Vertices with no (non-degenerate) incident face get (0, 1, 0). Returns (V,3) float32.
    """
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    fn = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    acc = np.zeros_like(p)
    for k in range(3):
        np.add.at(acc, f[:, k], fn)
    length = np.linalg.norm(acc, axis=1)
    ok = length > 0
    out = np.zeros_like(p)
    out[:, 1] = 1.0
    out[ok] = acc[ok] / length[ok, None]
    return out.astype(np.float32)


def _orient_to_normals(positions, faces, normals):
    """Flip any face whose right-hand-rule normal disagrees with its vertex normals (safety net)."""
    p = positions.astype(np.float64)
    fn = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    s = np.einsum("ij,ij->i", fn, normals[faces].astype(np.float64).sum(axis=1))
    flip = s < 0
    if flip.any():
        faces = faces.copy()
        faces[flip] = faces[flip][:, [0, 2, 1]]
    return faces


def _grid_faces(rows: int, cols: int, skip_first_upper=False, skip_last_lower=False):
    """Faces of a (rows+1)×(cols+1) vertex grid, index = i*(cols+1) + j.

    Row i is 'above' row i+1 and column j is left of column j+1 as seen from the front, so the
    quad a=(i,j) b=(i+1,j) c=(i+1,j+1) d=(i,j+1) is split into CCW triangles (a,b,c) and (a,c,d).
    skip_first_upper drops (a,c,d) in row 0 (degenerate at a top pole), skip_last_lower drops
    (a,b,c) in the last row (degenerate at a bottom pole).
    """
    i, j = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = i * (cols + 1) + j
    b = a + (cols + 1)
    c = b + 1
    d = a + 1
    t1 = np.stack([a, b, c], axis=-1)        # (rows, cols, 3)
    t2 = np.stack([a, c, d], axis=-1)
    out = []
    for r in range(rows):
        if not (skip_last_lower and r == rows - 1):
            out.append(t1[r])
        if not (skip_first_upper and r == 0):
            out.append(t2[r])
    return np.concatenate(out, axis=0).reshape(-1, 3).astype(np.int32)


def _check_int(name, value, lo, hi=1 << 16):
    if isinstance(value, bool) or int(value) != value or not (lo <= value <= hi):
        raise ValueError(f"{name} must be an integer in {lo}..{hi}, got {value!r}")
    return int(value)


def _check_pos(name, value):
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


# ----------------------------------------------------------------------------- primitives

def _seam_trig(angle):
    """sin, cos of a closed loop of angles whose last entry repeats the first (−π … π): the seam
    copies are made bit-identical (sin(π) and sin(−π) differ in the last bits), so that vertices on
    both sides of a UV seam weld by exact position and displacement cannot open a crack."""
    s, c = np.sin(angle), np.cos(angle)
    s[..., -1] = s[..., 0]
    c[..., -1] = c[..., 0]
    return s, c


def uv_sphere(radius: float = 1.0, segments: int = 64, rings: int = 32) -> Mesh:
    """Latitude/longitude sphere centred at the origin.

    Vertex (i, j), i = 0..rings (top to bottom), j = 0..segments: θ = π·i/rings (from +Y),
    φ = 2π·j/segments − π, position r·(sinθ sinφ, cosθ, sinθ cosφ), uv = (j/segments, 1 − i/rings).
    Column j = segments duplicates column 0 (the seam, at −Z) with u = 1.  Pole rows hold one vertex
    per segment with u at the segment centre (top: j = 0..segments−1, u = (j + 0.5)/segments;
    bottom: j = 1..segments, u = (j − 0.5)/segments), and pole quads emit a single triangle, so no
    triangle is degenerate.  Vertex order is row-major (i, j) without the two unused pole vertices
    ((0, segments) and (rings, 0)): V = (rings+1)(segments+1) − 2, F = 2·segments·(rings−1).
    """
    radius = _check_pos("radius", radius)
    segments = _check_int("segments", segments, 3)
    rings = _check_int("rings", rings, 2)
    i = np.arange(rings + 1, dtype=np.float64)[:, None]
    j = np.arange(segments + 1, dtype=np.float64)[None, :]
    theta = np.pi * i / rings
    phi = 2.0 * np.pi * j / segments - np.pi
    st, ct = np.sin(theta), np.cos(theta)
    sp, cp = _seam_trig(phi)
    n = np.stack(np.broadcast_arrays(st * sp, ct, st * cp), axis=-1)
    n[0] = (0.0, 1.0, 0.0)
    n[-1] = (0.0, -1.0, 0.0)
    u = np.broadcast_to(j / segments, (rings + 1, segments + 1)).copy()
    u[0, :] = (np.arange(segments + 1) + 0.5) / segments     # top pole: used by j = 0..segments-1
    u[-1, :] = (np.arange(segments + 1) - 0.5) / segments    # bottom pole: used by j = 1..segments
    v = np.broadcast_to(1.0 - i / rings, (rings + 1, segments + 1))
    normals = n.reshape(-1, 3)
    uvs = np.stack([u, v], axis=-1).reshape(-1, 2)
    faces = _grid_faces(rings, segments, skip_first_upper=True, skip_last_lower=True)
    # one vertex of each pole row is referenced by no triangle: drop both
    keep = np.ones(normals.shape[0], dtype=bool)
    keep[[segments, rings * (segments + 1)]] = False
    remap = np.cumsum(keep) - 1
    return Mesh(normals[keep] * radius, remap[faces], normals[keep], uvs[keep], None, "uv_sphere")


def icosphere(radius: float = 1.0, subdivisions: int = 3) -> Mesh:
    """Subdivided icosahedron (trimesh.creation.icosphere) with spherical UVs.

    Normal = position/radius.  UV as uv_sphere: u = (atan2(x, z) + π)/(2π), v = 1 − acos(y/r)/π.
    Triangles straddling the seam (at −Z) get their low-u corners shifted by +1 (so u can exceed 1
    slightly there; with wrap=repeat the mapping is continuous); a pole corner takes the mean u of its
    two other corners.  Vertices are split where corners disagree on UV.
    """
    import importlib.metadata

    from rasterizer.assets import asset_cache

    radius = _check_pos("radius", radius)
    subdivisions = _check_int("subdivisions", subdivisions, 0, 7)

    def make():
        import trimesh.creation
        ico = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
        return [np.asarray(ico.vertices, dtype=np.float64), np.asarray(ico.faces, dtype=np.int64)]
    # trimesh's arrays from the prepared-asset cache: importing trimesh costs more than the rest
    # of a small scene's start-up
    p, f = asset_cache.fetch(asset_cache.key("icosphere", importlib.metadata.version("trimesh"),
                                             subdivisions), make)
    p = np.array(p, dtype=np.float64)
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    f = np.array(f, dtype=np.int64)
    u = (np.arctan2(p[:, 0], p[:, 2]) + np.pi) / (2.0 * np.pi)
    v = 1.0 - np.arccos(np.clip(p[:, 1], -1.0, 1.0)) / np.pi
    cu = u[f].copy()                                   # (F,3) per-corner u
    cv = v[f]
    pole = np.abs(p[f, 1]) > 1.0 - 1e-9
    cu_np = np.where(pole, np.nan, cu)
    span = np.nanmax(cu_np, axis=1) - np.nanmin(cu_np, axis=1)
    wrap = span > 0.5
    cu = np.where(wrap[:, None] & (cu < 0.5) & ~pole, cu + 1.0, cu)
    if pole.any():
        others = np.where(pole, np.nan, cu)
        mean = np.nanmean(others, axis=1)
        cu = np.where(pole, mean[:, None], cu)
    key = np.stack([f.ravel().astype(np.float64), cu.ravel(), cv.ravel()], axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    src = uniq[:, 0].astype(np.int64)
    normals = p[src]
    uvs = uniq[:, 1:3]
    faces = inverse.reshape(-1, 3).astype(np.int32)
    faces = _orient_to_normals(normals, faces, normals)
    return Mesh(normals * radius, faces, normals, uvs, None, "icosphere")


def plane(size=1.0, divisions: int = 1) -> Mesh:
    """Square/rectangular grid in the XZ plane (y = 0) facing +Y, centred at the origin.

    size: edge length, or [sx, sz].  uv = (0,0) at (−sx/2, +sz/2), u along +X, v along −Z (seen
    from above with −Z up, the texture appears upright).  (divisions+1)² vertices, 2·divisions² faces.
    """
    if np.ndim(size) == 0:
        sx = sz = _check_pos("size", size)
    else:
        if len(size) != 2:
            raise ValueError(f"size must be a number or [sx, sz], got {size!r}")
        sx, sz = _check_pos("size", size[0]), _check_pos("size", size[1])
    divisions = _check_int("divisions", divisions, 1, 4096)
    t = np.linspace(0.0, 1.0, divisions + 1)
    r, c = np.meshgrid(t, t, indexing="ij")            # r: rows toward +Z, c: columns toward +X
    x = (c - 0.5) * sx
    z = (r - 0.5) * sz
    positions = np.stack([x, np.zeros_like(x), z], axis=-1).reshape(-1, 3)
    normals = np.tile([0.0, 1.0, 0.0], (positions.shape[0], 1))
    uvs = np.stack([c, 1.0 - r], axis=-1).reshape(-1, 2)
    faces = _grid_faces(divisions, divisions)
    return Mesh(positions, faces, normals, uvs, None, "plane")


# (normal, right, up) per face: right × up = normal, so (BL, BR, TR, TL) is CCW seen from outside.
_CUBE_FACES = (
    ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
    ((1, 0, 0), (0, 0, -1), (0, 1, 0)),
    ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
)


def cube(size: float = 1.0) -> Mesh:
    """Axis-aligned cube of edge `size` centred at the origin: 24 vertices (4 per face, flat
    normals), 12 faces; each face maps the whole texture, upright as seen from outside
    (top and bottom faces have −Z resp. +Z as their 'up')."""
    size = _check_pos("size", size)
    h = size / 2.0
    pos, nrm, uv, faces = [], [], [], []
    corners = ((-1, -1), (1, -1), (1, 1), (-1, 1))
    for k, (n, r, w) in enumerate(_CUBE_FACES):
        n, r, w = np.array(n, float), np.array(r, float), np.array(w, float)
        for a, b in corners:
            pos.append((n + a * r + b * w) * h)
            nrm.append(n)
            uv.append(((a + 1) / 2, (b + 1) / 2))
        base = 4 * k
        faces += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return Mesh(np.array(pos), np.array(faces), np.array(nrm), np.array(uv), None, "cube")


def torus(major: float = 1.0, minor: float = 0.25, segments: int = 64, rings: int = 32) -> Mesh:
    """Torus around the Y axis.  Vertex (k, j), k = 0..rings around the tube, j = 0..segments around
    the axis: φ = 2π·j/segments − π, θ = 2π·k/rings − π (θ = 0 on the outer equator),
    position ((R + r cosθ) sinφ, r sinθ, (R + r cosθ) cosφ), normal (cosθ sinφ, sinθ, cosθ cosφ),
    uv = (j/segments, k/rings).  Both seams are duplicated vertices (at −Z and on the inner equator)."""
    major = _check_pos("major", major)
    minor = _check_pos("minor", minor)
    segments = _check_int("segments", segments, 3)
    rings = _check_int("rings", rings, 3)
    k = np.arange(rings + 1, dtype=np.float64)[:, None]
    j = np.arange(segments + 1, dtype=np.float64)[None, :]
    phi = 2.0 * np.pi * j / segments - np.pi
    theta = 2.0 * np.pi * k / rings - np.pi
    sp, cp = _seam_trig(phi)
    stt, ctt = _seam_trig(theta.T)
    stt, ctt = stt.T, ctt.T
    n = np.stack(np.broadcast_arrays(ctt * sp, stt, ctt * cp), axis=-1)
    centre = np.stack(np.broadcast_arrays(major * sp, 0.0 * phi, major * cp), axis=-1)
    positions = (centre + minor * n).reshape(-1, 3)
    uvs = np.stack(np.broadcast_arrays(j / segments, k / rings), axis=-1).reshape(-1, 2)
    # rows k increase upward on the outer side, so flip the grid's "row below" convention
    faces = _grid_faces(rings, segments)[:, [0, 2, 1]]
    normals = n.reshape(-1, 3)
    faces = _orient_to_normals(positions, faces, normals)
    return Mesh(positions, faces, normals, uvs, None, "torus")


def cylinder(radius: float = 0.5, height: float = 1.0, segments: int = 64) -> Mesh:
    """Closed cylinder along Y centred at the origin (y in [−h/2, h/2]).

    Side: two rows of segments+1 vertices (seam duplicated at −Z), normal (sinφ, 0, cosφ),
    uv = (j/segments, 1 top / 0 bottom).  Caps: a centre vertex plus a ring with flat normals ±Y and
    planar uv = (0.5 + x/2r, 0.5 ∓ z/2r) (upright seen from outside)."""
    radius = _check_pos("radius", radius)
    height = _check_pos("height", height)
    segments = _check_int("segments", segments, 3)
    h = height / 2.0
    j = np.arange(segments + 1, dtype=np.float64)
    phi = 2.0 * np.pi * j / segments - np.pi
    sx, cz = _seam_trig(phi)
    ring = np.stack([sx, np.zeros_like(sx), cz], axis=-1)
    pos = [ring * radius + (0, h, 0), ring * radius + (0, -h, 0)]
    nrm = [ring, ring]
    uv = [np.stack([j / segments, np.ones_like(j)], -1), np.stack([j / segments, np.zeros_like(j)], -1)]
    side = _grid_faces(1, segments)
    faces = [side]
    base = 2 * (segments + 1)
    for sign in (1.0, -1.0):
        ringp = ring[:segments] * radius + (0, sign * h, 0)
        cpos = np.vstack([[0.0, sign * h, 0.0], ringp])
        cn = np.tile([0.0, sign, 0.0], (segments + 1, 1))
        cuv = np.column_stack([0.5 + cpos[:, 0] / (2 * radius), 0.5 - sign * cpos[:, 2] / (2 * radius)])
        k = np.arange(segments)
        tri = np.stack([np.zeros(segments, int), 1 + k, 1 + (k + 1) % segments], -1) + base
        pos.append(cpos)
        nrm.append(cn)
        uv.append(cuv)
        faces.append(tri)
        base += segments + 1
    positions = np.vstack(pos)
    normals = np.vstack(nrm)
    faces = np.vstack(faces).astype(np.int32)
    faces = _orient_to_normals(positions, faces, normals)
    return Mesh(positions, faces, normals, np.vstack(uv), None, "cylinder")


_BUILDERS = {"uv_sphere": uv_sphere, "icosphere": icosphere, "plane": plane, "cube": cube,
             "torus": torus, "cylinder": cylinder}
PRIMITIVES = {t: (fn, {n: p.default for n, p in inspect.signature(fn).parameters.items()})
              for t, fn in _BUILDERS.items()}
"""{type: (builder, {parameter: default})}: the defaults are the builders' keyword defaults."""

_POS = Number(0, lo_open=True)
_SEG = Int(3, MAX_SEGMENTS)
_PARAMS = {
    "uv_sphere": {"radius": (_POS, "radius"), "segments": (_SEG, "columns around the Y axis"),
                  "rings": (Int(2, MAX_SEGMENTS), "rows from pole to pole")},
    "icosphere": {"radius": (_POS, "radius"),
                  "subdivisions": (Int(0, MAX_SUBDIVISIONS), "subdivisions (20·4^n triangles)")},
    "plane": {"size": (OneOrList(_POS, 2, "a number > 0 or [sx, sz]"), "edge length or [sx, sz]; "
                       "in the XZ plane facing +Y"),
              "divisions": (Int(1, MAX_SEGMENTS), "grid cells per side")},
    "cube": {"size": (_POS, "edge length")},
    "torus": {"major": (_POS, "ring radius"), "minor": (_POS, "tube radius"),
              "segments": (_SEG, "columns around the Y axis"),
              "rings": (Int(3, MAX_SEGMENTS), "columns around the tube")},
    "cylinder": {"radius": (_POS, "radius"), "height": (_POS, "height along Y"),
                 "segments": (_SEG, "columns around the Y axis")},
}
PRIMITIVE_KEYS = {t: {k: Key(kind, PRIMITIVES[t][1][k], doc) for k, (kind, doc) in params.items()}
                  for t, params in _PARAMS.items()}
"""{type: {parameter: Key}}: every scene key of every primitive (besides `type`)."""


def primitive_size(type: str, params: dict) -> tuple[int, int]:
    """(vertices, triangles) make_primitive(type, **params) will have, computed without building it
    (icosphere vertices are an upper bound: seam vertices are split)."""
    p = {**PRIMITIVES[type][1], **params}
    if type == "uv_sphere":
        s, r = int(p["segments"]), int(p["rings"])
        return (r + 1) * (s + 1) - 2, 2 * s * (r - 1)
    if type == "icosphere":
        n = int(p["subdivisions"])
        f = 20 * 4 ** n
        return f // 2 + 2 + 8 * 2 ** n, f
    if type == "plane":
        d = int(p["divisions"])
        return (d + 1) ** 2, 2 * d * d
    if type == "cube":
        return 24, 12
    if type == "torus":
        s, r = int(p["segments"]), int(p["rings"])
        return (r + 1) * (s + 1), 2 * r * s
    s = int(p["segments"])                              # cylinder
    return 4 * (s + 1), 4 * s


def make_primitive(type: str, **params) -> Mesh:
    """Build a primitive by name (keys of PRIMITIVES) with keyword parameters (defaults there)."""
    if type not in PRIMITIVES:
        raise ValueError(f"unknown primitive {type!r}; allowed: {', '.join(PRIMITIVES)}")
    fn, defaults = PRIMITIVES[type]
    unknown = set(params) - set(defaults)
    if unknown:
        raise ValueError(f"unknown parameter(s) for {type}: {', '.join(sorted(unknown))}")
    mesh = fn(**{**defaults, **params})
    mesh.name = type
    return mesh
