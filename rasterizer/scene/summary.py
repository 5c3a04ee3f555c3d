"""scene_summary: a plain, JSON-serialisable description of a loaded scene (for ``raster info``).

The render and camera sections list every declared key (keys.keys_of), so a key added to the
model appears here without further edits. Reads the model only.
"""
from __future__ import annotations

import copy

from rasterizer.core.keys import keys_of
from rasterizer.assets.textures import Texture
from rasterizer.scene.lights import LIGHT_TYPES, PRIMARY
from rasterizer.scene.model import Camera, Displacement, Material, NormalMap, RenderSettings, Scene

__all__ = ["scene_summary"]


def _section(obj, cls) -> dict:
    return {k: key.kind.plain(getattr(obj, k)) for k, key in keys_of(cls).items()}


def _texture_info(t: Texture) -> dict:
    info = {"name": t.name, "type": t.type, "filter": t.filter, "wrap": t.wrap}
    if t.filter == "anisotropic":
        info["max_anisotropy"] = t.max_anisotropy
    if t.type == "image":
        info["file"] = str(t.path) if t.path is not None else None
        if t.array is not None:
            info["array"] = {"shape": list(t.array.shape), "dtype": str(t.array.dtype)}
        info["srgb"] = t.srgb
    else:
        info["params"] = copy.deepcopy(t.params)
    return info


def _part(p, cls) -> dict:
    d = _section(p, cls)
    d["texture"] = p.texture.name
    return d


def _material_info(m: Material) -> dict:
    info = {"name": m.name, "shader": m.shader, "color_source": m.color_source}
    if m.color_source == "constant":
        info["color"] = m.color.tolist()
    if m.texture is not None:
        info["texture"] = m.texture.name
    info.update(ka=m.ka.tolist() if m.ka is not None else "kd", ks=m.ks.tolist(),
                shininess=m.shininess)
    if m.normal_map is not None:
        info["normal_map"] = _part(m.normal_map, NormalMap)
    if m.bump is not None:
        b = m.bump
        info["bump"] = {"texture": b.texture.name}
        info["bump"].update({"height_scale": b.height_scale} if b.height_scale is not None
                            else {"kh": b.kh, "kn": b.kn})
    if m.displacement is not None:
        info["displacement"] = _part(m.displacement, Displacement)
    if m.map_features():
        info["tangent_frame"] = m.tangent_frame
    if m.alpha_mode != "opaque":
        info.update(alpha_mode=m.alpha_mode, opacity=m.opacity)
        if m.alpha_mode == "mask":
            info["alpha_cutoff"] = m.alpha_cutoff
        else:
            info["cast_shadows"] = m.cast_shadows
    if not m.double_sided:
        info["double_sided"] = False
    if m.shader == "pbr":
        info.update(metallic=m.metallic, roughness=m.roughness, emissive=m.emissive.tolist())
        for k in ("metallic_roughness", "occlusion", "emissive_texture"):
            if getattr(m, k) is not None:
                info[k] = getattr(m, k).name
    if m.gltf is not None:
        info["from_file"] = dict(m.gltf)
    return info


def _light_info(light) -> dict:
    d = {k: key.kind.plain(getattr(light, k)) for k, key in keys_of(type(light)).items()
         if k != "shadow"}
    if light.shadow is not None:
        d["shadow"] = _section(light.shadow, type(light).shadow_type)
    return d


def _lights_info(lights) -> dict:
    """ambient, count (point lights, as before), the point lights; each other type's list
    (LIGHT_TYPES: directional, spots, areas) and the shadowed count when there are any."""
    out = {"ambient": lights.ambient.tolist(), "count": len(lights.points)}
    for c in LIGHT_TYPES:
        items = getattr(lights, c.list_key)
        if items or c is PRIMARY:
            out[c.list_key] = [_light_info(p) for p in items]
    if lights.shadowed():
        out["shadowed"] = len(lights.shadowed())
    return out


def scene_summary(scene: Scene) -> dict:
    """Plain, JSON-serialisable description of a loaded scene (for ``raster info``): the camera
    and lights a render uses (a fitted camera, the default rig: "defaults" says which)."""
    from rasterizer.scene.defaults import resolve
    scene, notes = resolve(scene)
    objects = []
    for o in scene.objects:
        objects.append({
            "name": o.name, "source": o.source, "vertices": o.mesh.vertex_count,
            "triangles": o.mesh.triangle_count, "attributes": o.mesh.attributes(),
            "material": o.material.name, "shader": o.material.shader,
            "texture": o.material.texture.name if o.material.texture is not None else None,
        })
        if o.material.gltf is not None:       # the glTF file's own material (none was named)
            objects[-1]["material_from_file"] = o.material.gltf["file"]
        if o.mesh.load_report:
            objects[-1]["load_report"] = copy.deepcopy(o.mesh.load_report)
    materials = {m.name: m for m in scene.materials.values()}
    for o in scene.objects:
        materials.setdefault(o.material.name, o.material)
    textures = {t.name: t for t in scene.textures.values()}
    for m in materials.values():       # inline textures and linear copies of map textures too
        for t in m.textures():
            textures.setdefault(t.name, t)
    meshes = sorted({o.source for o in scene.objects})
    extra = {"default_light_rig": True} if getattr(scene.lights, "default_rig", False) else {}
    return {
        **extra,
        "file": str(scene.path) if scene.path is not None else None,
        "render": _section(scene.render, RenderSettings),
        "camera": _section(scene.camera, Camera),
        "lights": _lights_info(scene.lights),
        "meshes": meshes,
        "objects": objects,
        "materials": [_material_info(m) for m in materials.values()],
        "textures": [_texture_info(t) for t in textures.values()],
        "defaults": notes,
        "totals": {"objects": len(objects), "meshes": len(meshes),
                   "vertices": sum(o["vertices"] for o in objects),
                   "triangles": sum(o["triangles"] for o in objects)},
    }
