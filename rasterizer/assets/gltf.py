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

import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, read_checked
from rasterizer.core.limits import MAX_IMAGE_BYTES, MAX_MESH_BYTES
from rasterizer.assets.gltf_json import Reader, finite, flag, is_int, show

__all__ = ["GltfFile", "GltfPart", "read_gltf", "is_gltf", "WRAP_MODES", "filter_of"]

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
        return r.numbers(node["matrix"], 16, f"{where}.matrix").reshape(4, 4).T  # column-major
    try:
        t = r.numbers(node.get("translation", [0, 0, 0]), 3, where)
        q = r.numbers(node.get("rotation", [0, 0, 0, 1]), 4, where)
        s = r.numbers(node.get("scale", [1, 1, 1]), 3, where)
    except SceneError:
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
    a = r.obj(prim.get("attributes"), f"{where}.attributes", {})
    if name not in a:
        return None
    return r.accessor(a[name], f"{where}.attributes.{name}")


def _primitive(r, prim, where, report):
    prim = r.obj(prim, where)
    mode = prim.get("mode", 4)
    if not is_int(mode) or mode not in (4, 5, 6):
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
    while f"TEXCOORD_{len(uvs)}" in r.obj(prim.get("attributes"), where, {}):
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
    ext = r.obj(tex.get("extensions"), f"textures[{t['index']}].extensions", {})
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
    for key in ("wrapS", "wrapT", "magFilter", "minFilter"):
        if key in sampler and not is_int(sampler[key]):
            r.fail(f"textures[{t['index']}].sampler.{key}: {show(sampler[key])}: expected a "
                   f"glTF enum number")
    scale_key = "strength" if "strength" in t else "scale"
    out = {"image": src, "sampler": sampler,
           "texcoord": r.integer(t.get("texCoord", 0), f"{where}.texCoord"),
           "scale": r.number(t.get(scale_key, 1.0), f"{where}.{scale_key}"), "transform": None}
    tt = r.obj(t.get("extensions"), f"{where}.extensions", {}).get("KHR_texture_transform")
    if tt is not None:
        tw = f"{where}.extensions.KHR_texture_transform"
        tt = r.obj(tt, tw)
        out["transform"] = (tuple(r.numbers(tt.get("offset", [0, 0]), 2, f"{tw}.offset")),
                            r.number(tt.get("rotation", 0.0), f"{tw}.rotation"),
                            tuple(r.numbers(tt.get("scale", [1, 1]), 2, f"{tw}.scale")))
        if "texCoord" in tt:
            out["texcoord"] = r.integer(tt["texCoord"], f"{tw}.texCoord")
    return out


def _material(r, i, m):
    where = f"materials[{i}]"
    m = r.obj(m, where)
    pbr = r.obj(m.get("pbrMetallicRoughness"), f"{where}.pbrMetallicRoughness", {})
    ext = r.obj(m.get("extensions"), f"{where}.extensions", {})

    def num(v, lo, hi, name, n=None):
        a = finite(v, n)
        if a is None:
            r.fail(f"{where}.{name}: expected {n or 1} finite number(s), got {show(v)}")
        return np.clip(np.float64(a) if n is None else a, lo, hi)
    emissive = num(m.get("emissiveFactor", [0, 0, 0]), 0, np.inf, "emissiveFactor", 3)
    strength = ext.get("KHR_materials_emissive_strength")
    if strength is not None:
        sw = f"{where}.extensions.KHR_materials_emissive_strength"
        emissive = emissive * r.number(r.obj(strength, sw).get("emissiveStrength", 1.0),
                                       f"{sw}.emissiveStrength", 0.0)
    mode = m.get("alphaMode", "OPAQUE")
    if not isinstance(mode, str) or mode not in ("OPAQUE", "MASK", "BLEND"):
        r.fail(f"{where}.alphaMode: {mode!r}; expected OPAQUE, MASK or BLEND")
    return {
        "name": str(m.get("name") or f"material{i}"),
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
        "double_sided": flag(r, m.get("doubleSided", False), f"{where}.doubleSided"),
        "unlit": "KHR_materials_unlit" in ext,
    }


DEFAULT_MATERIAL = {"name": "gltf default", "base_color": np.ones(4), "base_texture": None,
                    "metallic": 1.0, "roughness": 1.0, "mr_texture": None, "normal_texture": None,
                    "occlusion_texture": None, "emissive": np.zeros(3), "emissive_texture": None,
                    "alpha_mode": "OPAQUE", "alpha_cutoff": 0.5, "double_sided": False,
                    "unlit": False}


def _camera(r, ci, node_name, M):
    c = r.item("cameras", ci, f"nodes[{node_name}].camera")
    out = {"name": str(c.get("name") or node_name or f"camera{ci}"), "index": ci, "matrix": M,
           "type": c.get("type")}
    w = f"cameras[{ci}]"
    if c.get("type") == "perspective":
        p = r.obj(c.get("perspective"), f"{w}.perspective", {})
        yfov, znear = p.get("yfov", 0.8), p.get("znear", 0.01)
        if finite(yfov) is None or finite(znear) is None or not (0 < yfov < math.pi) \
                or not znear > 0:
            r.fail(f"{w}.perspective: yfov {show(yfov)} must be in (0, pi) and znear "
                   f"{show(znear)} > 0")
        zfar, aspect = p.get("zfar"), p.get("aspectRatio")
        out.update(yfov=float(yfov), znear=float(znear),
                   zfar=None if zfar is None else r.number(
                       zfar, f"{w}.perspective.zfar", float(znear), what="a number > znear"),
                   aspect=None if aspect is None else r.number(
                       aspect, f"{w}.perspective.aspectRatio", 1e-6, 1e6,
                       what="a number in [1e-6, 1e6]"))
    elif c.get("type") == "orthographic":
        o = r.obj(c.get("orthographic"), f"{w}.orthographic", {})
        mags = [abs(r.number(o.get(k, 1), f"{w}.orthographic.{k}")) for k in ("xmag", "ymag")]
        if min(mags) == 0:
            r.fail(f"{w}.orthographic: xmag and ymag must not be 0")
        znear = r.number(o.get("znear", 0.0), f"{w}.orthographic.znear", 0.0)
        zfar = r.number(o.get("zfar", 100.0), f"{w}.orthographic.zfar", znear,
                        what="a number > znear")
        out.update(xmag=mags[0], ymag=mags[1], znear=znear, zfar=zfar)
    else:
        r.fail(f"cameras[{ci}].type: {c.get('type')!r}; expected perspective or orthographic")
    return out


def _light(r, li, node_name, M):
    """A KHR_lights_punctual light, its values checked against the extension's schema."""
    ext = r.obj(r.doc.get("extensions"), "extensions", {})
    kl = r.obj(ext.get("KHR_lights_punctual"), "extensions.KHR_lights_punctual", {})
    lights = r.seq(kl.get("lights", []), "extensions.KHR_lights_punctual.lights")
    if not is_int(li) or not 0 <= li < len(lights):
        r.fail(f"nodes[{node_name}].extensions.KHR_lights_punctual.light: index {li!r} out of "
               f"range (the file has {len(lights)} lights)")
    w = f"extensions.KHR_lights_punctual.lights[{li}]"
    L = r.obj(lights[li], w)
    kind = L.get("type")
    if not isinstance(kind, str) or kind not in ("point", "spot", "directional"):
        r.fail(f"{w}.type: {show(kind)}; expected point, spot or directional")
    color = r.numbers(L.get("color", [1, 1, 1]), 3, f"{w}.color")
    out = {"name": str(L.get("name") or f"light{li}"), "matrix": M, "type": kind,
           "color": np.clip(color, 0, None),
           "intensity": r.number(L.get("intensity", 1.0), f"{w}.intensity", 0.0,
                                 what="a finite number >= 0"),
           "range": None if L.get("range") is None else r.number(
               L["range"], f"{w}.range", 1e-300, what="a number > 0"),
           "inner": 0.0, "outer": math.pi / 4}
    if kind == "spot":
        sp = r.obj(L.get("spot"), f"{w}.spot", {})
        outer = r.number(sp.get("outerConeAngle", math.pi / 4), f"{w}.spot.outerConeAngle",
                         1e-300, what="an angle > 0 (radians; glTF allows up to pi/2)")
        inner = r.number(sp.get("innerConeAngle", 0.0), f"{w}.spot.innerConeAngle", 0.0,
                         what="an angle >= 0 (radians)")
        if inner >= outer:
            r.fail(f"{w}.spot: innerConeAngle {inner} must be >= 0 and < outerConeAngle {outer}")
        out.update(inner=inner, outer=outer)
    return out


def _parents(r, nodes) -> dict:
    """{child: parent} of the node list, checking that it is a forest: every `children` a list
    of node indices, no node with two parents, no cycle."""
    parent_of: dict = {}
    for i, n in enumerate(nodes):
        n = r.obj(n, f"nodes[{i}]")
        for c in r.indices(n.get("children", []), f"nodes[{i}].children"):
            if c in parent_of:
                r.fail(f"nodes[{c}] is a child of both nodes[{parent_of[c]}] and nodes[{i}]")
            parent_of[c] = i
    reaches_root: set = set()                    # one parent each: walk up once per node
    for start in parent_of:
        path, ni = [], start
        while ni in parent_of and ni not in reaches_root:
            if ni in path:
                r.fail(f"nodes[{ni}]: the node tree has a cycle")
            path.append(ni)
            ni = parent_of[ni]
        reaches_root.update(path)
    return parent_of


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
    r = Reader(path, data, check_path)
    doc = r.doc
    nodes = r._list("nodes")
    scenes = r._list("scenes")
    parent_of = _parents(r, nodes)
    if scenes:
        si = doc.get("scene", 0)
        sc = r.item("scenes", si, "scene")
        roots = r.indices(sc.get("nodes", []), f"scenes[{si}].nodes")
        for ni in roots:
            if ni in parent_of:
                r.fail(f"nodes[{ni}] is a root of scenes[{si}] and a child of "
                       f"nodes[{parent_of[ni]}]")
    else:
        roots = [i for i in range(len(nodes)) if i not in parent_of]
    report: dict = {}
    parts, cameras, lights = [], [], []
    mesh_cache: dict = {}
    stack = [(n, np.eye(4)) for n in reversed(roots)]
    seen = set()
    while stack:
        ni, parent = stack.pop()
        node = r.item("nodes", ni, "scenes.nodes")
        if ni in seen:           # with one parent per node and parentless roots: only a root twice
            r.fail(f"nodes[{ni}] is listed twice as a root of the scene")
        seen.add(ni)
        M = parent @ _node_matrix(r, node, f"nodes[{ni}]")
        nname = str(node.get("name") or f"node{ni}")
        if "mesh" in node:
            mi = node["mesh"]
            mesh = r.item("meshes", mi, f"nodes[{ni}].mesh")
            if mi not in mesh_cache:
                prims = r.seq(mesh.get("primitives", []), f"meshes[{mi}].primitives")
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
        le = r.obj(node.get("extensions"), f"nodes[{ni}].extensions", {}).get(
            "KHR_lights_punctual")
        if le is not None and "light" in r.obj(le, f"nodes[{ni}].extensions.KHR_lights_punctual"):
            lights.append(_light(r, le["light"], nname, M))
        for c in reversed(node.get("children", [])):
            stack.append((c, M))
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
        if not isinstance(img["uri"], str):
            r.fail(f"{where}.uri: {show(img['uri'])}: expected a string")
        data = r._uri_bytes(img["uri"], where, MAX_IMAGE_BYTES, "texture")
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
