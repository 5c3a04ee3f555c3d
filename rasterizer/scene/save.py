"""save_scene: write the model as a scene file that load_scene reads back to the same scene.

Every declared key is written (from the declarations, so a new key is saved without edits here).
What exists only in memory is written next to the YAML file, named ``<yaml stem>.<name>.<ext>``:
meshes as ``.npz`` (positions, faces, normals, uvs, colors: exact float32), uint8/uint16 texture
arrays as ``.png`` (the same bytes, so the same texels), float texture arrays as ``.npy``. Files
from disk are referenced, relative to the YAML's folder when inside it, else absolute. All files
are written to temporaries first and renamed only when every one is complete (the YAML last).

Touches: the model (read only) and the files it writes.
"""
from __future__ import annotations

import io
import os
import re
import tempfile
from pathlib import Path

import numpy as np
import yaml

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import keys_of, plain
from rasterizer.assets.textures import PARAM_KEYS, Texture
from rasterizer.scene.lights import LIGHT_CLASSES, PRIMARY
from rasterizer.scene.model import (Bump, Camera, Displacement, Lights, Material, NormalMap,
                                    RenderSettings)
from rasterizer.scene.model import Scene, transform_matrix
from rasterizer.scene.schema import TRANSFORM_KEYS

__all__ = ["save_scene", "scene_data"]


def _section(obj, cls, skip=()) -> dict:
    return {k: key.kind.plain(getattr(obj, k)) for k, key in keys_of(cls).items() if k not in skip}


class _Writer:
    def __init__(self, folder: Path, stem: str):
        self.folder, self.stem = folder, stem
        self.files: dict = {}                  # file name -> bytes
        self.names: dict = {}                  # id(object) -> file name

    def ref(self, path) -> str:
        p = Path(path).absolute()
        try:
            return p.relative_to(self.folder.absolute()).as_posix()
        except ValueError:
            return str(p)

    def add(self, obj, name: str, ext: str, data: bytes) -> str:
        if id(obj) in self.names:
            return self.names[id(obj)]
        base = f"{self.stem}.{re.sub(r'[^A-Za-z0-9_-]+', '_', name).strip('_') or 'data'}"
        fname, n = f"{base}{ext}", 1
        while fname in self.files:
            n += 1
            fname = f"{base}-{n}{ext}"
        self.files[fname] = data
        self.names[id(obj)] = fname
        return fname


def _npz(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **{k: v for k, v in arrays.items() if v is not None})   # stored, not compressed
    return buf.getvalue()


def _texture_spec(tex: Texture, w: _Writer, as_map: bool) -> dict:
    d: dict = {"type": tex.type}
    if tex.type == "image":
        if tex.array is not None:
            a = tex.array
            if a.dtype.kind == "u":
                import imageio.v3 as iio
                data = iio.imwrite("<bytes>", a[:, :, 0] if a.shape[2] == 1 else a, extension=".png")
                d["file"] = w.add(tex, tex.name or "texture", ".png", data)
            else:
                buf = io.BytesIO()
                np.save(buf, a)
                d["file"] = w.add(tex, tex.name or "texture", ".npy", buf.getvalue())
        elif tex.path is not None:
            d["file"] = w.ref(tex.path)
        else:
            raise SceneError(f"texture {tex.name!r} has neither a file nor an array", key="save_scene")
        if not as_map and (not tex.srgb or tex.srgb_given):
            d["srgb"] = tex.srgb
    else:
        d.update({k: plain(v) for k, v in tex.params.items() if k in PARAM_KEYS})
    d["filter"], d["wrap"] = tex.filter, tex.wrap
    if tex.filter == "anisotropic":
        d["max_anisotropy"] = tex.max_anisotropy
    return d


def _texture_ref(tex: Texture, scene: Scene, w: _Writer, as_map: bool):
    """A named texture's name (its linear copy counts as it), else an inline mapping."""
    for name, t in scene.textures.items():
        if t is tex or getattr(tex, "linear_of", None) is t:
            return name
    return _texture_spec(tex, w, as_map)


def _material_spec(m: Material, scene: Scene, w: _Writer) -> dict:
    d = _section(m, Material, skip=("color", "normal_map", "bump", "displacement"))
    if m.color_source == "vertex":
        d["color"] = "vertex"
    elif m.color_source == "texture":
        d["color"] = _texture_ref(m.texture, scene, w, as_map=False)
    else:
        d["color"] = m.color.tolist()
    for k, cls in (("normal_map", NormalMap), ("bump", Bump), ("displacement", Displacement)):
        part = getattr(m, k)
        if part is None:
            continue
        pd = {"texture": _texture_ref(part.texture, scene, w, as_map=True)}
        pd.update(_section(part, cls, skip=("texture",)))
        if cls is Bump:
            if part.height_scale is None:
                pd.pop("height_scale")
            else:
                pd.pop("kh"), pd.pop("kn")
        d[k] = pd
    if m.shader != "pbr":                 # pbr's keys only where they mean something
        for k in ("metallic", "roughness", "emissive"):
            d.pop(k, None)
    order = list(keys_of(Material))
    return {k: d[k] for k in order if k in d}


def _transform_spec(o):
    if o.transform is not None and np.array_equal(transform_matrix(o.transform), o.model):
        return {k: TRANSFORM_KEYS[k].kind.plain(v) for k, v in o.transform.items()}
    if np.array_equal(o.model, np.eye(4)):
        return None
    return {"matrix": np.asarray(o.model, dtype=np.float64).tolist()}


def _light_spec(light) -> dict:
    d = _section(light, type(light), skip=("shadow",))
    if light.shadow is not None:
        d["shadow"] = _section(light.shadow, type(light).shadow_type)
    return d


def _lights_spec(lights) -> dict:
    """ambient, points as before; the other types' lists only when there are some."""
    d = _section(lights, Lights, skip=tuple(LIGHT_CLASSES))
    for name in LIGHT_CLASSES:
        added = getattr(lights, "from_files", ())      # glTF lights / the default rig: made
        items = [x for x in getattr(lights, name) if not any(x is a for a in added)]  # again
        if items or name == PRIMARY.list_key:
            d[name] = [_light_spec(x) for x in items]
    return d


def scene_data(scene: Scene, folder, stem="scene") -> tuple[dict, dict]:
    """(the plain scene dict, {file name: bytes} to write beside it) for a file in `folder`."""
    w = _Writer(Path(folder), stem)
    from rasterizer.scene.defaults import camera_is_fitted, lights_are_default
    data: dict = {"render": _section(scene.render, RenderSettings)}
    cam = _section(scene.camera, Camera)
    if camera_is_fitted(scene) and scene.objects:    # left out: the loaded scene is fitted again
        cam = {k: v for k, v in cam.items() if k not in ("eye", "target")}
    data["camera"] = cam
    if not lights_are_default(scene):   # no lights key: the default rig again where it applies
        data["lights"] = _lights_spec(scene.lights)
    if scene.textures:
        data["textures"] = {}
        for name, t in scene.textures.items():
            if getattr(t, "linear_of", None) is not None:
                continue
            data["textures"][name] = _texture_spec(t, w, as_map=False)
    if scene.materials:
        data["materials"] = {name: _material_spec(m, scene, w) for name, m in scene.materials.items()}
    objects = []
    for o in scene.objects:
        od: dict = {"name": o.name}
        part = getattr(o, "gltf_part", None)
        if part is not None:            # one object of a glTF file's parts: the file, once
            if part[1] == 0:
                od = {"name": o.name.rsplit("/", 1)[0], "mesh": w.ref(o.source)}
                if o.transform is not None:
                    od["transform"] = {k: TRANSFORM_KEYS[k].kind.plain(v)
                                       for k, v in o.transform.items()}
                if o.material.gltf is None and not getattr(o.material, "is_unassigned", False):
                    named = [n for n, x in scene.materials.items() if x is o.material]
                    od["material"] = named[0] if named else _material_spec(o.material, scene, w)
                objects.append(od)
            continue
        if o.primitive is not None and o.source.startswith("primitive:"):
            od["primitive"] = plain(o.primitive)
        elif o.source not in ("memory", "trimesh") and Path(o.source).is_file():
            od["mesh"] = w.ref(o.source)
        else:
            m = o.mesh
            od["mesh"] = w.add(m, o.name, ".npz", _npz({"positions": m.positions, "faces": m.faces,
                                                       "normals": m.normals, "uvs": m.uvs,
                                                       "colors": m.colors}))
        t = _transform_spec(o)
        if t is not None:
            od["transform"] = t
        mat = o.material
        if not getattr(mat, "is_unassigned", False):
            named = [n for n, x in scene.materials.items() if x is mat]
            od["material"] = named[0] if named else _material_spec(mat, scene, w)
        objects.append(od)
    data["objects"] = objects
    return data, w.files


def save_scene(scene: Scene, path) -> Path:
    """Write `scene` as YAML to `path` (plus the files of in-memory meshes and textures beside it);
    load_scene(path) gives the same scene. Returns the path."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise SceneError(f"{path}: folder {folder} does not exist", key="save_scene")
    data, files = scene_data(scene, folder, path.stem)
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True, default_flow_style=None, width=100)
    pending = []
    try:
        for name, blob in list(files.items()) + [(path.name, text.encode("utf-8"))]:
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=folder)
            pending.append((tmp, folder / name))
            with os.fdopen(fd, "wb") as f:
                f.write(blob)
        mask = os.umask(0)
        os.umask(mask)
        for tmp, final in pending:               # data files first, the YAML last
            os.chmod(tmp, 0o666 & ~mask)
            os.replace(tmp, final)
        pending = []
    finally:
        for tmp, _ in pending:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return path
