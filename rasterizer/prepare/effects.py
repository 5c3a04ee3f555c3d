"""The effect set: exactly what a scene needs simulated, derived before any work starts.

Every stage and every kernel variant the renderer runs follows from this set; `raster info` and
`raster render --explain` print it, and the frame statistics carry it.
"""
from dataclasses import asdict, dataclass, field

from typing import NamedTuple

from rasterizer.core.limits import AOV_NAMES, DERIVATIVE_FILTERS, MIP_FILTERS, SHADERS  # noqa: F401
from rasterizer.scene.lights import LIGHT_TYPES, LIGHT_WHAT


class Shader(NamedTuple):
    """What a shader reads: its vertex attributes (a material's maps and colour source add
    theirs, material_effects), whether it has a colour source (color, texture or vertex
    colours) and whether it lights the surface (the light table, shadows, specular)."""
    reads: tuple
    coloured: bool
    lit: bool


SHADER_NEEDS = {
    "normal": Shader(("normal",), False, False),
    "color": Shader((), True, False),
    "depth": Shader((), False, False),
    "blinn_phong": Shader(("position", "normal"), True, True),
    "pbr": Shader(("position", "normal"), True, True),
}
assert tuple(SHADER_NEEDS) == SHADERS
_LIT = tuple(n for n, s in SHADER_NEEDS.items() if s.lit)     # shaders that light the surface


@dataclass
class MaterialEffects:
    name: str
    shader: str
    attributes: tuple
    color_source: str
    texture: str | None = None        # filter name when a texture is sampled
    wrap: str | None = None
    mipmaps: bool = False
    specular: bool = False
    lights: int = 0
    normal_map: str | None = None     # 'tangent' | 'object'
    bump: str | None = None           # 'course' (kh*kn) | 'scaled' (height_scale, world units)
    displacement: str | None = None   # 'geometry' | 'shading'
    tessellation: str | None = None   # e.g. 'uniform x3' | 'adaptive <=4px (max 6)'
    tangents: bool = False
    tangent_frame: str = "per_pixel"
    normal_map_filter: str | None = None   # filter of the normal map's texture
    height_filter: str | None = None      # filter the height map is sampled with
    alpha_mode: str = "opaque"            # 'opaque' | 'mask' | 'blend'
    alpha_texture: bool = False           # alpha from the colour texture's alpha channel too
    pbr_maps: tuple = ()                  # pbr: metallic_roughness, occlusion, emissive textures


@dataclass
class EffectSet:
    projection: str
    cull: str
    samples: int
    interpolation: str
    lights: int
    materials: list = field(default_factory=list)
    aovs: tuple = ()
    shading: str = "sample"           # 'sample' (supersampling) | 'pixel' (MSAA shading rate)
    light_types: dict = field(default_factory=dict)   # {'point': n, 'directional': n, 'spot': n}
    shadows: list = field(default_factory=list)       # one line per shadow pass (shadow_passes)
    transparency: str = "exact"       # render.transparency (used when a material blends)
    k_buffer: int = 4

    @property
    def blend(self) -> bool:
        """Some material is alpha_mode blend: the transparency pass runs (rasterizer.tiles.oit)."""
        return any(m.alpha_mode == "blend" for m in self.materials)

    @property
    def mask(self) -> bool:
        """Some material is alpha_mode mask: the alpha test runs after the opaque raster."""
        return any(m.alpha_mode == "mask" for m in self.materials)

    def transparency_pass(self) -> str | None:
        """The transparency pass and its method, or None when no material blends."""
        if not self.blend:
            return None
        return {"exact": "exact: every fragment in front of the opaque surface, sorted per sample",
                "k_buffer": f"k_buffer K={self.k_buffer}: the {self.k_buffer} nearest sorted, "
                            "the rest merged",
                "weighted": "weighted blended OIT (McGuire-Bavoil 2013, no sort)"}[
            self.transparency]

    @property
    def attributes(self) -> tuple:
        out = set()
        for m in self.materials:
            out.update(m.attributes)
        for a in self.aovs:
            if a in ("normal", "uv", "position"):
                out.add(a)
        return tuple(sorted(out))

    @property
    def resolve(self) -> bool:
        return self.samples > 1

    @property
    def textures(self) -> bool:
        """Any texture is sampled: colour textures, normal maps or height maps."""
        return bool(self.texture_uses)

    @property
    def texture_uses(self) -> dict:
        """{use: sorted filters} for the textures a frame samples: 'color', 'normal_map',
        'height' (bump and shading-mode displacement)."""
        uses: dict = {}
        for m in self.materials:
            for use, filt in (("color", m.texture), ("normal_map", m.normal_map_filter),
                              ("height", m.height_filter)):
                if filt:
                    uses.setdefault(use, set()).add(filt)
        return {k: sorted(v) for k, v in uses.items()}

    @property
    def mipmaps(self) -> bool:
        return any(m.mipmaps for m in self.materials)

    @property
    def tangents(self) -> bool:
        return any(m.tangents for m in self.materials)

    def stages(self) -> list:
        """The stages a frame runs, in order, with what each computes for this scene."""
        s = ["shadow_map[" + p + "]" for p in self.shadows]
        tess = sorted({m.tessellation for m in self.materials if m.tessellation})
        if tess:
            s.append("tessellate+displace[" + ",".join(tess) + "]")
        if self.tangents:
            s.append("tangents[" + ",".join(sorted({m.tangent_frame for m in self.materials
                                                    if m.tangents})) + "]")
        s += ["vertex", "clip+setup (clip pass only when a triangle crosses near/far/guard band)",
              "bin", "raster"]
        if self.mask:
            s.append("alpha_mask[samples under alpha_cutoff not covered]")
        rate = " (one sample per pixel and triangle)" if self.resolve and self.shading == "pixel" \
            else ""
        s.append(f"compact[visible samples per material{rate}]")
        if any(m.shader != "depth" for m in self.materials) or "normal" in self.aovs:
            s.append("interpolate[" + ",".join(self.attributes) + "]" if self.attributes
                     else "interpolate[]")
        if self.mipmaps:
            s.append("uv_derivatives[mip levels]")
        uses = self.texture_uses
        nm = sorted({m.normal_map for m in self.materials if m.normal_map})
        if nm:
            s.append("normal_map[" + ",".join(nm + uses.get("normal_map", [])) + "]")
        bump = sorted({m.bump for m in self.materials if m.bump})
        if bump:
            s.append("bump[" + ",".join(bump + uses.get("height", [])) + "]")
        if any(m.displacement == "shading" for m in self.materials):
            s.append("displace_shading_point[" + ",".join(uses.get("height", [])) + "]")
        pm = sorted({k for m in self.materials for k in m.pbr_maps})
        if pm:
            s.append("pbr_maps[" + ",".join(pm) + "]")
        if "color" in uses:
            s.append("texture[" + ",".join(uses["color"]) + (",mipmaps" if any(
                m.texture in MIP_FILTERS for m in self.materials) else "") + "]")
        if self.shadows:
            pcf = sorted({p.split("pcf ")[1].split(",")[0] for p in self.shadows})
            s.append("shadow_lookup[" + ",".join(f"pcf {p}" for p in pcf) + "]")
        lit = [f"{n} {t}" for t, n in self.light_types.items() if n]
        shade = "shade[" + ",".join(sorted({m.shader for m in self.materials})) + "]"
        if self.lights and (self.shadows or any(
                n for t, n in self.light_types.items() if not LIGHT_WHAT[t].table_free)):
            shade += "[lights: " + ", ".join(lit) + "]"
        s.append(shade)
        if self.blend:
            s.append("transparency[" + self.transparency_pass() + "]")
        if self.resolve:
            rate = "shaded per pixel" if self.shading == "pixel" else "shaded per sample"
            s.append(f"resolve[{self.samples} spp box, {rate}]")
        if self.aovs:
            s.append("aov[" + ",".join(self.aovs) + "]")
        return s

    def as_dict(self) -> dict:
        d = asdict(self)
        d["attributes"] = list(self.attributes)
        d["resolve"] = self.resolve
        d["textures"] = self.textures
        d["texture_uses"] = self.texture_uses
        d["mipmaps"] = self.mipmaps
        d["stages"] = self.stages()
        d["transparency_pass"] = self.transparency_pass()
        return d


def material_effects(mat, n_lights: int) -> MaterialEffects:
    sh = SHADER_NEEDS[mat.shader]
    attrs = list(sh.reads)
    texture = wrap = None
    mip = False
    if sh.coloured:
        if mat.color_source == "vertex":
            attrs.append("color")
        elif mat.color_source == "texture" and mat.texture is not None:
            attrs.append("uv")
            texture, wrap = mat.texture.filter, mat.texture.wrap
            mip = texture in DERIVATIVE_FILTERS
            if getattr(mat, "vertex_tint", False):
                attrs.append("color")
    specular = mat.shader == "blinn_phong" and n_lights > 0 and bool((mat.ks > 0).any())
    lit = "normal" in sh.reads                  # shaders that look at the normal
    pbr_maps = tuple(k for k in ("metallic_roughness", "occlusion", "emissive_texture")
                     if mat.shader == "pbr" and getattr(mat, k, None) is not None)
    if pbr_maps:
        attrs.append("uv")
        mip = mip or any(getattr(mat, k).filter in DERIVATIVE_FILTERS for k in pbr_maps)
    nmap = getattr(mat, "normal_map", None) if lit else None
    bump = getattr(mat, "bump", None) if lit else None
    disp = getattr(mat, "displacement", None)
    extra = {}
    if nmap is not None:
        extra["normal_map"] = nmap.space
        extra["normal_map_filter"] = nmap.texture.filter
        mip = mip or nmap.texture.filter in DERIVATIVE_FILTERS      # uv derivatives serve both maps
        attrs += ["uv", "normal"] + (["tangent"] if nmap.space == "tangent" else [])
    # height maps are sampled at (u, v), (u + 1/w, v), (u, v + 1/h) with their own filter, all
    # three taps in the same mip level (trilinear: from the uv derivatives, like colour textures)
    if bump is not None:
        extra["bump"] = "scaled" if bump.height_scale is not None else "course"
        extra["height_filter"] = bump.texture.filter
        mip = mip or bump.texture.filter in DERIVATIVE_FILTERS
        attrs += ["uv", "normal", "tangent"] + (["uvlen"] if bump.height_scale is not None else [])
    if disp is not None:
        extra["displacement"] = disp.mode
        if disp.mode == "shading":
            extra["height_filter"] = disp.texture.filter
            mip = mip or disp.texture.filter in DERIVATIVE_FILTERS
            attrs += ["uv", "normal", "tangent", "uvlen"] + (["position"] if mat.shader == "blinn_phong" else [])
        else:
            extra["tessellation"] = (f"adaptive <={disp.budget_px:g}px (max {disp.subdivisions})"
                                     if disp.budget_px else f"uniform x{disp.subdivisions}")
    if mat.alpha_mode != "opaque":
        extra["alpha_mode"] = mat.alpha_mode
        if sh.coloured and texture is not None and \
                _has_alpha(mat.texture):
            extra["alpha_texture"] = True
    if "tangent" in attrs:
        extra["tangents"] = True
        extra["tangent_frame"] = getattr(mat, "tangent_frame", "per_pixel")
    return MaterialEffects(
        name=mat.name, shader=mat.shader, attributes=tuple(sorted(set(attrs))),
        color_source=mat.color_source if sh.coloured else "none",
        texture=texture, wrap=wrap, mipmaps=mip, specular=specular,
        lights=n_lights if sh.lit else 0, pbr_maps=pbr_maps, **extra)


def _has_alpha(tex) -> bool:
    """Whether a colour texture has an alpha channel (4 channels once read)."""
    return tex.image().shape[2] == 4


def unique_materials(scene) -> list:
    """The scene's distinct materials (by identity) in order of first use by an object. The
    effect set's materials and the prepared scene's material plans both follow this order."""
    out, seen = [], set()
    for obj in scene.objects:
        if id(obj.material) not in seen:
            seen.add(id(obj.material))
            out.append(obj.material)
    return out


def shadow_passes(lights) -> list:
    """One description per shadowed light: type, maps x resolution², filter and biases."""
    return [l.shadow_pass(i) for i, l in enumerate(lights.all()) if l.shadow is not None]


def derive(scene, aovs=()) -> EffectSet:
    lights = scene.lights
    n_lights = len(lights.all())
    mats = [material_effects(m, n_lights) for m in unique_materials(scene)]
    lit = any(m.shader in _LIT for m in mats)
    return EffectSet(
        projection=scene.camera.type, cull=scene.render.cull, samples=scene.render.samples,
        interpolation=scene.render.interpolation,
        shading=scene.render.shading if scene.render.samples > 1 else "sample",
        lights=n_lights if lit else 0, materials=mats, aovs=tuple(aovs),
        light_types={c.what: len(getattr(lights, c.list_key)) for c in LIGHT_TYPES} if lit else {},
        shadows=shadow_passes(lights) if lit else [],
        transparency=scene.render.transparency, k_buffer=scene.render.k_buffer)
