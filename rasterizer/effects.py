"""The effect set: exactly what a scene needs simulated, derived before any work starts.

Every stage and every kernel variant the renderer runs follows from this set; `raster info` and
`raster render --explain` print it, and the frame statistics carry it.
"""
from dataclasses import asdict, dataclass, field

AOV_NAMES = ("depth", "normal", "triangle_id", "uv", "position")

_SHADER_ATTRS = {
    "normal": ("normal",),
    "depth": (),
    "color": (),
    "blinn_phong": ("position", "normal"),
}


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


@dataclass
class EffectSet:
    projection: str
    cull: str
    samples: int
    interpolation: str
    lights: int
    materials: list = field(default_factory=list)
    aovs: tuple = ()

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
        return any(m.texture for m in self.materials)

    @property
    def mipmaps(self) -> bool:
        return any(m.mipmaps for m in self.materials)

    def stages(self) -> list:
        s = ["vertex", "clip+setup (clip pass only when a triangle crosses near/far/guard band)",
             "bin", "raster"]
        if any(m.shader != "depth" for m in self.materials) or "normal" in self.aovs:
            s.append("interpolate[" + ",".join(self.attributes) + "]" if self.attributes
                     else "interpolate[]")
        s.append("shade[" + ",".join(sorted({m.shader for m in self.materials})) + "]")
        if self.textures:
            s.append("texture[" + ",".join(sorted({m.texture for m in self.materials if m.texture}))
                     + (",mipmaps" if self.mipmaps else "") + "]")
        if self.resolve:
            s.append(f"resolve[{self.samples} spp box]")
        if self.aovs:
            s.append("aov[" + ",".join(self.aovs) + "]")
        return s

    def as_dict(self) -> dict:
        d = asdict(self)
        d["attributes"] = list(self.attributes)
        d["resolve"] = self.resolve
        d["textures"] = self.textures
        d["mipmaps"] = self.mipmaps
        d["stages"] = self.stages()
        return d


def material_effects(mat, n_lights: int) -> MaterialEffects:
    attrs = list(_SHADER_ATTRS[mat.shader])
    texture = wrap = None
    mip = False
    if mat.shader in ("color", "blinn_phong"):
        if mat.color_source == "vertex":
            attrs.append("color")
        elif mat.color_source == "texture" and mat.texture is not None:
            attrs.append("uv")
            texture, wrap = mat.texture.filter, mat.texture.wrap
            mip = texture == "trilinear"
    specular = mat.shader == "blinn_phong" and n_lights > 0 and bool((mat.ks > 0).any())
    return MaterialEffects(
        name=mat.name, shader=mat.shader, attributes=tuple(sorted(set(attrs))),
        color_source=mat.color_source if mat.shader in ("color", "blinn_phong") else "none",
        texture=texture, wrap=wrap, mipmaps=mip, specular=specular,
        lights=n_lights if mat.shader == "blinn_phong" else 0)


def derive(scene, aovs=()) -> EffectSet:
    n_lights = len(scene.lights.points)
    mats = []
    seen = set()
    for obj in scene.objects:
        if id(obj.material) not in seen:
            seen.add(id(obj.material))
            mats.append(material_effects(obj.material, n_lights))
    return EffectSet(
        projection=scene.camera.type, cull=scene.render.cull, samples=scene.render.samples,
        interpolation=scene.render.interpolation,
        lights=n_lights if any(m.shader == "blinn_phong" for m in mats) else 0,
        materials=mats, aovs=tuple(aovs))
