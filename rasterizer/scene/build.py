"""load_scene: a scene file (or dict) -> the validated model, in an order that fails fast.

1. read and parse (yamlmap: size caps, safe YAML, alias caps, the line map);
2. apply --set overrides (overrides);
3. validate every section against its declarations (model, schema, TEXTURE_KEYS, PRIMITIVE_KEYS)
   and locate every file, mesh side files included (assets: one path policy); check_scene stops
   here (what a Dask client checks before sending a scene), Checked.load() goes on;
4. load mesh files (mesh_files.load_mesh, files checked again as they are read);
5. check the resource budget (budget), then build primitives; the Scene (assemble.finish).
Textures are decoded later, when the renderer first asks for their images.

Every error is a SceneError located by file, line and key path (yamlmap.Ctx).
"""
from __future__ import annotations

import copy
import os
from pathlib import Path

from rasterizer.assets.gltf import is_gltf
from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, is_pipe
from rasterizer.core.limits import DERIVATIVE_FILTERS
from rasterizer.core.keys import Bool, Choice, Invalid, Key, Text, kind_of, keys_of, show, suggest
from rasterizer.assets import mesh_files
from rasterizer.assets.meshes import PRIMITIVE_KEYS, PRIMITIVES, make_primitive, primitive_size
from rasterizer.assets.textures import PARAM_KEYS, TEXTURE_KEYS, Texture, not_an_image, oversized, texture_keys
from rasterizer.scene.asset_paths import AssetPolicy, asset_search_path
from rasterizer.scene.budget import Budget
from rasterizer.scene.assemble import finish, is_mesh_scene
from rasterizer.scene.gltf_scene import load_asset
from rasterizer.scene.model import (DISPLACEMENT_TRILINEAR, Bump, Camera, Displacement, Lights,
                                    Material, NormalMap, RenderSettings, Scene,
                                    SceneObject, object_problems,
                                    transform_matrix)
from rasterizer.scene.lights import LIGHT_CLASSES, light_problems
from rasterizer.scene.overrides import apply_override
from rasterizer.scene.schema import OBJECT_KEYS, TOP_KEYS, TRANSFORM_KEYS
from rasterizer.scene.yamlmap import Ctx, fmt_path, parse_yaml, read_scene_file

__all__ = ["load_scene", "check_scene", "check_data", "Checked", "DEFAULT_SCENE"]

DEFAULT_SCENE = Path(__file__).resolve().parent.parent / "data" / "default.yaml"


class _V:
    """Validation helpers bound to a context; every method raises SceneError at `path`."""

    def __init__(self, ctx: Ctx):
        self.ctx = ctx

    def fail(self, path, message):
        raise self.ctx.err(path, message)

    def parse(self, path, kind, value):
        try:
            return kind.parse(value)
        except Invalid as e:
            self.fail(tuple(path) + e.sub, e.message)

    def mapping(self, path, value, allowed, required=(), what="", hint=None):
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping{what}, got {kind_of(value)} {show(value)}")
        for k in value:
            if k not in allowed:
                extra = (hint(k) if hint else "") or suggest(k, allowed)
                self.fail(tuple(path) + (k,), f'unknown key "{k}"{extra}; '
                          f'allowed: {", ".join(str(a) for a in allowed)}')
        for k in required:
            if k not in value:
                self.fail(path, f'missing required key "{k}"{what}')
        return value

    def section(self, path, d, keys: dict, skip=(), what="", hint=None) -> dict:
        """Check the keys of mapping d against declarations {name: Key}; -> {name: parsed value}
        for the given keys (in declaration order) except those in `skip`."""
        d = self.mapping(path, d, tuple(keys), [k for k, kk in keys.items() if kk.required], what, hint)
        return {k: self.parse(tuple(path) + (k,), kk.kind, d[k])
                for k, kk in keys.items() if k in d and k not in skip}


def _color_texture_names(data: dict) -> set:
    """Names used as `color: <texture name>` anywhere (named and inline materials), from raw data."""
    mats = []
    m = data.get("materials")
    if isinstance(m, dict):
        mats += list(m.values())
    objs = data.get("objects")
    if isinstance(objs, list):
        mats += [o.get("material") for o in objs if isinstance(o, dict)]
    return {d["color"] for d in mats if isinstance(d, dict) and isinstance(d.get("color"), str)}


class _Builder:
    def __init__(self, ctx: Ctx, policy: AssetPolicy, data=None):
        self.ctx = ctx
        self.v = _V(ctx)
        self.policy = policy
        data = data if isinstance(data, dict) else {}
        tex = data.get("textures")
        self.texture_data = tex if isinstance(tex, dict) else {}   # raw: was srgb given explicitly?
        self.color_uses = _color_texture_names(data)                # named textures used as `color`
        self.paths: dict = {}                                       # id(texture/material) -> key path

    def object_plan(self, P, od, materials, textures, unassigned) -> tuple:
        """(P, name, source, model, transform spec, material) of objects[i] = od, validated and
        its file located; source: ("mesh" | "gltf", path) or ("primitive", type, params)."""
        v = self.v
        od = v.mapping(P, od, tuple(OBJECT_KEYS), what=" (an object)")
        name = v.parse(P + ("name",), OBJECT_KEYS["name"].kind, od["name"]) if "name" in od else f"object{P[1]}"
        has_mesh, has_prim = "mesh" in od, "primitive" in od
        if has_mesh == has_prim:
            if has_mesh:
                v.fail(P + ("primitive",), 'give either "mesh" (a file) or "primitive", not both')
            v.fail(P, f'object "{name}" needs exactly one of "mesh" (a file) or "primitive"')
        if has_mesh:
            path = self.resolve(P + ("mesh",), od["mesh"], "mesh")
            try:
                self.policy.check_side_files(path, mesh_files.side_files(path))
            except (SceneError, BadFile) as e:
                v.fail(P + ("mesh",), f'cannot use mesh "{path}": {e.message}')
            src = ("gltf" if is_gltf(path) else "mesh", path)
        else:
            src = ("primitive",) + self.primitive(P + ("primitive",), od["primitive"])
        model, spec = self.transform(P + ("transform",), od.get("transform"))
        mat = od.get("material")
        if mat is None and src[0] == "gltf":
            material = None                         # the file's materials, if it has any
        elif mat is None:
            material = unassigned
        elif isinstance(mat, str):
            if mat not in materials:
                defined = ", ".join(materials) if materials else "none"
                v.fail(P + ("material",), f'unknown material "{mat}"{suggest(mat, materials)}; '
                       f'defined materials: {defined}')
            material = materials[mat]
        else:
            material = self.material(P + ("material",), mat, f"{name}.material", textures)
        if material is not None and material.color_source == "vertex" and not has_mesh:
            v.fail(P + ("material",), f'object "{name}" uses color: vertex but primitive '
                   f'{src[1]} has no vertex colours')
        return P, name, src, model, spec, material

    def load_meshes(self, plans, unassigned) -> tuple:
        """(plans with a part index, each glTF file's parts expanded to ("part", path, mesh, k)
        objects; {path: loaded mesh or GltfAsset}; [(path, GltfAsset, the object's model)])."""
        v, check = self.v, self.policy.check_path
        cache: dict = {}
        expanded, assets = [], []
        for P, name, src, model, spec, material in plans:
            if src[0] == "primitive":
                expanded.append((P, name, src, model, spec, material, None))
                continue
            key = str(src[1])
            if key not in cache:
                try:
                    cache[key] = (load_asset(src[1], (Material, NormalMap), check)
                                  if src[0] == "gltf" else
                                  mesh_files.load_mesh(src[1], check_path=check))
                except SceneError as exc:
                    v.fail(P + ("mesh",), f'cannot use mesh "{src[1]}": {exc.message}')
            if src[0] == "gltf":
                try:
                    parts = cache[key].objects(material)
                except SceneError as exc:
                    v.fail(P + ("mesh",), f'cannot use mesh "{src[1]}": {exc.message}')
                assets.append((P, cache[key], model))
                for k, (pname, mesh, node, pmat) in enumerate(parts):
                    expanded.append((P, f"{name}/{pname}", ("part", src[1], mesh, k), model @ node,
                                     spec, unassigned if pmat is None else pmat, k))
                    for problem in object_problems(name, mesh, expanded[-1][5], f'mesh "{src[1]}"'):
                        v.fail(P + ("material",), problem)
                continue
            expanded.append((P, name, src, model, spec, material, None))
            for problem in object_problems(name, cache[key], material, f'mesh "{src[1]}"'):
                v.fail(P + ("material",), problem)
        return expanded, cache, assets

    def check_budget(self, render, lights, plans, cache):
        """The resource budget of the frame, shadow maps, meshes and textures (render.memory_limit)."""
        budget = Budget()
        budget.frame(("render", "samples"), render)
        budget.shadows(lights)
        for P, name, src, model, spec, material, part in plans:
            mpath = self.paths.get(id(material), P + ("material",))
            levels = material.displacement.subdivisions if material.displacement is not None and \
                material.displacement.mode == "geometry" else 0
            if src[0] in ("mesh", "part"):
                m = cache[str(src[1])] if src[0] == "mesh" else src[2]
                vc, fc, where = m.vertex_count, m.triangle_count, P + ("mesh",)
            else:
                (vc, fc), where = primitive_size(src[1], src[2]), P + ("primitive",)
            if levels:
                where = tuple(mpath) + ("displacement", "subdivisions")
            budget.mesh(where, vc, fc, material, f'object "{name}"')
            for tex in material.textures():
                tpath = self.paths.get(id(tex))
                budget.texture(tex, tpath if tpath is not None else mpath)
        budget.check(render.memory_limit, self.v.fail)

    def scene_object(self, plan, cache) -> SceneObject:
        P, name, src, model, spec, material, part = plan
        if src[0] == "part":
            obj = SceneObject(name=name, mesh=src[2], model=model, material=material,
                              source=str(src[1]), transform=spec)
            obj.gltf_part = (P[1], part)
            return obj
        if src[0] == "mesh":
            mesh, source, prim = cache[str(src[1])], str(src[1]), None
        else:
            try:
                mesh = make_primitive(src[1], **src[2])
            except ValueError as exc:
                self.v.fail(P + ("primitive",), str(exc))
            source, prim = f"primitive:{src[1]}", {"type": src[1], **src[2]}
            for problem in object_problems(name, mesh, material, f"primitive {src[1]}"):
                self.v.fail(P + ("material",), problem)
        return SceneObject(name=name, mesh=mesh, model=model, material=material,
                           source=source, primitive=prim, transform=spec)

    def resolve(self, path, value, kind) -> Path:
        value = self.v.parse(path, Text(f"a {kind} file path"), value)
        try:
            return self.policy.locate(value, kind)
        except SceneError as e:
            self.v.fail(path, e.message)

    # -- sections
    def render(self, d):
        P = ("render",)
        vals = self.v.section(P, d, keys_of(RenderSettings))
        r = RenderSettings(**vals)
        for k, msg in r.problems(tuple(vals)):
            self.v.fail(P + (k,), msg)
        return r

    def camera(self, d):
        P = ("camera",)
        vals = self.v.section(P, d, keys_of(Camera))
        c = Camera(**vals)
        for k, msg in c.problems(tuple(vals)):
            self.v.fail(P + (k,) if k else P, msg)
        return c

    def lights(self, d):
        P = ("lights",)
        keys = keys_of(Lights)
        lists = tuple(LIGHT_CLASSES)
        vals = self.v.section(P, d, keys, skip=lists)
        for name, cls in LIGHT_CLASSES.items():
            items = (d or {}).get(name)
            items = [] if items is None else items
            if not isinstance(items, list):
                self.v.fail(P + (name,), f"expected a list of {cls.what} lights, got "
                            f"{kind_of(items)} {show(items)}")
            vals[name] = [self.light(P + (name, i), item, cls) for i, item in enumerate(items)]
        return Lights(**vals)

    def light(self, path, d, cls):
        vals = self.v.section(path, d, keys_of(cls), skip=("shadow",))
        for k, msg in light_problems(cls, vals):
            self.v.fail(path + (k,), msg)
        sh = (d or {}).get("shadow")
        if sh is not None:
            sc = cls.shadow_type
            vals["shadow"] = sc(**self.v.section(path + ("shadow",), sh, keys_of(sc),
                                                 what=f" for {sc.what}"))
        return cls(**vals)

    def texture(self, path, d, name):
        v = self.v
        if not isinstance(d, dict):
            v.fail(path, f"expected a texture mapping, got {kind_of(d)} {show(d)}")
        ttype = v.parse(path + ("type",), TEXTURE_KEYS["type"].kind, d.get("type", "image"))
        allowed = texture_keys(ttype)

        def hint(k):
            others = [t for t in TEXTURE_KEYS["type"].kind.options
                      if k in texture_keys(t) and t != ttype]
            if not others:
                return ""
            return f' ("{k}" is for type {" / ".join(others)}, this texture is type {ttype})'

        v.mapping(path, d, allowed, required=("file",) if ttype == "image" else (),
                  what=f" for a texture of type {ttype}" if ttype == "image" else "", hint=hint)
        kw = {k: v.parse(path + (k,), TEXTURE_KEYS[k].kind, d[k])
              for k in ("filter", "wrap", "max_anisotropy") if k in d}
        if ttype == "image":
            file = self.resolve(path + ("file",), d["file"], "texture")
            why = not_an_image(file)
            if why is not None:
                v.fail(path + ("file",), f'texture "{file}" {why}; name an image file here')
            why = oversized(file)
            if why is not None:
                v.fail(path + ("file",), f'texture "{file}" {why}')
            srgb = v.parse(path + ("srgb",), Bool(), d["srgb"]) if "srgb" in d else None
            tex = Texture(name=name, type="image", path=file, srgb=srgb, **kw)
        else:
            params = {k: v.parse(path + (k,), TEXTURE_KEYS[k].kind, d[k])
                      for k in allowed if k in d and k in PARAM_KEYS}
            tex = Texture(name=name, type=ttype, params=params, srgb=False, **kw)
        self.paths[id(tex)] = path
        return tex

    def material(self, path, d, name, textures):
        v = self.v
        keys = keys_of(Material)
        parts = ("color", "normal_map", "bump", "displacement")
        vals = v.section(path, d, keys, skip=parts, what=" (material)")
        d = d or {}
        if "color" in d:
            c = d["color"]
            cp = path + ("color",)
            if c == "vertex":
                vals["color"] = "vertex"
            elif isinstance(c, str):
                if c not in textures:
                    defined = ", ".join(textures) if textures else "none"
                    v.fail(cp, f'unknown texture "{c}"{suggest(c, list(textures) + ["vertex"])}; color must '
                           f'be an RGB list, a number, "vertex", a texture name (defined: {defined}) '
                           f'or an inline texture mapping')
                vals["color"] = textures[c]
            elif isinstance(c, dict):
                vals["color"] = self.texture(cp, c, fmt_path(cp))
            else:
                vals["color"] = v.parse(cp, keys["color"].kind.rgb, c)
        for k, cls, what, use in (("normal_map", NormalMap, "a normal map", "normal map"),
                                  ("bump", Bump, "bump mapping", "height map"),
                                  ("displacement", Displacement, "displacement", "height map")):
            if d.get(k) is not None:
                vals[k] = self.part(path + (k,), d[k], cls, what, use, textures)
        if vals.get("bump") is not None and vals.get("displacement") is not None and \
                vals["displacement"].mode == "shading":
            v.fail(path + ("displacement", "mode"), "shading-mode displacement bends the normal "
                   "from its own height map, so it cannot be combined with bump; use one of "
                   "them, or mode: geometry")
        m = Material(name=name, **vals)
        self.paths[id(m)] = path
        return m

    # -- normal / bump / displacement maps (linear data)
    def part(self, path, d, cls, what, use, textures):
        v = self.v
        if isinstance(d, str):
            v.fail(path, f"expected a mapping for {what} like {{texture: {d}}}, got a string {show(d)}")
        vals = v.section(path, d, keys_of(cls), skip=("texture",), what=f" for {what}")
        if cls is Bump and vals.get("height_scale") is not None:
            given = [k for k in ("kh", "kn") if k in d]
            if given:
                v.fail(path + ("height_scale",), f'height_scale and {"/".join(given)} are mutually '
                       f'exclusive: give either height_scale (world units per unit of height) or the '
                       f'course parameters kh, kn')
        tex = self.map_texture(path + ("texture",), d["texture"], use, textures)
        if cls is Displacement and vals.get("mode", "geometry") == "geometry" and \
                tex.filter in DERIVATIVE_FILTERS:
            t = d["texture"]
            v.fail(("textures", t, "filter") if isinstance(t, str) else path + ("texture", "filter"),
                   DISPLACEMENT_TRILINEAR)
        return cls(texture=tex, **vals)

    def map_texture(self, path, value, use, textures):
        """The Texture for a normal/height map at `path` (a name or an inline mapping), linear."""
        v = self.v
        if isinstance(value, str):
            if value not in textures:
                defined = ", ".join(textures) if textures else "none"
                v.fail(path, f'unknown texture "{value}"{suggest(value, textures)}; expected a texture '
                       f'name (defined: {defined}) or an inline texture mapping')
            raw = self.texture_data.get(value)
            if isinstance(raw, dict) and raw.get("srgb") is True:
                v.fail(("textures", value, "srgb"), f'texture "{value}" is used as a {use} by '
                       f'{fmt_path(path)}; normal/height maps are linear data; set srgb: false')
            tex = textures[value]
            if tex.srgb:                        # srgb only defaulted: read the map as linear data
                if value in self.color_uses:    # also a colour texture: a separate linear object
                    lin = tex.linear()
                    self.paths[id(lin)] = self.paths.get(id(tex))
                    return lin
                tex.srgb = False
            return tex
        if isinstance(value, dict):
            tex = self.texture(path, value, fmt_path(path))
            if value.get("srgb") is True:
                v.fail(path + ("srgb",), f"this inline texture is used as a {use}; normal/height maps "
                       f"are linear data; set srgb: false")
            tex.srgb = False
            return tex
        v.fail(path, f"expected a texture name or an inline texture mapping, got {kind_of(value)} "
               f"{show(value)}")

    def named(self, key, d):
        if d is None:
            return {}
        if not isinstance(d, dict):
            self.v.fail((key,), f"expected a mapping of name: definition, got {kind_of(d)} {show(d)}")
        for name in d:
            if not isinstance(name, str) or not name.strip():
                self.v.fail((key, name), f"{key[:-1]} names must be non-empty strings, got {show(name)}")
        return d

    def primitive(self, path, d):
        v = self.v
        if not isinstance(d, dict):
            v.fail(path, f"expected a mapping like {{type: uv_sphere, radius: 1}}, got {kind_of(d)} "
                   f"{show(d)}")
        if "type" not in d:
            v.fail(path, f'missing required key "type" (one of {", ".join(PRIMITIVES)})')
        ptype = v.parse(path + ("type",), Choice(tuple(PRIMITIVES)), d["type"])
        keys = {"type": Key(Choice(tuple(PRIMITIVES)))} | PRIMITIVE_KEYS[ptype]
        return ptype, v.section(path, d, keys, skip=("type",), what=f" for primitive {ptype}")

    def transform(self, path, d):
        vals = self.v.section(path, d, TRANSFORM_KEYS)
        if "matrix" in vals and len(vals) > 1:
            self.v.fail(path + ("matrix",), "give either matrix or translate/rotate/scale, not both")
        return transform_matrix(vals), (vals or None)


def _read_source(source):
    """-> (data, lines, display file name or None, scene Path or None). A mesh file (.obj, .ply,
    .stl, .off, .npz, .gltf, .glb) is the scene {objects: [{mesh: the file}]}: a glTF file with its
    materials, cameras and lights (gltf_scene), any other with a camera framing it (_mesh_camera)."""
    if source is None:
        source = DEFAULT_SCENE
    if isinstance(source, dict):
        return copy.deepcopy(source), {}, None, None
    if isinstance(source, (str, os.PathLike)):
        if str(source) == "":
            raise SceneError('empty scene path ""; give a scene file (or no argument for the '
                             'built-in default scene)')
        if str(source) == "-":
            data, lines = parse_yaml(read_scene_file("-", "<stdin>"), "<stdin>")
            return data, lines, "<stdin>", None      # relative paths: the current folder
        path = Path(os.path.expanduser(str(source)))
        name = str(source)
        if is_mesh_scene(path):
            return {"objects": [{"name": path.stem, "mesh": path.name}]}, {}, name, path
        data, lines = parse_yaml(read_scene_file(path, name), name)
        if is_pipe(path):                   # <(gen): relative paths from the current folder
            return data, lines, name, None
        return data, lines, name, path
    raise TypeError(f"load_scene: source must be a path, a dict or None, got {type(source).__name__}")


def load_scene(source=None, *, overrides=(), assets=(), confine=False) -> Scene:
    """Load, override, validate and build a scene.

    source: a path (str/Path), a plain dict, or None for the built-in default scene.
    overrides: ``"key.path=value"`` strings (``objects[0].material.shininess=2``; value parsed as
    YAML; ``[N]`` indexes, ``[len]`` appends).  assets: extra asset search folders.  confine: refuse
    files outside the scene folder and the asset folders (see scene/asset_paths.py).
    Raises SceneError.
    """
    return check_scene(source, overrides=overrides, assets=assets, confine=confine).load()


def check_scene(source=None, *, overrides=(), assets=(), confine=False) -> "Checked":
    """Steps 1-3 of load_scene (read, parse, override, validate every section, locate every file
    and the mesh files' side files) without reading a mesh or building a primitive: what a
    client checks before it sends a scene elsewhere. -> Checked; its load() finishes the scene
    (steps 4-5: the same Scene, or the same errors, as load_scene)."""
    data, ctx, spath = _scene_data(source, overrides)
    return check_data(data, ctx, spath, assets, confine)


class Checked:
    """A validated scene whose files are located but not read: `data` (overrides applied),
    `path`, `ctx` (file name, line map, --set paths), `render` (its RenderSettings) and
    used_files(); load() reads the meshes, checks the budget and builds the Scene."""

    def __init__(self, b, data, ctx, spath, render, camera, lights, textures, materials, plans,
                 unassigned):
        self.data, self.ctx, self.path, self.render = data, ctx, spath, render
        self._b = b
        self._parts = (camera, lights, textures, materials, plans, unassigned)

    def object_materials(self) -> list:
        """The materials the scene's objects are drawn with (a glTF file's own ones excepted)."""
        return [m for *_, m in self._parts[4] if m is not None]

    def used_files(self) -> set:
        """Real paths of the mesh files and image textures the scene reads (not side files)."""
        camera, lights, textures, materials, plans, unassigned = self._parts
        used = {os.path.realpath(src[1]) for _, _, src, _, _, _ in plans if src[0] != "primitive"}
        mats = list(materials.values()) + self.object_materials()
        texs = list(textures.values()) + [t for m in mats for t in m.textures()]
        return used | {os.path.realpath(t.path) for t in texs
                       if t is not None and getattr(t, "path", None) is not None}

    def load(self) -> Scene:
        camera, lights, textures, materials, plans, unassigned = self._parts
        b = self._b
        # everything is valid and every file located: load the mesh files, check the resource
        # budget (before primitives are built and textures decoded), build the objects
        plans, cache, file_assets = b.load_meshes(plans, unassigned)
        b.check_budget(self.render, lights, plans, cache)
        objects = [b.scene_object(plan, cache) for plan in plans]
        return finish(b.v, self.data, self.path, self.render, camera, lights, materials,
                       textures, objects, file_assets)


def check_data(data, ctx, spath, assets=(), confine=False) -> Checked:
    """check_scene of scene data already read and overridden: `ctx` locates its errors, `spath`
    (or None) is the scene file relative paths start from."""
    policy = AssetPolicy(asset_search_path(spath.parent if spath is not None else None, assets), confine)
    b = _Builder(ctx, policy, data)
    v = b.v
    v.mapping((), data, tuple(TOP_KEYS))
    if "objects" not in data:
        v.fail((), 'missing required key "objects" (a list; may be empty)')

    render = b.render(data.get("render"))
    camera = b.camera(data.get("camera"))
    lights = b.lights(data.get("lights"))
    textures = {name: b.texture(("textures", name), d, name)
                for name, d in b.named("textures", data.get("textures")).items()}
    materials = {name: b.material(("materials", name), d, name, textures)
                 for name, d in b.named("materials", data.get("materials")).items()}
    objs = data.get("objects")
    if objs is None:
        objs = []
    if not isinstance(objs, list):
        v.fail(("objects",), f"expected a list of objects, got {kind_of(objs)} {show(objs)}")
    unassigned = Material.unassigned()
    plans = [b.object_plan(("objects", i), od, materials, textures, unassigned)
             for i, od in enumerate(objs)]
    return Checked(b, data, ctx, spath, render, camera, lights, textures, materials, plans,
                   unassigned)


def _scene_data(source, overrides) -> tuple:
    """(the scene's data with the overrides applied, its Ctx, its path or None)."""
    data, lines, fname, spath = _read_source(source)
    ctx = Ctx(fname, lines)
    if data is None:
        raise SceneError("the scene is empty; expected a mapping with at least an \"objects\" list",
                         file=fname)
    if not isinstance(data, dict):
        raise SceneError(f"expected a mapping at the top level (render, camera, lights, materials, "
                         f"textures, objects), got {kind_of(data)}", file=fname, line=1 if fname else None)
    if isinstance(overrides, str):
        overrides = [overrides]
    for o in overrides:
        apply_override(data, o, ctx)
    return data, ctx, spath
