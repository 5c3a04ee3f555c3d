"""glTF 2.0 files as scenes: every node's primitives with their world transforms, the file's
materials, samplers, cameras and KHR_lights_punctual lights, read from the JSON and the binary
buffers directly (trimesh's loader flattens the file and drops TANGENT, TEXCOORD_1, samplers,
KHR_texture_transform, cameras and lights).

read_gltf(path) -> GltfFile: `parts` (one per node x primitive: name, world matrix, arrays,
material index), `materials` (plain dicts in glTF's terms, textures resolved to image indices
and samplers), `cameras` and `lights` (each with its node's world matrix) and `image(i)` (the
decoded pixels). Buffers and images a .gltf names go through files.read_checked and the scene's
path policy (`check_path`), as mesh side files. Every problem in the file is a SceneError naming
the file and the JSON path (`accessors[3]: ...`). Pure NumPy + Pillow: never imports numba.

Conventions: glTF is right-handed, +Y up, metres, like the renderer's world; glTF UVs have v
down (0 at the image's top), the renderer's v up, so v is flipped once here (after
KHR_texture_transform, which is defined on glTF's UVs). Vertex colours (COLOR_0) are linear in
glTF and are kept as they are (alpha dropped, counted in the report).
"""
from __future__ import annotations

import base64
import io
import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, read_checked
from rasterizer.core.limits import MAX_IMAGE_BYTES, MAX_MESH_BYTES

__all__ = ["GltfFile", "GltfPart", "read_gltf", "is_gltf", "WRAP_MODES", "filter_of"]

_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
               5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
WRAP_MODES = {10497: "repeat", 33071: "clamp", 33648: "mirror"}
_NEAREST = (9728, 9984, 9986)            # NEAREST, NEAREST_MIPMAP_NEAREST, NEAREST_MIPMAP_LINEAR
_MIPMAPPED = (9984, 9985, 9986, 9987)


def is_gltf(path) -> bool:
    return Path(path).suffix.lower() in (".gltf", ".glb")


def filter_of(sampler: dict) -> str:
    """The renderer's filter for a glTF sampler: a mip-mapped minification filter -> trilinear,
    a NEAREST magnification filter -> nearest, else (and with no sampler) bilinear; glTF leaves
    undefined filters to the implementation, and trilinear is what viewers use for them."""
    mag, mn = sampler.get("magFilter"), sampler.get("minFilter")
    if mn in _MIPMAPPED or mn is None and mag is None:
        return "trilinear"
    if mag in _NEAREST or mag is None and mn in _NEAREST:
        return "nearest"
    return "bilinear"


@dataclass
class GltfPart:
    """One primitive of one node: its arrays in the node's space and where it sits."""
    name: str
    matrix: np.ndarray                   # (4, 4) float64 node -> world
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None
    uvs: list                            # [TEXCOORD_0, TEXCOORD_1, ...] (V, 2) glTF UVs (v down)
    colors: np.ndarray | None            # COLOR_0 RGB, linear
    tangents: np.ndarray | None          # TANGENT (V, 4): xyz, w = bitangent sign
    material: int | None                 # index into GltfFile.materials
    report: dict = field(default_factory=dict)


@dataclass
class GltfFile:
    path: Path
    doc: dict
    parts: list
    materials: list                      # glTF material dicts (defaults filled in)
    cameras: list                        # [{name, index, matrix, type, yfov, ...}]
    lights: list                         # [{name, matrix, type, color, intensity, ...}]
    report: dict
    _reader: object = None
    _images: dict = field(default_factory=dict)

    def image(self, index: int):
        """The decoded pixels of images[index] as an array (palette and 16-bit PNGs handled as
        textures.pil_pixels does)."""
        if index not in self._images:
            self._images[index] = _decode_image(self, index)
        return self._images[index]

    @property
    def bounds(self):
        """(lo, hi) of every part's world-space positions."""
        pts = [(p.matrix[:3, :3] @ p.positions.T.astype(np.float64)).T + p.matrix[:3, 3]
               for p in self.parts]
        allp = np.concatenate(pts)
        return allp.min(axis=0), allp.max(axis=0)


# ----------------------------------------------------------------------------- reading

class _Reader:
    def __init__(self, path: Path, data: bytes, check_path):
        self.path, self.check_path = path, check_path
        self.fname = str(path)
        self.bin = None
        if data[:4] == b"glTF":
            self.doc = self._glb(data)
        else:
            try:
                self.doc = json.loads(data)
            except (ValueError, UnicodeDecodeError) as exc:
                self.fail(f"cannot read mesh: not glTF JSON ({exc})")
        if not isinstance(self.doc, dict):
            self.fail("not glTF: the JSON is not an object")
        ver = str(self.doc.get("asset", {}).get("version", "2.0")) \
            if isinstance(self.doc.get("asset"), dict) else "2.0"
        if not ver.startswith("2"):
            self.fail(f"asset.version {ver!r}: only glTF 2.0 is read")
        self.buffers = [None] * len(self._list("buffers"))

    def fail(self, message):
        raise SceneError(message, file=self.fname)

    def _glb(self, data):
        if len(data) < 20:
            self.fail(f"cannot read mesh: a GLB file is at least 20 bytes, this one has {len(data)}")
        _, version, length = struct.unpack_from("<III", data, 0)
        if version != 2:
            self.fail(f"GLB version {version}: only glTF 2.0 is read")
        if length > len(data):
            self.fail(f"cannot read mesh: the GLB header says {length} bytes, the file has "
                      f"{len(data)}")
        off, doc = 12, None
        while off + 8 <= length:
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if len(chunk) != clen:
                self.fail(f"GLB chunk at byte {off} declares {clen} bytes past the end of the file")
            if ctype == 0x4E4F534A:
                try:
                    doc = json.loads(chunk)
                except (ValueError, UnicodeDecodeError) as exc:
                    self.fail(f"GLB JSON chunk is not JSON: {exc}")
            elif ctype == 0x004E4942 and self.bin is None:
                self.bin = chunk
            off += 8 + clen + (-clen % 4)
        if doc is None:
            self.fail("GLB file has no JSON chunk")
        return doc

    def _list(self, key):
        v = self.doc.get(key, [])
        if not isinstance(v, list):
            self.fail(f"{key}: expected a list, got {type(v).__name__}")
        return v

    def item(self, key, index, where):
        items = self._list(key)
        if not isinstance(index, int) or isinstance(index, bool) or not 0 <= index < len(items):
            self.fail(f"{where}: {key} index {index!r} out of range (the file has {len(items)} "
                      f"{key})")
        it = items[index]
        if not isinstance(it, dict):
            self.fail(f"{key}[{index}]: expected an object")
        return it

    def _uri_bytes(self, uri, where, limit, what):
        if uri.startswith("data:"):
            head, _, body = uri.partition(",")
            try:
                return base64.b64decode(body, validate=False) if head.endswith(";base64") \
                    else body.encode()
            except ValueError as exc:
                self.fail(f"{where}: bad data URI ({exc})")
        from rasterizer.assets.mesh_files import locate_side_file
        p = locate_side_file(self.path, uri)
        try:
            if self.check_path is not None:
                self.check_path(p, f'file "{uri}" named by the mesh')
            return read_checked(p, limit, what)
        except BadFile as e:
            self.fail(f'{where}: file "{uri}" ({p}) {e.message}')

    def buffer(self, index, where):
        if self.buffers and 0 <= index < len(self.buffers) and self.buffers[index] is not None:
            return self.buffers[index]
        b = self.item("buffers", index, where)
        uri = b.get("uri")
        if uri is None:
            if index != 0 or self.bin is None:
                self.fail(f"buffers[{index}]: no uri and no GLB binary chunk")
            data = self.bin
        else:
            data = self._uri_bytes(str(uri), f"buffers[{index}]", MAX_MESH_BYTES, "mesh side")
        n = b.get("byteLength")
        if not isinstance(n, int) or n > len(data):
            self.fail(f"buffers[{index}]: byteLength {n!r} but {len(data)} bytes were read")
        self.buffers[index] = data
        return data

    def view(self, index, where):
        bv = self.item("bufferViews", index, where)
        where = f"bufferViews[{index}]"
        data = self.buffer(bv.get("buffer", -1), where)
        off, n = bv.get("byteOffset", 0), bv.get("byteLength")
        if not isinstance(off, int) or not isinstance(n, int) or off < 0 or n < 0 \
                or off + n > len(data):
            self.fail(f"{where}: byteOffset {off!r} + byteLength {n!r} exceeds its buffer "
                      f"({len(data)} bytes)")
        return data[off:off + n], bv.get("byteStride")

    def accessor(self, index, where):
        acc = self.item("accessors", index, where)
        where = f"accessors[{index}]"
        ctype, atype, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if ctype not in _COMPONENTS or atype not in _WIDTH or not isinstance(count, int) \
                or count < 0:
            self.fail(f"{where}: componentType {ctype!r}, type {atype!r}, count {count!r}: "
                      f"expected one of {sorted(_COMPONENTS)}, one of {', '.join(_WIDTH)} and a "
                      f"count >= 0")
        dt = np.dtype(_COMPONENTS[ctype]).newbyteorder("<")
        width = _WIDTH[atype]
        if "bufferView" in acc:
            data, stride = self.view(acc["bufferView"], where)
            off = acc.get("byteOffset", 0)
            elem = dt.itemsize * width
            stride = stride or elem
            if not isinstance(off, int) or off < 0 or stride < elem:
                self.fail(f"{where}: byteOffset {off!r} / byteStride {stride!r} invalid")
            need = off + (count - 1) * stride + elem if count else 0
            if need > len(data):
                self.fail(f"{where}: {count} x {atype} {dt.name} from byte {off} (stride {stride}) "
                          f"needs {need} bytes, its bufferView has {len(data)}")
            raw = np.frombuffer(data, np.uint8, count=max(need - off, 0), offset=off) \
                if count else np.zeros(0, np.uint8)
            if count:
                rows = np.lib.stride_tricks.as_strided(raw, (count, elem), (stride, 1))
                out = np.ascontiguousarray(rows).view(dt).reshape(count, width)
            else:
                out = np.zeros((0, width), dt)
            out = out.copy()
        else:
            out = np.zeros((count, width), dt)
        sp = acc.get("sparse")
        if isinstance(sp, dict):
            n = sp.get("count", 0)
            ii, vv = sp.get("indices", {}), sp.get("values", {})
            idt = _COMPONENTS.get(ii.get("componentType"))
            if idt is None or not isinstance(n, int):
                self.fail(f"{where}.sparse: bad indices")
            idata, _ = self.view(ii.get("bufferView", -1), f"{where}.sparse.indices")
            vdata, _ = self.view(vv.get("bufferView", -1), f"{where}.sparse.values")
            try:
                idx = np.frombuffer(idata, idt, n, ii.get("byteOffset", 0)).astype(np.int64)
                val = np.frombuffer(vdata, dt, n * width, vv.get("byteOffset", 0)).reshape(n, width)
            except ValueError:
                self.fail(f"{where}.sparse: {n} values do not fit their bufferViews")
            if n and (idx.min() < 0 or idx.max() >= count):
                self.fail(f"{where}.sparse: index {int(idx.max())} out of range (count {count})")
            out[idx] = val
        if acc.get("normalized") and dt.kind in "iu":
            scale = float(np.iinfo(dt).max)
            out = np.maximum(out.astype(np.float64) / scale, -1.0)
        return out


def _strip_faces(idx, mode):
    """Triangle list of a TRIANGLE_STRIP (5) or TRIANGLE_FAN (6) index sequence."""
    n = len(idx) - 2
    if n <= 0:
        return np.zeros((0, 3), np.int64)
    k = np.arange(n)
    if mode == 6:
        return np.stack([np.full(n, idx[0]), idx[k + 1], idx[k + 2]], axis=1)
    even = (k % 2) == 0          # strips alternate winding: swap the first two of odd triangles
    a = np.where(even, idx[k], idx[k + 1])
    b = np.where(even, idx[k + 1], idx[k])
    return np.stack([a, b, idx[k + 2]], axis=1)


def _node_matrix(r, node, where):
    if "matrix" in node:
        m = np.asarray(node["matrix"], np.float64)
        if m.shape != (16,) or not np.isfinite(m).all():
            r.fail(f"{where}.matrix: expected 16 finite numbers")
        return m.reshape(4, 4).T                    # column-major
    t = np.asarray(node.get("translation", [0, 0, 0]), np.float64)
    q = np.asarray(node.get("rotation", [0, 0, 0, 1]), np.float64)
    s = np.asarray(node.get("scale", [1, 1, 1]), np.float64)
    if t.shape != (3,) or q.shape != (4,) or s.shape != (3,) or not (
            np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(s).all()):
        r.fail(f"{where}: translation, rotation, scale must be 3, 4 and 3 finite numbers")
    x, y, z, w = q / (np.linalg.norm(q) or 1.0)
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[:3, :3] = R * s[None, :]
    M[:3, 3] = t
    return M


def _attr(r, prim, name, where):
    a = prim.get("attributes", {})
    if name not in a:
        return None
    return r.accessor(a[name], f"{where}.attributes.{name}")


def _primitive(r, prim, where, report):
    mode = prim.get("mode", 4)
    if mode not in (4, 5, 6):
        report["non_triangle_primitives"] = report.get("non_triangle_primitives", 0) + 1
        return None
    pos = _attr(r, prim, "POSITION", where)
    if pos is None:
        r.fail(f"{where}: no POSITION attribute")
    if pos.shape[1] != 3:
        r.fail(f"{where}.attributes.POSITION: expected VEC3")
    pos = pos.astype(np.float64)
    if not np.isfinite(pos).all():
        r.fail(f"{where}.attributes.POSITION: NaN or infinite positions")
    v = pos.shape[0]
    if "indices" in prim:
        idx = r.accessor(prim["indices"], f"{where}.indices")
        if idx.shape[1] != 1 or idx.dtype.kind not in "iu":
            r.fail(f"{where}.indices: expected unsigned integer SCALARs")
        idx = idx[:, 0].astype(np.int64)
    else:
        idx = np.arange(v, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= v):
        r.fail(f"{where}.indices: vertex index {int(idx.max())} out of range ({v} vertices)")
    if mode == 4:
        if idx.size % 3:
            r.fail(f"{where}.indices: {idx.size} indices is not a multiple of 3 (TRIANGLES)")
        faces = idx.reshape(-1, 3)
    else:
        faces = _strip_faces(idx, mode)

    def rows(name, width):
        a = _attr(r, prim, name, where)
        if a is None:
            return None
        if a.shape[0] != v or a.shape[1] < width:
            r.fail(f"{where}.attributes.{name}: {a.shape[0]} x {a.shape[1]} values, expected "
                   f"{v} x {width} (one per vertex)")
        a = a.astype(np.float64)
        if not np.isfinite(a).all():
            r.fail(f"{where}.attributes.{name}: NaN or infinite values")
        return a
    normals = rows("NORMAL", 3)
    tangents = rows("TANGENT", 4)
    uvs = []
    while f"TEXCOORD_{len(uvs)}" in prim.get("attributes", {}):
        uvs.append(rows(f"TEXCOORD_{len(uvs)}", 2)[:, :2])
    colors = rows("COLOR_0", 3)
    if colors is not None:
        if colors.shape[1] == 4 and (colors[:, 3] < 1).any():
            report["vertex_alpha_dropped"] = report.get("vertex_alpha_dropped", 0) + 1
        colors = colors[:, :3]
    mat = prim.get("material")
    if mat is not None:
        r.item("materials", mat, f"{where}.material")
    return pos, faces, normals, uvs, colors, tangents, mat


def _texref(r, t, where):
    """A textureInfo -> {image, sampler, texcoord, scale/strength, transform} or None."""
    if t is None:
        return None
    if not isinstance(t, dict) or "index" not in t:
        r.fail(f"{where}: expected a textureInfo with an index")
    tex = r.item("textures", t["index"], f"{where}.index")
    src = tex.get("source")
    ext = tex.get("extensions", {})
    if src is None:                         # KHR_texture_basisu / EXT_texture_webp only
        for e in ext.values():
            if isinstance(e, dict) and "source" in e:
                src = e["source"]
                break
    if src is None:
        r.fail(f"textures[{t['index']}]: no source image")
    r.item("images", src, f"textures[{t['index']}].source")
    sampler = r.item("samplers", tex["sampler"], f"textures[{t['index']}].sampler") \
        if "sampler" in tex else {}
    out = {"image": src, "sampler": sampler, "texcoord": int(t.get("texCoord", 0)),
           "scale": float(t.get("scale", t.get("strength", 1.0))), "transform": None}
    tt = t.get("extensions", {}).get("KHR_texture_transform")
    if isinstance(tt, dict):
        out["transform"] = (tuple(float(x) for x in tt.get("offset", (0, 0))),
                            float(tt.get("rotation", 0.0)),
                            tuple(float(x) for x in tt.get("scale", (1, 1))))
        if "texCoord" in tt:
            out["texcoord"] = int(tt["texCoord"])
    return out


def _material(r, i, m):
    where = f"materials[{i}]"
    pbr = m.get("pbrMetallicRoughness", {}) or {}
    ext = m.get("extensions", {}) or {}

    def num(v, lo, hi, name, n=None):
        a = np.asarray(v, np.float64)
        if (n is not None and a.shape != (n,)) or not np.isfinite(a).all():
            r.fail(f"{where}.{name}: expected {n or 1} finite number(s), got {v!r}")
        return np.clip(a, lo, hi)
    emissive = num(m.get("emissiveFactor", [0, 0, 0]), 0, np.inf, "emissiveFactor", 3)
    strength = ext.get("KHR_materials_emissive_strength", {})
    if isinstance(strength, dict):
        emissive = emissive * float(strength.get("emissiveStrength", 1.0))
    mode = m.get("alphaMode", "OPAQUE")
    if mode not in ("OPAQUE", "MASK", "BLEND"):
        r.fail(f"{where}.alphaMode: {mode!r}; expected OPAQUE, MASK or BLEND")
    return {
        "name": m.get("name") or f"material{i}",
        "base_color": num(pbr.get("baseColorFactor", [1, 1, 1, 1]), 0, 1, "baseColorFactor", 4),
        "base_texture": _texref(r, pbr.get("baseColorTexture"), f"{where}.pbrMetallicRoughness"
                                ".baseColorTexture"),
        "metallic": float(num(pbr.get("metallicFactor", 1.0), 0, 1, "metallicFactor")),
        "roughness": float(num(pbr.get("roughnessFactor", 1.0), 0, 1, "roughnessFactor")),
        "mr_texture": _texref(r, pbr.get("metallicRoughnessTexture"),
                              f"{where}.pbrMetallicRoughness.metallicRoughnessTexture"),
        "normal_texture": _texref(r, m.get("normalTexture"), f"{where}.normalTexture"),
        "occlusion_texture": _texref(r, m.get("occlusionTexture"), f"{where}.occlusionTexture"),
        "emissive": emissive,
        "emissive_texture": _texref(r, m.get("emissiveTexture"), f"{where}.emissiveTexture"),
        "alpha_mode": mode,
        "alpha_cutoff": float(num(m.get("alphaCutoff", 0.5), 0, np.inf, "alphaCutoff")),
        "double_sided": bool(m.get("doubleSided", False)),
        "unlit": "KHR_materials_unlit" in ext,
    }


DEFAULT_MATERIAL = {"name": "gltf default", "base_color": np.ones(4), "base_texture": None,
                    "metallic": 1.0, "roughness": 1.0, "mr_texture": None, "normal_texture": None,
                    "occlusion_texture": None, "emissive": np.zeros(3), "emissive_texture": None,
                    "alpha_mode": "OPAQUE", "alpha_cutoff": 0.5, "double_sided": False,
                    "unlit": False}


def _camera(r, ci, node_name, M):
    c = r.item("cameras", ci, f"nodes[{node_name}].camera")
    out = {"name": c.get("name") or node_name or f"camera{ci}", "index": ci, "matrix": M,
           "type": c.get("type")}
    if c.get("type") == "perspective":
        p = c.get("perspective", {})
        out.update(yfov=float(p.get("yfov", 0.8)), znear=float(p.get("znear", 0.01)),
                   zfar=p.get("zfar"), aspect=p.get("aspectRatio"))
        if not (0 < out["yfov"] < math.pi) or not out["znear"] > 0:
            r.fail(f"cameras[{ci}].perspective: yfov {out['yfov']} must be in (0, pi) and znear "
                   f"> 0")
    elif c.get("type") == "orthographic":
        o = c.get("orthographic", {})
        out.update(xmag=float(o.get("xmag", 1)), ymag=float(o.get("ymag", 1)),
                   znear=float(o.get("znear", 0.0)), zfar=float(o.get("zfar", 100.0)))
    else:
        r.fail(f"cameras[{ci}].type: {c.get('type')!r}; expected perspective or orthographic")
    return out


def _light(r, li, node_name, M):
    lights = r.doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    if not isinstance(li, int) or not 0 <= li < len(lights):
        r.fail(f"nodes[{node_name}].extensions.KHR_lights_punctual.light: index {li!r} out of "
               f"range (the file has {len(lights)} lights)")
    L = lights[li]
    kind = L.get("type")
    if kind not in ("point", "spot", "directional"):
        r.fail(f"extensions.KHR_lights_punctual.lights[{li}].type: {kind!r}")
    sp = L.get("spot", {}) if kind == "spot" else {}
    return {"name": L.get("name") or f"light{li}", "matrix": M, "type": kind,
            "color": np.clip(np.asarray(L.get("color", [1, 1, 1]), np.float64), 0, None),
            "intensity": max(float(L.get("intensity", 1.0)), 0.0), "range": L.get("range"),
            "inner": float(sp.get("innerConeAngle", 0.0)),
            "outer": float(sp.get("outerConeAngle", math.pi / 4))}


def read_gltf(path, *, check_path=None, data=None) -> GltfFile:
    """Read a .gltf / .glb file: the default scene's node tree (every scene's when none is
    default, every root node when there are no scenes), each node's mesh primitives with the
    node's world matrix, its camera and its light. data: the file's bytes when they are in
    memory (a trimesh scene exported as GLB; `path` then only names it in messages)."""
    path = Path(path)
    if data is None:
        try:
            data = read_checked(path, MAX_MESH_BYTES, "mesh")
        except BadFile as e:
            raise SceneError(e.message, file=str(path)) from None
    r = _Reader(path, data, check_path)
    doc = r.doc
    nodes = r._list("nodes")
    scenes = r._list("scenes")
    if scenes:
        si = doc.get("scene", 0)
        sc = r.item("scenes", si, "scene")
        roots = sc.get("nodes", [])
    else:
        child = {c for n in nodes if isinstance(n, dict) for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in child]
    report: dict = {}
    parts, cameras, lights = [], [], []
    mesh_cache: dict = {}
    stack = [(n, np.eye(4), 0) for n in reversed(roots)]
    seen = set()
    while stack:
        ni, parent, depth = stack.pop()
        node = r.item("nodes", ni, "scenes.nodes")
        if ni in seen or depth > 256:
            r.fail(f"nodes[{ni}]: the node tree has a cycle")
        seen.add(ni)
        M = parent @ _node_matrix(r, node, f"nodes[{ni}]")
        nname = node.get("name") or f"node{ni}"
        if "mesh" in node:
            mi = node["mesh"]
            mesh = r.item("meshes", mi, f"nodes[{ni}].mesh")
            if mi not in mesh_cache:
                prims = mesh.get("primitives", [])
                mesh_cache[mi] = [_primitive(r, p, f"meshes[{mi}].primitives[{k}]", report)
                                  for k, p in enumerate(prims)]
            for k, got in enumerate(mesh_cache[mi]):
                if got is None or got[1].shape[0] == 0:
                    continue
                pos, faces, normals, uvs, colors, tangents, mat = got
                name = nname if len(mesh_cache[mi]) == 1 else f"{nname}.{k}"
                parts.append(GltfPart(name, M, pos, faces, normals, uvs, colors, tangents, mat))
        if "camera" in node:
            cameras.append(_camera(r, node["camera"], nname, M))
        le = node.get("extensions", {}).get("KHR_lights_punctual")
        if isinstance(le, dict) and "light" in le:
            lights.append(_light(r, le["light"], nname, M))
        for c in reversed(node.get("children", [])):
            stack.append((c, M, depth + 1))
    materials = [_material(r, i, m) for i, m in enumerate(r._list("materials"))]
    if not parts:
        r.fail("the glTF scene has no triangle geometry")
    return GltfFile(path, doc, parts, materials, cameras, lights, report, r)


def _decode_image(g: GltfFile, index: int):
    from PIL import Image

    from rasterizer.assets.textures import pil_pixels
    r = g._reader
    img = r.item("images", index, "images")
    where = f"images[{index}]"
    if "bufferView" in img:
        data, _ = r.view(img["bufferView"], where)
    elif "uri" in img:
        data = r._uri_bytes(str(img["uri"]), where, MAX_IMAGE_BYTES, "texture")
    else:
        r.fail(f"{where}: neither uri nor bufferView")
    try:
        with Image.open(io.BytesIO(data)) as im:
            im.load()
            return pil_pixels(im)
    except SceneError:
        raise
    except Exception as exc:
        r.fail(f"{where}: cannot decode the image ({type(exc).__name__}: {exc})")
