"""The scene model: the dataclasses the YAML loader builds and the Python API constructs by hand.

Every scene key of a section is one dataclass field made by `key(kind, default, doc)`: that
declaration is the key's type, range, choices, default and documentation, read by validation,
`--set`, the defaults, `scene_summary`, `save_scene` and the scene reference (docs.py).
Constructing a dataclass checks its fields (SceneError naming ``Class(argument)``); checks that
relate several fields (`problems()`) run in load_scene, in `Scene(...)` and in the named camera
constructors, not in `dataclasses.replace`, so a renderer test can still hand over odd cameras.

Camera is in camera.py. Touches: keys, limits, meshes.Mesh, mesh_files.from_trimesh,
textures.Texture.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import (REQUIRED, RGB, Bool, ByteSize, Choice, Custom, Int, Number,
                                  OrNull, Text, Vec, coerce, key, keys_of, parse_arg, show, strict,
                                  suggest)
from rasterizer.core.limits import (DERIVATIVE_FILTERS, BUMP_KN, COLOR_SPACES, COVERAGE_MODES, CULL_MODES, DEFAULT_TILE,
                                    DISPLACEMENT_MODES, INTERPOLATIONS, MAX_EXPOSURE,
                                    MAX_SAMPLES_TOTAL, MAX_SIZE, MAX_SUBDIVISIONS,
                                    NORMAL_MAP_SPACES, PRECISIONS, SAMPLE_COUNTS, SHADERS,
                                    SHADING_RATES, TANGENT_FRAMES, TILE_SIZES)
from rasterizer.core.limits import ALPHA_MODES, K_BUFFER_SIZES, TRANSPARENCY_METHODS
from rasterizer.assets.mesh_files import from_trimesh
from rasterizer.assets.meshes import Mesh
from rasterizer.assets.textures import Texture
from rasterizer.scene.camera import Camera
from rasterizer.scene.defaults import mark_defaults
from rasterizer.scene.lights import Lights
from rasterizer.scene.schema import TRANSFORM_KEYS

__all__ = ["RenderSettings", "Camera", "Lights", "NormalMap", "Bump", "Displacement",
           "Material", "SceneObject", "Scene", "model_matrix", "transform_matrix", "parse_transform"]


# ----------------------------------------------------------------------------- render

@strict
@dataclass(eq=False)
class RenderSettings:
    width: int = key(Int(1, MAX_SIZE), 640, "image width in pixels")
    height: int = key(Int(1, MAX_SIZE), 480,
                      "image height in pixels; width·height·samples must be <= 2**28")
    samples: int = key(Choice(SAMPLE_COUNTS), 1, "samples per pixel (D3D patterns for 4/8/16, an "
                       "8×8 grid for 64)")
    background: np.ndarray = key(RGB(), 0.0, "linear RGB clear colour (one number = grey)")
    output: str = key(Text("an output file path"), "render.png",
                      "default output file, relative to the current directory")
    color_space: str = key(Choice(COLOR_SPACES), "srgb", "the output transfer")
    exposure: float = key(Number(-MAX_EXPOSURE, MAX_EXPOSURE), 0.0,
                          "stops: colour ·= 2**exposure before the transfer")
    cull: str = key(Choice(CULL_MODES), "none", "face culling (front = counter-clockwise on screen)")
    interpolation: str = key(Choice(INTERPOLATIONS), "perspective",
                             "affine is the course's shortcut, an accuracy experiment (triangles "
                             "crossing the near plane stay perspective-correct)")
    coverage: str = key(Choice(COVERAGE_MODES), "fixed8",
                        "edge functions: int64 with 8 or 4 sub-pixel bits and the top-left rule, or "
                        "float32 with no tie rule (cracks and double hits): an accuracy knob")
    precision: str = key(Choice(PRECISIONS), "float32",
                         "shading arithmetic: the Numba kernels, or the NumPy reference (slow)")
    shading: str = key(Choice(SHADING_RATES), "sample",
                       "with several samples: shade every sample (supersampling), or once per "
                       "pixel and covering triangle at the pixel centre when covered (MSAA)")
    tile_size: int = key(Choice(TILE_SIZES), DEFAULT_TILE,
                         "binning tile in pixels (the image does not depend on it)")
    threads: int | None = key(OrNull(Int(1), "all cores"), None,
                              "worker threads (the image does not depend on it)")
    memory_limit: int | None = key(OrNull(ByteSize(), "half the available memory"), None,
                                   "the resource budget: a scene whose estimated memory (frame "
                                   "buffers, triangles after tessellation, texels) exceeds it is "
                                   "refused before anything large is allocated")
    transparency: str = key(Choice(TRANSPARENCY_METHODS), "exact",
                            "blend materials: every fragment in front of the opaque surface sorted "
                            "by depth per sample (exact), the k_buffer nearest sorted and the rest "
                            "merged (k_buffer), or weighted blended OIT (weighted, one pass, no "
                            "sort): accuracy knobs")
    k_buffer: int = key(Choice(K_BUFFER_SIZES), 4, "K, the fragments per sample kept sorted by "
                        "transparency: k_buffer")

    def __post_init__(self):
        coerce(self, "RenderSettings")

    def __call__(self, **kwargs):
        """``scene.render(...)`` renders the scene these settings belong to: the same as
        ``rasterizer.render(scene, ...)`` (aovs=, camera=, threads=, visibility=, encode8=).
        ``scene.render`` itself stays the settings (``scene.render.width``)."""
        import importlib
        ref = getattr(self, "_scene", None)
        scene = ref() if ref is not None else None
        if scene is None or scene.render is not self:
            raise SceneError("these render settings belong to no scene; call "
                             "rasterizer.render(scene) (scene.render holds the settings)",
                             key="RenderSettings")
        # the package's entry point, looked up at call time: the scene model does not import
        # the renderer (tests/test_architecture.py), the renderer is what a render needs
        return importlib.import_module("rasterizer.frame.renderer").render(scene, **kwargs)

    def problems(self, given=()) -> list:
        """[(key, message)] for limits that relate several keys (the sample memory guard)."""
        total = self.width * self.height * self.samples
        if total > MAX_SAMPLES_TOTAL:
            k = "samples" if "samples" in given or not given else (
                "width" if "width" in given else "height")
            return [(k, f"width*height*samples = {self.width}*{self.height}*{self.samples} = {total} "
                        f"exceeds the memory guard of 2**28 = {MAX_SAMPLES_TOTAL} samples; lower the "
                        f"resolution or the sample count")]
        return []


# ----------------------------------------------------------------------------- materials

def _map_texture(v, where):
    """A Texture for a normal/height map: linear data (an explicit srgb=True is an error)."""
    if isinstance(v, np.ndarray):
        v = Texture(v, srgb=False)
    if not isinstance(v, Texture):
        raise SceneError(f"expected a Texture or an (H, W, 1|3|4) array, got {show(v)}",
                         key=f"{where}(texture)")
    if v.srgb:
        if v.srgb_given:
            raise SceneError("normal/height maps are linear data; make the texture with srgb=False",
                             key=f"{where}(texture)")
        v = v.linear()
    return v


_TEXTURE = Custom("a Texture or an (H, W, 1|3|4) array",
                  accept=lambda v: isinstance(v, (Texture, np.ndarray)),
                  doc="a texture name or an inline texture mapping")


@strict
@dataclass(eq=False)
class NormalMap:
    """A normal map; `texture` holds encoded normals rgb = n·0.5 + 0.5, read as linear data."""
    texture: Texture = key(_TEXTURE, REQUIRED, "encoded normals rgb = n·0.5 + 0.5 (linear data)")
    space: str = key(Choice(NORMAL_MAP_SPACES), "tangent", "tangent space (per-sample TBN) or "
                     "object space (the object's normal matrix)")
    strength: float = key(Number(0), 1.0, "scales the decoded x and y")
    flip_green: bool = key(Bool(), False, "for DirectX-style maps (green = −v)")

    def __post_init__(self):
        coerce(self, "NormalMap")
        self.texture = _map_texture(self.texture, "NormalMap")


@strict
@dataclass(eq=False)
class Bump:
    """Bump mapping from a height map (one channel, or the luminance of RGB; linear data).
    Slopes: height_scale (world units per unit of height) if not None, else the course's kh, kn."""
    texture: Texture = key(_TEXTURE, REQUIRED, "the height map (one channel, or Rec. 709 luminance "
                           "of RGB; linear data)")
    kh: float = key(Number(), 0.2, "the course's constant: dp/du = kh·kn·[h(u + 1/w) − h(u)]")
    kn: float = key(Number(), BUMP_KN, "the course's constant (see kh): its kn = 0.1 on heights "
                    "0..255·√3 is 0.1·255·√3 on heights in [0, 1]")
    height_scale: float | None = key(OrNull(Number(), "use kh, kn"), None,
                                     "world units per unit of height: true world-space slopes "
                                     "(not together with kh, kn)")

    def __post_init__(self):
        coerce(self, "Bump")
        self.texture = _map_texture(self.texture, "Bump")
        d = keys_of(Bump)
        if self.height_scale is not None and (self.kh, self.kn) != (d["kh"].default, d["kn"].default):
            raise SceneError("height_scale and kh/kn are mutually exclusive: give either "
                             "height_scale (world units per unit of height) or the course "
                             "parameters kh, kn", key="Bump(height_scale)")


@strict
@dataclass(eq=False)
class Displacement:
    """Displacement along the normal by scale·(h − midlevel) world units (h: height map value)."""
    texture: Texture = key(_TEXTURE, REQUIRED, "the height map (linear data)")
    scale: float = key(Number(), 0.05, "world units per unit of height")
    midlevel: float = key(Number(), 0.0, "the height that stays in place")
    mode: str = key(Choice(DISPLACEMENT_MODES), "geometry",
                    "geometry: tessellate (Phong-curved midpoints) and move vertices along the "
                    "smooth normal, crack-free across UV seams; shading: the course's "
                    "approximation (moves the shading point, bends the normal; not with bump)")
    subdivisions: int = key(Int(0, MAX_SUBDIVISIONS), 3,
                            "uniform tessellation levels; the maximum level when budget_px is set")
    budget_px: float | None = key(OrNull(Number(0, lo_open=True, unit="pixels"),
                                         "uniform subdivision"), None,
                                  "adaptive: tessellate until projected edges are <= budget_px")

    def __post_init__(self):
        coerce(self, "Displacement")
        self.texture = _map_texture(self.texture, "Displacement")
        if self.mode == "geometry" and self.texture.filter in DERIVATIVE_FILTERS:
            raise SceneError(DISPLACEMENT_TRILINEAR, key="Displacement(texture.filter)")


DISPLACEMENT_TRILINEAR = ("trilinear needs screen-space uv derivatives (anisotropic too), and "
                          "displacement (mode geometry) samples heights at the vertices: use "
                          "nearest or bilinear")


def _part_kind(cls):
    name = re.sub(r"(?<!^)([A-Z])", r"_\1", cls.__name__).lower()
    return OrNull(Custom(f"a {cls.__name__} or a mapping of its keys",
                         accept=lambda v: isinstance(v, (cls, dict)),
                         convert=lambda v: v if isinstance(v, cls) else cls(**v),
                         doc=f"a mapping ({name} below)"), "none")


class _Color(Custom):
    """kd: an RGB / grey number, "vertex", a Texture or an (H, W, C) image array."""

    def __init__(self):
        super().__init__('a number >= 0, a list of 3 numbers >= 0 (RGB), "vertex", a texture name or '
                         'a texture mapping')
        self.rgb = RGB(self.what)

    def describe(self):
        return 'RGB or a number, "vertex" (mesh vertex colours), a texture name or an inline texture'

    def parse(self, v):
        if isinstance(v, Texture) or (isinstance(v, str) and v == "vertex"):
            return v
        if isinstance(v, np.ndarray) and v.ndim >= 2:
            return Texture(v)
        if isinstance(v, dict):             # a texture mapping, as in a scene file
            return Texture.from_mapping(v, "Material(color)")
        return self.rgb.parse(v)

    def plain(self, v):
        return v.tolist() if isinstance(v, np.ndarray) else v


@strict
@dataclass(eq=False)
class Material:
    """How a surface is shaded. ``Material(color=(0.8, 0.3, 0.2))``, ``Material(color=Texture(img))``,
    ``Material(color=image_array)``, ``Material(color="vertex")``; `color_source`, `color` and
    `texture` then say which: a constant kd, the mesh's vertex colours, or the texture."""
    name: str | None = None
    shader: str = key(Choice(SHADERS), "blinn_phong", "how the surface is lit: normal (colour = "
                      "normal), color (unlit kd), depth, blinn_phong, or pbr (glTF "
                      "metallic-roughness; kd is the base colour)")
    color_source: str = "constant"                # 'constant' | 'vertex' | 'texture' (from color)
    color: np.ndarray = key(_Color(), 0.8, "kd")
    texture: Texture | None = None
    ka: np.ndarray | None = key(OrNull(RGB(), "kd"), None, "ambient coefficient, scalar or RGB; "
                                "null: the sample's kd (colour, texel or vertex colour), so "
                                "lights.ambient Ia shows the surface colour times Ia")
    ks: np.ndarray = key(RGB(), 0.7937, "specular coefficient, scalar or RGB")
    shininess: float = key(Number(0), 150.0, "Blinn-Phong exponent p: max(0, n·h)^p by binary "
                           "exponentiation for the integer part of p (relative error ≈ p·2⁻²⁴)")
    normal_map: NormalMap | None = key(_part_kind(NormalMap), None, "a normal map (needs UVs)")
    bump: Bump | None = key(_part_kind(Bump), None, "bump mapping from a height map (needs UVs)")
    displacement: Displacement | None = key(_part_kind(Displacement), None,
                                            "displacement by a height map (needs UVs)")
    tangent_frame: str = key(Choice(TANGENT_FRAMES), "per_pixel",
                             "per_pixel (the interpolated frame re-orthonormalised per sample) or "
                             "per_vertex")
    alpha_mode: str = key(Choice(ALPHA_MODES), "opaque",
                          "opaque; mask (samples whose alpha is under alpha_cutoff are not "
                          "covered); blend (composited in depth order over the opaque surfaces, "
                          "writes no depth)")
    opacity: float = key(Number(0, 1), 1.0, "alpha, times the colour texture's alpha channel when "
                         "it has one (mask and blend)")
    alpha_cutoff: float = key(Number(0, 1), 0.5, "mask: the alpha under which a sample is not "
                              "covered")
    cast_shadows: bool = key(Bool(), False, "blend: the surface casts shadows as if opaque "
                             "(opaque and mask surfaces always do)")
    double_sided: bool = key(Bool(), True, "false: the back faces (clockwise on screen) of the "
                             "objects drawn with this material are culled, as glTF's doubleSided: "
                             "false (on top of render.cull; shadow maps keep both sides)")
    metallic: float = key(Number(0, 1), 0.0, "pbr: metalness (0 dielectric, 1 metal)")
    roughness: float = key(Number(0, 1), 0.5, "pbr: perceptual roughness (GGX a = roughness², "
                           "floored at 0.04)")
    emissive: np.ndarray = key(RGB(), 0.0, "pbr: emitted linear RGB radiance, added unlit")
    # pbr textures a glTF file gives (Python attributes, not scene keys): metallic (B) and
    # roughness (G) factors' texture, occlusion (R) with its strength, emissive (RGB, sRGB)
    metallic_roughness: Texture | None = None
    occlusion: Texture | None = None
    occlusion_strength: float = 1.0
    emissive_texture: Texture | None = None
    vertex_tint: bool = False                     # texel x vertex colour (glTF COLOR_0)
    gltf: dict | None = None                      # what a glTF material said (alphaMode, ...)
    _extra_attrs = ("is_unassigned",)

    def __post_init__(self):
        coerce(self, "Material")
        c = self.color
        if isinstance(c, Texture):
            self.texture, self.color_source, self.color = c, "texture", np.ones(3)
        elif isinstance(c, str):
            self.texture, self.color_source, self.color = None, "vertex", np.ones(3)
        elif self.texture is not None:
            if not isinstance(self.texture, Texture):
                raise SceneError(f"expected a Texture, got {show(self.texture)}", key="Material(texture)")
            self.color_source = "texture"
        elif self.color_source == "texture":
            raise SceneError("color_source is texture but no texture is given", key="Material(texture)")
        if self.color_source not in ("constant", "vertex", "texture"):
            raise SceneError(f"expected one of constant, vertex, texture, got {show(self.color_source)}",
                             key="Material(color_source)")
        if self.bump is not None and self.displacement is not None and \
                self.displacement.mode == "shading":
            raise SceneError("shading-mode displacement bends the normal from its own height map, "
                             "so it cannot be combined with bump; use one of them, or mode: "
                             "geometry", key="Material(displacement)")

    @classmethod
    def unassigned(cls) -> "Material":
        """The material of an object that names none: the normal shader (a material that is
        declared, in a file or in Python, defaults to blinn_phong)."""
        m = cls(name="default", shader="normal")
        m.is_unassigned = True
        return m

    def map_features(self) -> list[str]:
        """Names of the parts that need UVs and tangents: normal_map, bump, displacement."""
        return [k for k in ("normal_map", "bump", "displacement") if getattr(self, k) is not None]

    def pbr_textures(self) -> list:
        """The pbr textures present (metallic_roughness, occlusion, emissive_texture)."""
        if self.shader != "pbr":
            return []
        return [t for t in (self.metallic_roughness, self.occlusion, self.emissive_texture)
                if t is not None]

    def textures(self) -> list:
        """Every texture this material samples (colour first, then maps)."""
        out = [self.texture] if self.texture is not None else []
        return out + [getattr(self, k).texture for k in self.map_features()] + \
            self.pbr_textures()


# ----------------------------------------------------------------------------- objects

def _rot(axis: int, deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(4)
    m[i, i] = c
    m[i, j] = -s
    m[j, i] = s
    m[j, j] = c
    return m


def model_matrix(translate=(0, 0, 0), rotate=(0, 0, 0), scale=1.0) -> np.ndarray:
    """Model = T·R·S with R = Rz·Ry·Rx (degrees; X applied first).  scale: number or 3 numbers."""
    t = np.eye(4)
    t[:3, 3] = np.asarray(translate, dtype=np.float64)
    r = _rot(2, rotate[2]) @ _rot(1, rotate[1]) @ _rot(0, rotate[0])
    s = np.diag(list(np.broadcast_to(np.asarray(scale, dtype=np.float64), (3,))) + [1.0])
    return t @ r @ s


def parse_transform(transform, where: str, arg: str = "transform"):
    """A transform given in Python: None (identity), a 4x4 affine matrix, or a mapping of the
    transform keys (translate, rotate, scale, matrix) -> (4x4 float64 model matrix, the mapping
    parsed or None). SceneError naming `where(arg)` for anything else."""
    if transform is None:
        return np.eye(4), None
    if isinstance(transform, dict):
        spec = {}
        for k, v in transform.items():
            if k not in TRANSFORM_KEYS:
                raise SceneError(f'unknown key "{k}"{suggest(k, TRANSFORM_KEYS)}; allowed: '
                                 f'{", ".join(TRANSFORM_KEYS)}', key=f"{where}({arg})")
            spec[k] = parse_arg(TRANSFORM_KEYS[k].kind, v, where, f"{arg}.{k}")
        return transform_matrix(spec), spec
    return parse_arg(TRANSFORM_KEYS["matrix"].kind, transform, where, arg), None


def transform_matrix(values: dict) -> np.ndarray:
    """The model matrix of parsed transform keys (matrix, or translate/rotate/scale)."""
    if values.get("matrix") is not None:
        return np.array(values["matrix"], dtype=np.float64)
    d = {k: TRANSFORM_KEYS[k].default_value() for k in ("translate", "rotate", "scale")}
    d.update({k: v for k, v in values.items() if k != "matrix"})
    return model_matrix(d["translate"], d["rotate"], d["scale"])


@strict
@dataclass(eq=False)
class SceneObject:
    _extra_attrs = ("gltf_part",)             # (glTF asset, part) of a node primitive
    name: str
    mesh: Mesh
    model: np.ndarray                         # (4,4) float64, T·R·S
    material: Material
    source: str                               # mesh file path, "primitive:<type>" or "memory"
    primitive: dict | None = None             # {"type": ..., **params} for a primitive
    transform: dict | None = None             # the transform keys it was given, if any

    @property
    def load_report(self) -> dict:
        """What loading the mesh repaired or dropped (mesh_files.report_line words it)."""
        return self.mesh.load_report


# ----------------------------------------------------------------------------- the scene

_SCENE_KW = ("path", "render", "camera", "lights", "ambient", "materials", "textures", "objects",
             "data")


@strict
@dataclass(eq=False, init=False)
class Scene:
    """A scene: render settings, camera, lights, named materials/textures, objects.

        scene = Scene(width=640, height=480, samples=4, ambient=0.1)   # every render key
        scene.add(mesh, material=Material(color=(0.8, 0.3, 0.2)), transform=M)
        scene.camera = Camera.look_at(eye=(0, 1, 5), target=(0, 0, 0), fov=45)
        scene.lights.append(PointLight(position=(5, 5, 5), intensity=50))
    """
    path: Path | None
    render: RenderSettings
    camera: Camera
    lights: Lights
    materials: dict
    textures: dict
    objects: list
    data: dict                                # the validated plain dict a file was loaded from
    _attr_hints = {"ambient": " (did you mean scene.lights.ambient?)",
                   **{k: f" (render settings are scene.render.{k})" for k in keys_of(RenderSettings)}}

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        if name == "render" and isinstance(value, RenderSettings):
            import weakref
            object.__setattr__(value, "_scene", weakref.ref(self))

    def __init__(self, *, path=None, render=None, camera=None, lights=None, ambient=None,
                 materials=None, textures=None, objects=None, data=None, **render_keys):
        allowed = keys_of(RenderSettings)
        for k in render_keys:
            if k not in allowed:
                raise SceneError(f'unknown keyword "{k}"{suggest(k, list(allowed) + list(_SCENE_KW))}; '
                                 f'allowed: the render keys ({", ".join(allowed)}) and '
                                 f'{", ".join(_SCENE_KW)}', key="Scene")
        if render is None:
            vals = {k: parse_arg(allowed[k].kind, v, "Scene", k) for k, v in render_keys.items()}
            render = RenderSettings(**vals)
            for k, msg in render.problems(tuple(vals)):
                raise SceneError(msg, key=f"Scene({k})")
        elif render_keys:
            raise SceneError("give render=RenderSettings(...) or render keywords, not both", key="Scene")
        self.path = Path(path) if path is not None else None
        self.render = render
        auto_camera, auto_lights = camera is None, lights is None and ambient is None
        self.camera = Camera() if camera is None else camera
        if not isinstance(self.camera, Camera):
            raise SceneError(f"expected a Camera, got {type(self.camera).__name__}", key="Scene(camera)")
        if lights is None:
            lights = Lights()
        elif isinstance(lights, (list, tuple)):
            lights = Lights.of(lights)
        if not isinstance(lights, Lights):
            raise SceneError(f"expected a Lights or a list of lights, got {type(lights).__name__}",
                             key="Scene(lights)")
        if ambient is not None:
            lights.ambient = parse_arg(RGB(), ambient, "Scene", "ambient")
        self.lights = lights
        self.materials = {} if materials is None else materials
        self.textures = {} if textures is None else textures
        self.objects = [] if objects is None else objects
        self.data = {} if data is None else data
        self._unassigned = None
        mark_defaults(self, camera_given=frozenset() if auto_camera else None,
                      lights_given=not auto_lights)

    def add(self, mesh, material=None, transform=None, name=None):
        """Append an object: `mesh` a Mesh or a trimesh.Trimesh (its UVs, vertex colours and,
        with no material given, its texture image are used); `material` a Material (None:
        the trimesh texture if any, else the normal shader); `transform` a 4x4 affine matrix or a
        mapping {translate, rotate, scale}. Returns the new SceneObject. A trimesh.Scene, or a
        Trimesh with a PBRMaterial, is read as glTF (gltf_scene.trimesh_parts: one object per
        node geometry, the file's materials); for a trimesh.Scene it returns the list."""
        where = "Scene.add"
        name = f"object{len(self.objects)}" if name is None else \
            parse_arg(Text("a non-empty name"), name, where, "name")
        material = self._material_arg(material, where)
        model, spec = parse_transform(transform, where)
        image, source = None, "memory"
        if not isinstance(mesh, Mesh):
            from rasterizer.scene.gltf_scene import trimesh_parts
            got = trimesh_parts(mesh, material, (Material, NormalMap), name)
            if got is not None:
                objs = [self._append(n, m, model @ node, mat, "trimesh",
                                     spec if np.array_equal(node, np.eye(4)) else None)
                        for n, m, node, mat in got[0]]
                return objs[0] if got[1] else objs
            mesh, image = from_trimesh(mesh, name)
            source = "trimesh"
        try:
            mesh.validate()
        except SceneError as e:
            raise SceneError(e.message, key=f"{where}(mesh)") from None
        if material is None and image is not None:
            material = Material(color=Texture(image))
        return self._append(name, mesh, model, material, source, spec)

    @staticmethod
    def _material_arg(material, where):
        if material is None or isinstance(material, Material):
            return material
        if isinstance(material, dict):
            return Material(**material)
        raise SceneError(f"expected a Material, got {type(material).__name__}", key=f"{where}(material)")

    def _append(self, name, mesh, model, material, source, spec):
        i = len(self.objects)
        if material is None:
            if self._unassigned is None:
                self._unassigned = Material.unassigned()
            material = self._unassigned
        if material.name is None:
            material.name = f"{name}.material"
        _name_textures(material, f"objects[{i}].material")
        for problem in object_problems(name, mesh, material, f"{source} mesh"):
            raise SceneError(problem, key="Scene.add(material)")
        obj = SceneObject(name=name, mesh=mesh, model=model, material=material, source=source,
                          transform=spec)
        self.objects.append(obj)
        return obj

    def check(self):
        """The checks load_scene runs, for a scene built or changed by hand: render limits, the
        camera, each object's material against its mesh, and the resource budget."""
        from rasterizer.scene.budget import scene_budget
        for k, msg in self.render.problems():
            raise SceneError(msg, key=f"render.{k}")
        for k, msg in self.camera.problems():
            raise SceneError(msg, key=f"camera.{k}" if k else "camera")
        for i, o in enumerate(self.objects):
            for problem in object_problems(o.name, o.mesh, o.material, f"{o.source} mesh"):
                raise SceneError(problem, key=f"objects[{i}].material")

        def fail(path, message):
            raise SceneError(message, key="".join(f"[{p}]" if isinstance(p, int) else
                                                  ("." if i else "") + p for i, p in enumerate(path)))
        scene_budget(self).check(self.render.memory_limit, fail)
        return self

    def load_reports(self) -> list:
        """[(source, report)] of the meshes whose loading repaired or dropped something."""
        out, seen = [], set()
        for o in self.objects:
            if id(o.mesh) not in seen and o.mesh.load_report:
                seen.add(id(o.mesh))
                out.append((o.source, o.mesh.load_report))
        return out


def _name_textures(m: Material, prefix: str):
    """Unnamed textures get the names an inline texture has in a scene file."""
    if m.texture is not None and m.texture.name is None:
        m.texture.name = f"{prefix}.color"
    for k in m.map_features():
        t = getattr(m, k).texture
        if t.name is None:
            t.name = f"{prefix}.{k}.texture"


def object_problems(name, mesh, material, what) -> list:
    """Messages for a material the mesh cannot serve (vertex colours, UVs for maps)."""
    out = []
    if material.color_source == "vertex" and mesh.colors is None:
        out.append(f'object "{name}" uses color: vertex but its {what} has no vertex colours')
    feats = (["a color texture"] if material.color_source == "texture" else []) + \
        material.map_features()
    if feats and mesh.uvs is None:
        out.append(f'object "{name}" uses {", ".join(feats)} (material "{material.name}"), which '
                   f'need{"s" if len(feats) == 1 else ""} UVs, but its {what} has none: give the '
                   f'mesh UVs (OBJ "vt" lines, a glTF TEXCOORD_0, Mesh(uvs=...)) or a material '
                   f'without textures (color: an RGB)')
    return out

