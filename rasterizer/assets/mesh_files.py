"""Mesh files: load_mesh (OBJ, PLY, STL, OFF, GLB/glTF via trimesh; .npz arrays), the checks
trimesh does not make, what loading repaired or dropped, and trimesh objects -> Mesh.

Every byte is read through files.read_checked (regular files within MAX_MESH_BYTES); trimesh gets
the bytes plus a resolver that checks each file a mesh names (glTF buffers) the same way and by
the scene's path policy. OBJ index 0 and binary STL files whose size disagrees with their header
are refused; faces with fewer than 3 vertices and repaired normals are counted in
`Mesh.load_report` (`report_line` words it). Pure NumPy / trimesh: never imports numba.
"""
from __future__ import annotations

import io
import json
import os
import re
import struct
from pathlib import Path

import numpy as np

from rasterizer.core import memo
from rasterizer.assets import mesh_cache
from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, open_checked, read_checked
from rasterizer.core.limits import MAX_MESH_BYTES, MESH_EXTENSIONS
from rasterizer.assets.meshes import Mesh, smooth_normals

__all__ = ["load_mesh", "side_files", "locate_side_file", "report_line", "from_trimesh",
           "MESH_EXTENSIONS"]


# ----------------------------------------------------------------------------- trimesh parts

def _srgb_u8_to_linear(c):
    from rasterizer.assets.textures import srgb_to_linear
    return srgb_to_linear(np.asarray(c, dtype=np.float64) / 255.0)


def _parts_of(loaded):
    """Trimesh geometry list (world-transformed for scenes)."""
    import trimesh

    if isinstance(loaded, trimesh.Trimesh):
        return [loaded]
    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if isinstance(geom, trimesh.Trimesh):
                g = geom.copy()
                had_normals = "vertex_normals" in geom._cache
                normals = np.asarray(geom.vertex_normals) if had_normals else None
                g.apply_transform(transform)
                if normals is not None:
                    lin = np.asarray(transform, dtype=np.float64)[:3, :3]
                    nt = normals @ np.linalg.inv(lin)  # inverse-transpose, row vectors
                    nt /= np.maximum(np.linalg.norm(nt, axis=1, keepdims=True), 1e-300)
                    g._extra_normals = nt
                parts.append(g)
        return parts
    return []


def _part_arrays(m, report):
    positions = np.asarray(m.vertices, dtype=np.float64)
    faces = np.asarray(m.faces, dtype=np.int64).reshape(-1, 3)
    normals = getattr(m, "_extra_normals", None)
    if normals is None and "vertex_normals" in m._cache:   # normals read from the file
        normals = np.asarray(m._cache["vertex_normals"], dtype=np.float64)
    uvs = colors = None
    visual = getattr(m, "visual", None)
    kind = getattr(visual, "kind", None)
    if kind == "texture" and getattr(visual, "uv", None) is not None:
        if len(visual.uv) == len(positions):
            uvs = np.asarray(visual.uv, dtype=np.float64)[:, :2]
        else:
            report["uvs_dropped"] = report.get("uvs_dropped", 0) + len(visual.uv)
    elif kind == "vertex":
        vc = np.asarray(visual.vertex_colors)
        if vc.shape[0] == len(positions):
            colors = _srgb_u8_to_linear(vc[:, :3])
    if normals is not None and normals.shape != positions.shape:
        report["normals_dropped"] = report.get("normals_dropped", 0) + len(normals)
        normals = None
    return positions, faces, normals, uvs, colors


# ----------------------------------------------------------------------------- file checks

_OBJ_FACE = re.compile(rb"^[ \t]*f[ \t]+([^\r\n#]*)", re.M)
_OBJ_ZERO = re.compile(rb"(?:^|[ \t/])[+-]?0+(?=[ \t/]|$)")


def _scan_obj(data: bytes, fname: str, report: dict):
    """What trimesh would get wrong silently: index 0 (OBJ indices start at 1; trimesh reads it as
    the last vertex) is an error; faces with fewer than 3 corners (dropped by trimesh) are counted,
    and so are polygons with more than 3 (triangulated)."""
    short = polys = 0
    for m in _OBJ_FACE.finditer(data):
        body = m.group(1)
        z = _OBJ_ZERO.search(body)
        if z is not None:
            line = data.count(b"\n", 0, m.start()) + 1
            raise SceneError(f"line {line}: face index 0 (OBJ vertex indices start at 1; negative "
                             f"indices count from the end)", file=fname)
        n = len(body.split())
        if n < 3:
            short += 1
        elif n > 3:
            polys += 1
    if short:
        report["faces_dropped"] = short
    if polys:
        report["polygons_triangulated"] = polys


_OBJ_NEG = re.compile(rb"^[ \t]*[fl][ \t][^\r\n#]*-[0-9]", re.M)
_OBJ_ELEMENT = re.compile(rb"^[ \t]*(v|vt|vn|f|l)[ \t]", re.M)


def _absolute_indices(data: bytes, fname: str) -> bytes:
    """OBJ with relative (negative) face indices rewritten as absolute ones: -1 is the last v / vt
    / vn defined before that line (the OBJ specification; trimesh's ordered loader cannot read
    them). Data without negative indices is returned as it is; an index before the first element
    is an error naming the line."""
    if _OBJ_NEG.search(data) is None:
        return data
    counts = {b"v": 0, b"vt": 0, b"vn": 0}
    out = []
    for no, line in enumerate(data.split(b"\n"), 1):
        m = _OBJ_ELEMENT.match(line)
        if m is None:
            out.append(line)
            continue
        kind = m.group(1)
        if kind in counts:
            counts[kind] += 1
            out.append(line)
            continue
        words = line.partition(b"#")[0].split()      # a trailing comment is dropped
        for w, word in enumerate(words[1:], 1):
            refs = word.split(b"/")
            for j, (r, ref) in enumerate(zip((b"v", b"vt", b"vn"), refs)):
                if ref.startswith(b"-"):
                    try:
                        k = counts[r] + 1 + int(ref)
                    except ValueError:
                        continue
                    if k < 1:
                        raise SceneError(f"line {no}: relative index {ref.decode()} reaches before "
                                         f"the first {r.decode()} ({counts[r]} defined so far)",
                                         file=fname)
                    refs[j] = str(k).encode()
            words[w] = b"/".join(refs)
        out.append(b" ".join(words))
    return b"\n".join(out)


def _check_stl(data: bytes, fname: str):
    """A binary STL must be exactly 84 + 50·N bytes for the N triangles its header declares;
    anything else that does not read as ASCII STL is refused here (trimesh would try to guess a
    text encoding and fail with an unrelated error)."""
    head = data[:1024].lstrip()
    if head[:5].lower() == b"solid":
        try:
            head.decode("ascii")
            if b"facet" in data[:4096] or b"endsolid" in data[-4096:]:
                return                                  # ASCII STL
        except UnicodeDecodeError:
            pass
    if len(data) < 84:
        raise SceneError(f"not an STL file: {len(data)} bytes is shorter than a binary STL header "
                         f"(84 bytes) and it is not ASCII STL", file=fname)
    n = struct.unpack_from("<I", data, 80)[0]
    if len(data) != 84 + 50 * n:
        raise SceneError(f"binary STL header declares {n} triangles (84 + 50·{n} = {84 + 50 * n} "
                         f"bytes) but the file has {len(data)} bytes", file=fname)


def _gltf_uris(data: bytes, ext: str) -> list:
    """The external file URIs (buffers, images) of a .gltf / .glb file ('data:' URIs excluded)."""
    try:
        if ext == ".glb":
            if len(data) < 20 or data[:4] != b"glTF":
                return []
            length, ctype = struct.unpack_from("<II", data, 12)
            if ctype != 0x4E4F534A:                     # 'JSON'
                return []
            doc = json.loads(data[20:20 + length])
        else:
            doc = json.loads(data)
    except (ValueError, UnicodeDecodeError, struct.error):
        return []
    out = []
    for sec in ("buffers", "images"):
        items = doc.get(sec) if isinstance(doc, dict) else None
        for item in items if isinstance(items, list) else []:     # the reader says what's wrong
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                out.append(uri)
    return out


def side_files(path) -> list[str]:
    """Names of the other files a mesh file makes its loader read (glTF buffers and images); only
    the glTF JSON is read. OBJ material libraries are never read (load_mesh skips materials).
    Raises BadFile when the mesh file itself may not be read."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext == ".gltf":
        return _gltf_uris(read_checked(path, MAX_MESH_BYTES, "mesh"), ext)
    if ext != ".glb":
        return []
    with open_checked(path, MAX_MESH_BYTES, "mesh") as f:
        head = f.read(20)
        if len(head) < 20 or head[:4] != b"glTF":
            return []
        length = struct.unpack_from("<I", head, 12)[0]
        return _gltf_uris(head + f.read(min(length, MAX_MESH_BYTES)), ext)


def _side_candidates(parent: Path, name: str) -> list[Path]:
    """Where trimesh's FilePathResolver looks for `name` (glTF URIs are %-encoded)."""
    from urllib.parse import unquote
    name = unquote(name).strip()
    return [parent / name, parent / name.lstrip("/"), parent / os.path.split(name)[-1]]


def locate_side_file(mesh_path, name: str) -> Path:
    """The file `name` (named by mesh_path) resolves to: the first existing candidate, else the
    first candidate."""
    cands = _side_candidates(Path(mesh_path).parent, name)
    for c in cands:
        if c.exists():
            return c
    return cands[0]


class _CheckedResolver:
    """A trimesh resolver for the files a mesh names: each must pass `check_path` (the path policy)
    and be a regular file within MAX_MESH_BYTES; the first refusal is kept and re-raised by
    load_mesh even if trimesh catches it."""

    def __init__(self, mesh_path: Path, check_path=None):
        from trimesh.resolvers import FilePathResolver

        class Resolver(FilePathResolver):
            def get(inner, name):
                return self.get(name)

        self.mesh_path = mesh_path
        self.check_path = check_path
        self.error = None
        self.resolver = Resolver(str(mesh_path), allow_anywhere=True)

    def get(self, name):
        p = locate_side_file(self.mesh_path, name)
        try:
            if self.check_path is not None:
                self.check_path(p, f'file "{name}" named by the mesh')
            return read_checked(p, MAX_MESH_BYTES, "mesh side")
        except BadFile as e:
            self.error = self.error or SceneError(f'file "{name}" named by the mesh ({p}) {e.message}',
                                                  file=str(self.mesh_path))
        except SceneError as e:
            self.error = self.error or e
        raise FileNotFoundError(name)


def _load_npz(data: bytes, fname: str):
    """positions, faces[, normals, uvs, colors] from an uncompressed .npz (what save_scene writes)."""
    import zipfile
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            for info in z.infolist():
                if info.compress_type != zipfile.ZIP_STORED:   # sizes of stored members are real
                    raise SceneError(f"{info.filename}: compressed .npz members are not read "
                                     f"(write it with numpy.savez)", file=fname)
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except SceneError:
        raise
    except Exception as exc:
        raise SceneError(f"cannot read mesh: {type(exc).__name__}: {exc}", file=fname) from None
    unknown = set(arrays) - {"positions", "faces", "normals", "uvs", "colors"}
    if unknown or not {"positions", "faces"} <= set(arrays):
        raise SceneError(f"a .npz mesh holds positions, faces and optionally normals, uvs, colors; "
                         f"got {', '.join(sorted(arrays)) or 'nothing'}", file=fname)
    try:
        return Mesh(arrays["positions"], arrays["faces"], arrays.get("normals"), arrays.get("uvs"),
                    arrays.get("colors"), Path(fname).stem)
    except SceneError as e:
        raise SceneError(e.message, file=fname) from None


# ----------------------------------------------------------------------------- loading

def _finish_normals(mesh: Mesh, normals, report: dict):
    """Keep unit file normals bit for bit; normalise clearly non-unit ones, replace zero-length
    ones by the smooth normal; generate smooth normals when there are none (or any is NaN/inf)."""
    if normals is None:
        report["normals_generated"] = True
        mesh.normals = smooth_normals(mesh.positions, mesh.faces)
        return
    if not np.isfinite(normals).all():
        report["normals_nonfinite"] = int((~np.isfinite(normals).all(axis=1)).sum())
        mesh.normals = smooth_normals(mesh.positions, mesh.faces)
        return
    n = np.array(normals, dtype=np.float32)
    ln = np.linalg.norm(n.astype(np.float64), axis=1)
    fix = np.abs(ln - 1.0) > 1e-4
    if fix.any():
        zero = ln < 1e-20
        n[fix & ~zero] /= ln[fix & ~zero, None].astype(np.float32)
        if zero.any():
            n[zero] = smooth_normals(mesh.positions, mesh.faces)[zero]
            report["normals_replaced"] = int(zero.sum())
        if (fix & ~zero).any():
            report["normals_normalised"] = int((fix & ~zero).sum())
    mesh.normals = np.ascontiguousarray(n)


def load_mesh(path, name: str | None = None, *, check_path=None) -> Mesh:
    """Load a triangle mesh file (see _load_mesh_file for formats and checks). Files that name no
    other file (everything but glTF) are parsed once per process and content (rasterizer.core.memo);
    each call gets its own arrays."""
    if Path(path).suffix.lower() in (".gltf", ".glb"):
        return _load_mesh_file(path, name, check_path=check_path)   # side files: policy per call
    return memo.cached(memo.file_key("mesh", path, name),
                       lambda: _load_mesh_file(path, name, check_path=check_path), copy_mesh,
                       lambda m: sum(a.nbytes for a in (m.positions, m.faces, m.normals, m.uvs,
                                                        m.colors) if a is not None))


def copy_mesh(m: Mesh) -> Mesh:
    """A Mesh with its own copies of m's arrays and load report."""
    import copy
    c = [None if a is None else a.copy() for a in (m.normals, m.uvs, m.colors)]
    return Mesh(m.positions.copy(), m.faces.copy(), c[0], c[1], c[2], m.name,
                load_report=copy.deepcopy(m.load_report))


def _parse(path: Path, ext: str, data: bytes, check_path):
    """trimesh's parts of the file's bytes; every failure (including a referenced file's) is one
    SceneError naming the file."""
    import trimesh
    fname = str(path)
    resolver = _CheckedResolver(path, check_path)
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=ext[1:], resolver=resolver.resolver,
                              process=False, maintain_order=True, skip_materials=True)
    except SceneError:
        raise
    except IndexError as exc:
        raise SceneError(f"face references a vertex index out of range ({exc})", file=fname) from None
    except ImportError as exc:
        raise SceneError(f"cannot read mesh: trimesh needs the module {exc.name!r} for this file, "
                         f"which is not installed", file=fname) from None
    except Exception as exc:  # trimesh raises many types for corrupt input
        if resolver.error is not None:
            raise resolver.error from None
        raise SceneError(f"cannot read mesh: {type(exc).__name__}: {exc}", file=fname) from None
    if resolver.error is not None:
        raise resolver.error
    return _parts_of(loaded)


def _joined(parts, name: str, fname: str, report: dict):
    """-> (one Mesh of all parts with faces, their normals or None): an attribute is kept only
    if every part has it (else it is counted in report["attributes_dropped"])."""
    arrays = [_part_arrays(m, report) for m in parts]
    arrays = [a for a in arrays if a[1].shape[0] > 0]
    if not arrays:
        raise SceneError("mesh has no faces (triangles)", file=fname)
    offsets = np.cumsum([0] + [a[0].shape[0] for a in arrays])
    positions = np.vstack([a[0] for a in arrays])
    faces = np.vstack([a[1] + off for a, off in zip(arrays, offsets)])

    def joined(k, attr):
        vals = [a[k] for a in arrays]
        if any(x is None for x in vals):
            if any(x is not None for x in vals):
                report.setdefault("attributes_dropped", []).append(attr)
            return None
        return np.vstack(vals)

    normals, uvs, colors = joined(2, "normals"), joined(3, "uvs"), joined(4, "colors")
    try:
        mesh = Mesh(positions, faces, None, uvs, colors, name)
    except SceneError as e:
        raise SceneError(e.message, file=fname) from None
    return mesh.validate(file=fname), normals


def _load_mesh_file(path, name: str | None = None, *, check_path=None) -> Mesh:
    """Load a triangle mesh from OBJ, PLY, STL, OFF, GLB/glTF (via trimesh) or .npz (the arrays
    positions, faces[, normals, uvs, colors], taken exactly as stored).

    The file is read with read_checked (a regular file of at most MAX_MESH_BYTES) and parsed by
    ``trimesh.load(..., process=False, maintain_order=True, skip_materials=True)``: vertex order and
    per-vertex normal directions and UVs are kept exactly as in the file (OBJ corners with differing
    v/vt/vn are split by trimesh in face order); materials and their images are not read (a scene
    gives the material).  Files a glTF names (buffers) go through the same checks and through
    `check_path(path, what)` (the scene's path policy), if given.  Files without normals get
    area-weighted smooth normals (`smooth_normals`).  8-bit vertex colours are treated as sRGB and
    decoded to linear RGB.  Multi-mesh files (glTF scenes) are flattened with their node
    transforms; an attribute is kept only if every part has it.

    Raises SceneError(file=path) for a missing/unreadable file, OBJ index 0, a binary STL whose
    size disagrees with its header, no faces, indices out of range or NaN/inf positions.  What was
    repaired or dropped is counted in the mesh's `load_report` (see `report_line`).
    """
    path = Path(path)
    fname = str(path)
    if not path.exists():
        raise SceneError("mesh file not found", file=fname)
    ext = path.suffix.lower()
    if ext not in MESH_EXTENSIONS:
        raise SceneError(f"unsupported mesh format {ext or '(no extension)'!r}; "
                         f"supported: {', '.join(MESH_EXTENSIONS)}", file=fname)
    try:
        data = read_checked(path, MAX_MESH_BYTES, "mesh")
    except BadFile as e:
        raise SceneError(e.message, file=fname) from None
    report: dict = {}
    if ext == ".npz":                 # the arrays exactly as stored (what save_scene wrote)
        mesh = _load_npz(data, fname)
        mesh.name = name or path.stem
        return mesh.validate(file=fname)
    disk_key = None if ext in (".gltf", ".glb") else mesh_cache.key_of(data)
    hit = mesh_cache.load(disk_key) if disk_key else None
    if hit is not None:           # these bytes passed this code's checks before: the same arrays
        mesh = Mesh(hit["positions"], hit["faces"], hit.get("normals"), hit.get("uvs"),
                    hit.get("colors"), name or path.stem,
                    load_report=json.loads(str(hit["report"])) if "report" in hit else None)
        return mesh.validate(file=fname)
    if ext == ".obj":
        _scan_obj(data, fname, report)
        data = _absolute_indices(data, fname)
    elif ext == ".stl":
        _check_stl(data, fname)
    parts = _parse(path, ext, data, check_path)
    mesh, normals = _joined(parts, name or path.stem, fname, report)
    _finish_normals(mesh, normals, report)
    mesh.load_report = report
    mesh.validate(file=fname)
    if disk_key:
        mesh_cache.store(disk_key, {**{k: getattr(mesh, k) for k in mesh_cache.FIELDS},
                                   "report": np.array(json.dumps(report))})
    return mesh


_REPAIRS = (("faces_dropped", "{} face(s) with fewer than 3 vertices dropped"),
            ("normals_nonfinite", "{} NaN/infinite normal(s): smooth normals used instead"),
            ("normals_replaced", "{} zero-length normal(s) replaced by smooth normals"),
            ("normals_normalised", "{} non-unit normal(s) normalised"),
            ("uvs_dropped", "{} UVs not one per vertex: UVs dropped"),
            ("normals_dropped", "{} normals not one per vertex: normals dropped"),
            ("attributes_dropped", "{} missing in some parts: dropped"))


def report_line(report: dict) -> str | None:
    """One line saying what loading repaired or dropped, or None when nothing was."""
    out = []
    for k, text in _REPAIRS:
        v = report.get(k)
        if v:
            out.append(text.format(", ".join(v) if isinstance(v, list) else v))
    return "; ".join(out) or None


# ----------------------------------------------------------------------------- trimesh objects

def _texture_image(visual):
    """The PIL image of a trimesh TextureVisuals' material (simple or PBR), or None."""
    mat = getattr(visual, "material", None)
    for attr in ("image", "baseColorTexture"):
        img = getattr(mat, attr, None)
        if img is not None:
            return img
    return None


def from_trimesh(tm, name: str | None = None):
    """(Mesh, texture image array or None) from a trimesh.Trimesh or trimesh.Scene (flattened).

    Vertex order, faces, UVs and vertex colours are kept; normals only when the mesh carries them
    (computed or read), else smooth normals; the texture image of a TextureVisuals material is
    returned as a uint8 array for the caller to make a Texture of."""
    import trimesh
    if not isinstance(tm, (trimesh.Trimesh, trimesh.Scene)):
        raise SceneError(f"expected a trimesh.Trimesh or trimesh.Scene, got {type(tm).__name__}",
                         key="Scene.add(mesh)")
    parts = _parts_of(tm)
    report: dict = {}
    arrays = [_part_arrays(m, report) for m in parts]
    if not arrays:
        raise SceneError("the trimesh object has no triangle geometry", key="Scene.add(mesh)")
    offsets = np.cumsum([0] + [a[0].shape[0] for a in arrays])

    def joined(k):
        vals = [a[k] for a in arrays]
        return None if any(x is None for x in vals) else np.vstack(vals)

    mesh = Mesh(np.vstack([a[0] for a in arrays]),
                np.vstack([a[1] + off for a, off in zip(arrays, offsets)]),
                None, joined(3), joined(4), name or getattr(tm, "metadata", {}).get("name", "") or "")
    mesh.validate()
    _finish_normals(mesh, joined(2), report)
    mesh.load_report = report
    image = None
    if len(parts) == 1:
        img = _texture_image(getattr(parts[0], "visual", None))
        if img is not None:
            from rasterizer.assets.textures import pil_pixels
            image = pil_pixels(img) if hasattr(img, "mode") else np.array(img)
    return mesh, image
