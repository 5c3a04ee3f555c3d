"""glTF files in scenes: one object per node primitive, the file's materials as `shader: pbr`
Materials, its cameras and KHR_lights_punctual lights as the renderer's, a camera framing the
bounds and a default light rig for files that bring neither.

* Materials (when the scene object names none and the file has materials): base colour =
  baseColorFactor x baseColorTexture (sRGB-decoded) x COLOR_0; metallicFactor x texture B,
  roughnessFactor x texture G; normalTexture with its scale (a tangent-space normal map; the
  file's TANGENT when the primitive has one, else the tangent frame from the UVs); occlusion
  (R, strength); emissiveFactor (x KHR_materials_emissive_strength) x emissiveTexture;
  KHR_materials_unlit -> shader color. alphaMode/alphaCutoff -> alpha_mode/alpha_cutoff/opacity,
  doubleSided -> double_sided (false: back faces culled), all also kept in Material.gltf. A primitive without a material in a file with materials gets glTF's default
  material (white, metallic 1, roughness 1); a file without any material keeps the normal shader.
* Samplers: wrapS -> the texture's wrap (wrapT too; when they differ wrapS is used and the load
  report says so), filters as gltf.filter_of. KHR_texture_transform and texCoord are applied to
  the primitive's UVs (the renderer has one UV set per vertex): a material whose textures ask
  for different UV sets or transforms uses its base colour texture's, reported.
* Cameras: the node's world matrix places the camera (looking down its -Z, up its +Y);
  perspective yfov -> fov, znear/zfar (no zfar: 4 x the bounds' far side); orthographic ymag ->
  height 2·ymag.
* Lights: point I = intensity·color (candela, E = I/r²), spot the same with the cone angles
  (outer capped at the renderer's 89°), directional E = intensity·color (lux); `range` is not
  modelled (the falloff stays 1/r²).
"""
from __future__ import annotations

import math

import numpy as np

from rasterizer.assets.gltf import DEFAULT_MATERIAL, WRAP_MODES, filter_of, read_gltf
from rasterizer.assets.meshes import Mesh
from rasterizer.assets.textures import Texture
from rasterizer.core.errors import SceneError
from rasterizer.scene.camera import Camera
from rasterizer.scene.defaults import PBR_RIG as DEFAULT_RIG, pbr_rig as default_rig  # noqa: F401
from rasterizer.scene.lights import LIGHT_TYPES

__all__ = ["GltfAsset", "load_asset", "framing_camera", "default_rig", "DEFAULT_RIG"]

GLTF_LIGHTS = {c.gltf_type: c for c in LIGHT_TYPES if c.gltf_type}  # by KHR_lights_punctual type


def _rows(m, v, w=1.0):
    v = np.asarray(v, np.float64)
    return (m[:3, :3] @ v.T).T + (m[:3, 3] if w else 0.0)


class GltfAsset:
    """A glTF file read for a scene: its parts as (name, Mesh, node matrix, Material or None)."""

    def __init__(self, path, types, check_path=None, data=None):
        """types: the (Material, NormalMap) classes the file's materials become (scene.model's,
        passed in: model calls this module for Scene.add of a trimesh scene)."""
        self.types = types
        self.g = read_gltf(path, check_path=check_path, data=data)
        self.path = str(path)
        self._tex: dict = {}
        self._mats: dict = {}
        self.report: dict = dict(self.g.report)

    # -- textures and materials
    def texture(self, ref, srgb):
        key = (ref["image"], srgb, tuple(sorted(ref["sampler"].items())))
        t = self._tex.get(key)
        if t is None:
            s = ref["sampler"]
            ws, wt = WRAP_MODES.get(s.get("wrapS", 10497)), WRAP_MODES.get(s.get("wrapT", 10497))
            if ws is None or wt is None:
                raise SceneError(f"samplers: wrap mode {s.get('wrapS')!r}/{s.get('wrapT')!r}; "
                                 f"expected 10497, 33071 or 33648", file=self.path)
            if ws != wt:
                self.report["wrap_t_ignored"] = self.report.get("wrap_t_ignored", 0) + 1
            t = Texture(self.g.image(ref["image"]), srgb=srgb, filter=filter_of(s), wrap=ws)
            t.name = f"{self.path}#images[{ref['image']}]"
            self._tex[key] = t
        return t

    def material(self, index, vertex_colors: bool):
        Material, NormalMap = self.types
        key = (index, vertex_colors)
        if key in self._mats:
            return self._mats[key]
        md = DEFAULT_MATERIAL if index is None else self.g.materials[index]
        base = np.asarray(md["base_color"][:3], np.float64)
        kw = {}
        if md["base_texture"] is not None:
            kw["color"] = self.texture(md["base_texture"], True)
        elif vertex_colors:
            kw["color"] = "vertex"
        else:
            kw["color"] = base
        if md["unlit"]:
            m = Material(name=md["name"], shader="color", **kw)
        else:
            nt = md["normal_texture"]
            m = Material(name=md["name"], shader="pbr", metallic=md["metallic"],
                         roughness=md["roughness"], emissive=md["emissive"],
                         normal_map=None if nt is None else NormalMap(
                             texture=self.texture(nt, False), strength=max(nt["scale"], 0.0)),
                         **kw)
            if md["mr_texture"] is not None:
                m.metallic_roughness = self.texture(md["mr_texture"], False)
            if md["occlusion_texture"] is not None:
                m.occlusion = self.texture(md["occlusion_texture"], False)
                m.occlusion_strength = float(np.clip(md["occlusion_texture"]["scale"], 0, 1))
            if md["emissive_texture"] is not None and np.any(md["emissive"] > 0):
                m.emissive_texture = self.texture(md["emissive_texture"], True)
        if md["base_texture"] is not None:      # texel x factor, or x COLOR_0 x factor (baked)
            m.color = np.ones(3) if vertex_colors else base
            m.vertex_tint = vertex_colors
        mode = str(md["alpha_mode"]).lower()      # glTF OPAQUE | MASK | BLEND
        if mode in ("mask", "blend"):
            m.alpha_mode = mode
            m.opacity = float(np.clip(md["base_color"][3], 0.0, 1.0))
            m.alpha_cutoff = float(np.clip(md["alpha_cutoff"], 0.0, 1.0))
        m.double_sided = bool(md["double_sided"])
        m.gltf = {"material": md["name"], "alpha_mode": md["alpha_mode"],
                  "alpha_cutoff": md["alpha_cutoff"], "alpha": float(md["base_color"][3]),
                  "double_sided": md["double_sided"], "file": self.path}
        self._mats[key] = m
        return m

    def _uv_choice(self, md):
        refs = [md[k] for k in ("base_texture", "mr_texture", "normal_texture",
                                "occlusion_texture", "emissive_texture") if md[k] is not None]
        if not refs:
            return None
        first = refs[0]
        if any((r["texcoord"], r["transform"]) != (first["texcoord"], first["transform"])
               for r in refs[1:]):
            self.report["uv_sets_merged"] = self.report.get("uv_sets_merged", 0) + 1
        return first["texcoord"], first["transform"]

    def mesh(self, part, index):
        """The renderer's Mesh of one part: UVs of the material's set with its
        KHR_texture_transform, v flipped; COLOR_0 x baseColorFactor when the material uses
        vertex colours; file tangents kept as `file_tangents`."""
        md = (DEFAULT_MATERIAL if part.material is None else self.g.materials[part.material]) \
            if self.g.materials else None
        uvs = None
        choice = self._uv_choice(md) if md is not None else None
        if choice is not None:
            tc, tt = choice
            if tc >= len(part.uvs):
                raise SceneError(f'{part.name}: material "{md["name"]}" samples TEXCOORD_{tc} but '
                                 f'the primitive has {len(part.uvs)} UV set(s)', file=self.path)
            uv = part.uvs[tc]
            if tt is not None:
                (ox, oy), rot, (sx, sy) = tt
                c, s = math.cos(rot), math.sin(rot)
                u = c * sx * uv[:, 0] + s * sy * uv[:, 1] + ox
                v = -s * sx * uv[:, 0] + c * sy * uv[:, 1] + oy
                uv = np.stack([u, v], axis=1)
            uvs = np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)
        elif part.uvs:
            uvs = np.stack([part.uvs[0][:, 0], 1.0 - part.uvs[0][:, 1]], axis=1)
        colors = part.colors
        if colors is not None and md is not None:
            colors = colors * np.asarray(md["base_color"][:3])[None, :]
        from rasterizer.assets.mesh_files import _finish_normals
        try:
            mesh = Mesh(part.positions, part.faces, None, uvs, colors, part.name)
            mesh.validate(file=self.path)
        except SceneError as e:
            raise SceneError(f"{part.name}: {e.message}", file=self.path) from None
        rep: dict = {}
        _finish_normals(mesh, part.normals, rep)
        rep = {k: v for k, v in rep.items() if k != "normals_generated"}
        if part.tangents is not None and uvs is not None:
            t = part.tangents.astype(np.float32).copy()
            t[:, 3] = np.where(t[:, 3] < 0, -1.0, 1.0)
            mesh.file_tangents = np.ascontiguousarray(t)
        mesh.load_report = {**rep, **self.report}
        return mesh

    def objects(self, material=None):
        """[(part name, Mesh, node matrix, Material or None)]: `material` for every part when
        given, else the file's (None when the file has no materials: the caller's default)."""
        out = []
        for k, p in enumerate(self.g.parts):
            use_file = material is None and bool(self.g.materials)
            mesh = self.mesh(p, k)
            mat = material
            if use_file:
                mat = self.material(p.material, mesh.colors is not None)
            out.append((p.name, mesh, p.matrix, mat))
        return out

    # -- cameras and lights
    def camera_names(self) -> list:
        return [c["name"] for c in self.g.cameras]

    def find_camera(self, which):
        cams = self.g.cameras
        if isinstance(which, int) or (isinstance(which, str) and which.isdigit()):
            i = int(which)
            if not 0 <= i < len(cams):
                raise SceneError(f"camera index {i} out of range: the file has {len(cams)} "
                                 f"camera(s)", file=self.path)
            return cams[i]
        for c in cams:
            if c["name"] == which:
                return c
        names = ", ".join(repr(c["name"]) for c in cams) or "none"
        raise SceneError(f"no camera named {which!r} (the file's cameras: {names})",
                         file=self.path)

    def camera(self, which, model=np.eye(4)):
        c = self.find_camera(which)
        M = model @ c["matrix"]
        eye = M[:3, 3]
        fwd = M[:3, :3] @ np.array([0.0, 0.0, -1.0])
        up = M[:3, :3] @ np.array([0.0, 1.0, 0.0])
        fwd /= np.linalg.norm(fwd)
        lo, hi = self.g.bounds
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        reach = float(np.max(np.linalg.norm(_rows(model, corners) - eye, axis=1)))
        far_default = max(4.0 * reach, 1.0)
        if c["type"] == "perspective":
            near = c["znear"]
            far = float(c["zfar"]) if c.get("zfar") else max(far_default, near * 10)
            return Camera(type="perspective", eye=eye, target=eye + fwd, up=up,
                          fov=math.degrees(c["yfov"]), near=near, far=far,
                          aspect=c.get("aspect"))
        near = max(c["znear"], 1e-4)
        return Camera(type="orthographic", eye=eye, target=eye + fwd, up=up,
                      height=2.0 * c["ymag"], near=near, far=max(c["zfar"], near * 10),
                      aspect=c["xmag"] / c["ymag"] if c["ymag"] > 0 else None)

    def lights(self, model=np.eye(4)):
        out = []
        for L in self.g.lights:
            M = model @ L["matrix"]
            pos = M[:3, 3]
            d = M[:3, :3] @ np.array([0.0, 0.0, -1.0])
            d = d / (np.linalg.norm(d) or 1.0)
            e = L["color"] * L["intensity"]
            out.append(GLTF_LIGHTS[L["type"]].from_gltf(pos, d, e, L))
        return out


def trimesh_parts(tm, material, types, name):
    """Scene.add of a trimesh.Scene (what trimesh.load gives for a glTF file) or of a Trimesh
    whose material is a trimesh PBRMaterial: ([(object name, Mesh, node matrix, Material or
    None)], single) read from the GLB trimesh exports, as `objects: [{mesh: x.glb}]` reads a
    file (names `name/node`; `name` alone for the single Trimesh); None for other objects."""
    import sys
    trimesh = sys.modules.get("trimesh")   # a trimesh object implies it is imported
    if trimesh is None:
        return None
    single = isinstance(tm, trimesh.Trimesh) and isinstance(
        getattr(getattr(tm, "visual", None), "material", None), trimesh.visual.material.PBRMaterial)
    if not (single or isinstance(tm, trimesh.Scene)):
        return None
    originals = []
    try:
        with _stand_ins(tm, trimesh, originals):
            data = (trimesh.Scene(tm) if single else tm).export(file_type="glb")
    except Exception as exc:  # trimesh's exporter raises many types
        raise SceneError(f"cannot read the trimesh {type(tm).__name__} as glTF: "
                         f"{type(exc).__name__}: {exc}", key="Scene.add(mesh)") from None
    try:
        asset = GltfAsset(f"trimesh {type(tm).__name__} {name!r}", types, data=data)
        _put_back(asset.g, originals)
        parts = asset.objects(material)
    except SceneError as e:
        raise SceneError(e.message, key="Scene.add(mesh)") from None
    return [(name if single else f"{name}/{p}", m, node, mat) for p, m, node, mat in parts], single


_IMAGE_SLOTS = ("baseColorTexture", "emissiveTexture", "normalTexture", "occlusionTexture",
                "metallicRoughnessTexture", "image")


class _stand_ins:
    """While trimesh exports: every texture image of the materials swapped for a 1×1 image whose
    pixel numbers its decoded pixels in `originals` (the exporter would re-encode each as PNG:
    most of Scene.add's time for large textures); the images come back afterwards. Images with
    equal pixels share a number, so trimesh's material de-duplication (by content) pairs
    materials as it did."""

    def __init__(self, tm, trimesh, originals):
        geoms = tm.geometry.values() if isinstance(tm, trimesh.Scene) else [tm]
        mats = {id(m): m for g in geoms      # geometries may share one material object
                if (m := getattr(getattr(g, "visual", None), "material", None)) is not None}
        self.mats = list(mats.values())
        self.originals = originals
        self.swapped = []

    def __enter__(self):
        from PIL import Image

        from rasterizer.assets.images import pil_pixels
        stand_in = {}                         # id(image) -> its stand-in
        seen = {}                             # a cheap signature -> numbers of those pixels
        for m in self.mats:
            for slot in _IMAGE_SLOTS:
                img = getattr(m, slot, None) if hasattr(type(m), slot) else None
                if not isinstance(img, Image.Image):
                    continue
                if id(img) not in stand_in:
                    px = pil_pixels(img)
                    sig = (px.shape, px.dtype.str, px.ravel()[::4099].tobytes())
                    same = seen.setdefault(sig, [])
                    i = next((k for k in same if np.array_equal(self.originals[k], px)), None)
                    if i is None:
                        i = len(self.originals)
                        self.originals.append(px)
                        same.append(i)
                    stand_in[id(img)] = Image.new("RGB", (1, 1), (i & 255, i >> 8 & 255, i >> 16))
                self.swapped.append((m, slot, img))
                setattr(m, slot, stand_in[id(img)])
        return self

    def __exit__(self, *exc):
        for m, slot, img in reversed(self.swapped):
            setattr(m, slot, img)
        return False


def _put_back(g, originals):
    """g's images (all stand-ins of _stand_ins) <- the pixels they number."""
    for index in range(len(g.doc.get("images", [])) if originals else 0):
        px = g.image(index)
        if px.shape[:2] == (1, 1) and px.ndim == 3:
            i = int(px[0, 0, 0]) | int(px[0, 0, 1]) << 8 | int(px[0, 0, 2]) << 16
            if i < len(originals):
                g._images[index] = originals[i]


def load_asset(path, types, check_path=None) -> GltfAsset:
    return GltfAsset(path, types, check_path)


def framing_camera(lo, hi, fov=45.0, aspect=4 / 3) -> Camera:
    """A perspective camera looking at the centre of the box lo..hi from +Z and a little above,
    far enough that the box's bounding sphere fits the narrower field of view."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    c = (lo + hi) / 2
    r = max(float(np.linalg.norm(hi - lo)) / 2, 1e-6)
    half = math.radians(fov) / 2
    narrow = min(half, math.atan(math.tan(half) * aspect))
    d = r / math.sin(narrow) * 1.05
    direction = np.array([0.0, 0.3, 1.0]) / math.sqrt(1.09)
    eye = c + d * direction
    return Camera(type="perspective", eye=eye, target=c, up=(0, 1, 0), fov=fov,
                  near=max(d - r * 1.5, d * 1e-3), far=d + r * 1.5)
