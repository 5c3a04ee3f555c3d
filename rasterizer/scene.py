"""Scene files (YAML, see SCENE.md): parse, apply --set overrides, validate, resolve assets, build.

    scene = load_scene("scenes/lights.yaml", overrides=["camera.fov=35"], assets=["~/assets"])

Loading is safe-YAML only.  The document is composed with yaml.SafeLoader so every key path has a
line number; all values are validated (types, ranges, enums, unknown keys with "did you mean")
and every file is located before any mesh is loaded.  Errors are SceneError with
``file:line: key.path: message``.  Pure Python/NumPy (no numba).
"""
from __future__ import annotations

import copy
import difflib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .errors import SceneError
from .geometry import up_parallel
from .mesh_files import load_mesh
from .meshes import PRIMITIVES, Mesh, make_primitive
from .textures import FILTERS, TEXTURE_TYPES, WRAPS, Texture

__all__ = [
    "RenderSettings", "Camera", "PointLight", "Lights", "Texture", "NormalMap", "Bump", "Displacement",
    "Material", "SceneObject", "Scene",
    "load_scene", "scene_summary", "model_matrix", "asset_search_path", "DEFAULT_SCENE",
    "SHADERS", "SAMPLE_COUNTS", "MAX_SAMPLES_TOTAL", "COVERAGE_MODES", "TILE_SIZES",
    "NORMAL_MAP_SPACES", "DISPLACEMENT_MODES", "TANGENT_FRAMES",
]

DEFAULT_SCENE = Path(__file__).resolve().parent / "data" / "default.yaml"
from .limits import (COVERAGE_MODES, DISPLACEMENT_MODES, MAX_SAMPLES_TOTAL, MAX_SIZE,  # noqa: E402
                     MAX_SUBDIVISIONS, NORMAL_MAP_SPACES, SAMPLE_COUNTS, SHADERS, TANGENT_FRAMES,
                     TILE_SIZES)


# ----------------------------------------------------------------------------- dataclasses

@dataclass
class RenderSettings:
    width: int = 640
    height: int = 480
    samples: int = 1
    background: np.ndarray = field(default_factory=lambda: np.zeros(3))
    output: str = "render.png"
    color_space: str = "srgb"
    exposure: float = 0.0
    cull: str = "none"
    interpolation: str = "perspective"
    coverage: str = "fixed8"                  # fixed8 | fixed4 | float (edge-function precision)
    precision: str = "float32"                # float32 (Numba kernels) | float64 (NumPy reference)
    shading: str = "sample"                   # sample (supersampling) | pixel (MSAA: once per
                                              # pixel and triangle, at its first covered sample)
    tile_size: int = 32                       # one of TILE_SIZES
    threads: int | None = None                # None = all cores


@dataclass
class Camera:
    type: str = "perspective"
    eye: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 10.0]))
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov: float = 45.0
    height: float = 2.0
    near: float = 0.1
    far: float = 50.0


@dataclass
class PointLight:
    position: np.ndarray
    intensity: np.ndarray


@dataclass
class Lights:
    ambient: np.ndarray = field(default_factory=lambda: np.zeros(3))
    points: list = field(default_factory=list)


@dataclass(eq=False)
class NormalMap:
    """A normal map; `texture` holds encoded normals rgb = n·0.5 + 0.5, read as linear data."""
    texture: Texture
    space: str = "tangent"                    # 'tangent' | 'object'
    strength: float = 1.0                     # >= 0, scales the decoded x and y
    flip_green: bool = False                  # True for DirectX-style maps (y down)


@dataclass(eq=False)
class Bump:
    """Bump mapping from a height map (one channel, or the luminance of RGB; linear data).
    Slopes: height_scale (world units per unit of height) if not None, else the course's kh, kn."""
    texture: Texture
    kh: float = 0.2
    kn: float = 0.1
    height_scale: float | None = None


@dataclass(eq=False)
class Displacement:
    """Displacement along the normal by scale·(h − midlevel) world units (h: height map value)."""
    texture: Texture
    scale: float = 0.05
    midlevel: float = 0.0
    mode: str = "geometry"                    # 'geometry' (tessellate, move vertices) | 'shading'
    subdivisions: int = 3                     # uniform levels 0..7; the maximum level if budget_px
    budget_px: float | None = None            # > 0: adaptive tessellation to this edge length


@dataclass(eq=False)
class Material:
    name: str = "default"
    shader: str = "normal"
    color_source: str = "constant"           # 'constant' | 'vertex' | 'texture'
    color: np.ndarray = field(default_factory=lambda: np.full(3, 0.8))
    texture: Texture | None = None
    ka: np.ndarray = field(default_factory=lambda: np.full(3, 0.005))
    ks: np.ndarray = field(default_factory=lambda: np.full(3, 0.7937))
    shininess: float = 150.0
    normal_map: NormalMap | None = None
    bump: Bump | None = None
    displacement: Displacement | None = None
    tangent_frame: str = "per_pixel"          # 'per_pixel' | 'per_vertex'

    def map_features(self) -> list[str]:
        """Names of the parts that need UVs and tangents: normal_map, bump, displacement."""
        return [k for k in ("normal_map", "bump", "displacement") if getattr(self, k) is not None]


@dataclass(eq=False)
class SceneObject:
    name: str
    mesh: Mesh
    model: np.ndarray                         # (4,4) float64, T·R·S
    material: Material
    source: str                               # mesh file path, or "primitive:<type>"


@dataclass(eq=False)
class Scene:
    path: Path | None
    render: RenderSettings
    camera: Camera
    lights: Lights
    materials: dict
    textures: dict
    objects: list
    data: dict                                # validated, override-applied plain dict


# ----------------------------------------------------------------------------- math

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


# ----------------------------------------------------------------------------- locations / errors

def _fmt(path) -> str:
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def _show(v) -> str:
    try:
        s = json.dumps(v, default=str, ensure_ascii=False)
    except (TypeError, ValueError):
        s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _kind(v) -> str:
    if v is None:
        return "nothing (null)"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, dict):
        return "a mapping"
    return type(v).__name__


def _suggest(word, choices) -> str:
    """' (did you mean "x"?)' for the closest choice (difflib, case-insensitive), or ''."""
    lower = {}
    for c in choices:
        lower.setdefault(str(c).lower(), str(c))
    m = difflib.get_close_matches(str(word).lower(), list(lower), n=1, cutoff=0.6)
    return f' (did you mean "{lower[m[0]]}"?)' if m and lower[m[0]] != str(word) else ""


class _Ctx:
    """Where things came from: file name, key-path → line, and paths set by --set overrides."""

    def __init__(self, file, lines):
        self.file = file
        self.lines = lines
        self.tags: dict = {}

    def err(self, path, message) -> SceneError:
        path = tuple(path)
        line = None
        for k in range(len(path), -1, -1):
            p = path[:k]
            if p in self.tags:
                return SceneError(f"{message} (from --set {self.tags[p]})", key=_fmt(path) or None)
            if p in self.lines:
                line = self.lines[p]
                break
        return SceneError(message, file=self.file, line=line, key=_fmt(path) or None)


# ----------------------------------------------------------------------------- YAML with lines

def _walk(node, path, lines, file, depth=0):
    if depth > 64:
        return
    if isinstance(node, yaml.MappingNode):
        seen = set()
        merged = []
        for knode, vnode in node.value:
            if knode.tag == "tag:yaml.org,2002:merge":
                merged.append(vnode)
                continue
            key = knode.value if isinstance(knode, yaml.ScalarNode) else None
            if key is None:
                continue
            key = _scalar_key(knode)
            if key in seen:
                raise SceneError(f'duplicate key "{key}"', file=file, line=knode.start_mark.line + 1,
                                 key=_fmt(path + (key,)))
            seen.add(key)
            lines[path + (key,)] = knode.start_mark.line + 1
            _walk(vnode, path + (key,), lines, file, depth + 1)
        for vnode in merged:
            for m in (vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]):
                if isinstance(m, yaml.MappingNode):
                    sub: dict = {}
                    _walk(m, path, sub, file, depth + 1)
                    for k, v in sub.items():
                        lines.setdefault(k, v)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            _walk(item, path + (i,), lines, file, depth + 1)


def _scalar_key(knode):
    """The constructed Python value of a scalar key node (so `1:` gives 1, like safe_load)."""
    try:
        return yaml.safe_load(yaml.serialize(knode))
    except yaml.YAMLError:
        return knode.value


def _parse_yaml(text: str, file: str):
    try:
        # libyaml's C loader when PyYAML has it (same safe constructors and marks, ~10x faster)
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)(text)
        try:
            node = loader.get_single_node()
            lines: dict = {}
            if node is not None:
                _walk(node, (), lines, file)
                data = loader.construct_document(node)
            else:
                data = None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = " ".join(str(x) for x in (exc.context, exc.problem) if x)
        raise SceneError(f"invalid YAML: {what or exc}", file=file,
                         line=None if mark is None else mark.line + 1) from None
    except yaml.YAMLError as exc:
        raise SceneError(f"invalid YAML: {exc}", file=file) from None
    return data, lines


# ----------------------------------------------------------------------------- overrides

_TOKEN = re.compile(r"\[(\d+)\]|\.?([^.\[\]]+)")


def _parse_override_path(text: str, path_text: str):
    tokens = []
    pos = 0
    while pos < len(path_text):
        m = _TOKEN.match(path_text, pos)
        if not m or (m.group(2) is not None and pos == 0 and path_text[0] == "."):
            raise SceneError(f'bad --set override "{text}": cannot parse the key path at '
                             f'"{path_text[pos:]}" (expected e.g. objects[0].material.shininess=2)')
        if m.group(2) is not None and pos > 0 and path_text[pos] != "." and path_text[pos - 1] != "]":
            raise SceneError(f'bad --set override "{text}": cannot parse the key path')
        tokens.append(int(m.group(1)) if m.group(1) is not None else m.group(2).strip())
        pos = m.end()
    if not tokens or not isinstance(tokens[0], str):
        raise SceneError(f'bad --set override "{text}": the key path must start with a key name')
    return tokens


def _apply_override(data: dict, text: str, ctx: _Ctx):
    if not isinstance(text, str) or "=" not in text:
        raise SceneError(f'bad --set override {_show(text)}: expected key.path=value '
                         f'(e.g. camera.fov=35)')
    path_text, value_text = text.split("=", 1)
    tokens = _parse_override_path(text, path_text.strip())
    try:
        value = yaml.safe_load(value_text) if value_text.strip() else None
    except yaml.YAMLError as exc:
        raise SceneError(f'bad --set override "{text}": cannot parse the value: '
                         f'{getattr(exc, "problem", None) or exc}', key=_fmt(tokens)) from None
    cur = data
    done: list = []
    created: list = []
    for n, tok in enumerate(tokens):
        last = n == len(tokens) - 1
        here = _fmt(done) or "the scene"
        if isinstance(tok, str):
            if not isinstance(cur, dict):
                raise SceneError(f'bad --set override "{text}": {here} is {_kind(cur)}, not a mapping, '
                                 f'so it has no key "{tok}"', key=_fmt(tokens))
            if last:
                cur[tok] = value
            elif not isinstance(cur.get(tok), (dict, list)):
                if tok in cur and cur[tok] is not None:
                    raise SceneError(f'bad --set override "{text}": {_fmt(done + [tok])} is '
                                     f'{_kind(cur[tok])}, not a mapping or list', key=_fmt(tokens))
                cur[tok] = [] if isinstance(tokens[n + 1], int) else {}
                created.append(tuple(done + [tok]))
        else:
            if not isinstance(cur, list):
                raise SceneError(f'bad --set override "{text}": {here} is {_kind(cur)}, not a list, '
                                 f'so it has no item [{tok}]', key=_fmt(tokens))
            if tok > len(cur):
                raise SceneError(f'bad --set override "{text}": index [{tok}] is out of range '
                                 f'({here} has {len(cur)} item{"s" if len(cur) != 1 else ""}; '
                                 f'[{len(cur)}] appends)', key=_fmt(tokens))
            if tok == len(cur):
                cur.append(None)
            if last:
                cur[tok] = value
            elif not isinstance(cur[tok], (dict, list)):
                cur[tok] = [] if isinstance(tokens[n + 1], int) else {}
                created.append(tuple(done + [tok]))
        done.append(tok)
        if not last:
            cur = cur[tok]
    key = tuple(tokens)
    for p in [p for p in ctx.lines if p[:len(key)] == key]:
        del ctx.lines[p]
    for p in [p for p in ctx.tags if p[:len(key)] == key]:
        del ctx.tags[p]
    ctx.tags[key] = text
    for c in created:                 # containers this override had to create
        ctx.tags.setdefault(c, text)


# ----------------------------------------------------------------------------- value checkers

class _V:
    """Validation helpers bound to a context; every method raises SceneError at `path`."""

    def __init__(self, ctx: _Ctx):
        self.ctx = ctx

    def fail(self, path, message):
        raise self.ctx.err(path, message)

    def mapping(self, path, value, allowed, required=(), what="", hint=None):
        if value is None:
            value = {}
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping{what}, got {_kind(value)} {_show(value)}")
        for k in value:
            if k not in allowed:
                extra = hint(k) if hint else ""
                extra = extra or _suggest(k, allowed)
                self.fail(tuple(path) + (k,), f'unknown key "{k}"{extra}; '
                          f'allowed: {", ".join(str(a) for a in allowed)}')
        for k in required:
            if k not in value:
                self.fail(path, f'missing required key "{k}"{what}')
        return value

    def number(self, path, v, lo=None, hi=None, lo_open=False, hi_open=False):
        cond = []
        if lo is not None:
            cond.append(f"{'>' if lo_open else '>='} {lo:g}")
        if hi is not None:
            cond.append(f"{'<' if hi_open else '<='} {hi:g}")
        desc = "a number" + (" " + " and ".join(cond) if cond else "")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            hint = ""
            if isinstance(v, str):
                try:
                    float(v)
                    hint = " (YAML reads this as text; write e.g. 1.0e+3 instead of 1e3)"
                except ValueError:
                    pass
            self.fail(path, f"expected {desc}, got {_show(v)}{hint}")
        f = float(v)
        if not math.isfinite(f):
            self.fail(path, f"expected {desc}, got {_show(v)}")
        if lo is not None and (f < lo or (lo_open and f == lo)):
            self.fail(path, f"expected {desc}, got {_show(v)}")
        if hi is not None and (f > hi or (hi_open and f == hi)):
            self.fail(path, f"expected {desc}, got {_show(v)}")
        return f

    def integer(self, path, v, lo, hi):
        if isinstance(v, bool) or not isinstance(v, int) or not (lo <= v <= hi):
            self.fail(path, f"expected an integer {lo}..{hi}, got {_show(v)}")
        return int(v)

    def boolean(self, path, v):
        if not isinstance(v, bool):
            self.fail(path, f"expected true or false, got {_show(v)}")
        return v

    def string(self, path, v, what="a string"):
        if not isinstance(v, str) or not v.strip():
            self.fail(path, f"expected {what}, got {_show(v)}")
        return v

    def choice(self, path, v, allowed):
        if v not in allowed or isinstance(v, bool):
            shown = ", ".join(str(a) for a in allowed)
            hint = _suggest(v, allowed) if isinstance(v, str) else ""     # no "did you mean 8" for 48
            self.fail(path, f"expected one of {shown}, got {_show(v)}{hint}")
        return v

    def vec3(self, path, v, what="3 numbers [x, y, z]"):
        if not isinstance(v, list) or len(v) != 3 or any(
                isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v):
            self.fail(path, f"expected {what}, got {_show(v)}")
        return np.array(v, dtype=np.float64)

    def rgb(self, path, v, what="a number >= 0 or a list of 3 numbers >= 0 (RGB)"):
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v] * 3
        if not isinstance(v, list) or len(v) != 3 or any(
                isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0
                for x in v):
            self.fail(path, f"expected {what}, got {_show(v)}")
        return np.array(v, dtype=np.float64)


# ----------------------------------------------------------------------------- schema

RENDER_KEYS = ("width", "height", "samples", "background", "output", "color_space", "exposure", "cull",
               "interpolation", "coverage", "precision", "shading", "tile_size", "threads")
CAMERA_KEYS = ("type", "eye", "target", "up", "fov", "height", "near", "far")
LIGHTS_KEYS = ("ambient", "points")
POINT_KEYS = ("position", "intensity")
MATERIAL_KEYS = ("shader", "color", "ka", "ks", "shininess", "normal_map", "bump", "displacement",
                 "tangent_frame")
NORMAL_MAP_KEYS = ("texture", "space", "strength", "flip_green")
BUMP_KEYS = ("texture", "kh", "kn", "height_scale")
DISPLACEMENT_KEYS = ("texture", "scale", "midlevel", "mode", "subdivisions", "budget_px")
OBJECT_KEYS = ("name", "mesh", "primitive", "transform", "material")
TRANSFORM_KEYS = ("translate", "rotate", "scale")
TOP_KEYS = ("render", "camera", "lights", "materials", "textures", "objects")
TEXTURE_KEYS = {
    "image": ("type", "file", "srgb", "filter", "wrap"),
    "checker": ("type", "size", "scale", "colors", "filter", "wrap"),
    "grid": ("type", "size", "scale", "colors", "line_width", "filter", "wrap"),
    "noise": ("type", "size", "scale", "colors", "seed", "octaves", "filter", "wrap"),
    "bricks_normal": ("type", "size", "scale", "mortar", "filter", "wrap"),
    "waves": ("type", "size", "scale", "axis", "filter", "wrap"),
}
_TEX_SCALE = {"bricks_normal": 4.0}
_TEX_COLORS = {"checker": [[0.9, 0.9, 0.9], [0.1, 0.1, 0.1]], "grid": [[0.9, 0.9, 0.9], [0.1, 0.1, 0.1]],
               "noise": [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]}


def asset_search_path(scene_dir=None, assets=()) -> list[Path]:
    """Directories searched for relative asset paths, in order: the scene file's folder (or the
    current directory for scenes given as dicts), each of `assets`, then each entry of RASTER_ASSETS
    (os.pathsep-separated).  Duplicates are dropped."""
    dirs = [Path(scene_dir) if scene_dir is not None else Path.cwd()]
    dirs += [Path(os.path.expanduser(str(a))) for a in assets]
    env = os.environ.get("RASTER_ASSETS", "")
    dirs += [Path(os.path.expanduser(p)) for p in env.split(os.pathsep) if p.strip()]
    out, seen = [], set()
    for d in dirs:
        key = str(d.absolute())
        if key not in seen:
            seen.add(key)
            out.append(d.absolute())
    return out


class _Builder:
    def __init__(self, ctx: _Ctx, search: list[Path], data=None):
        self.ctx = ctx
        self.v = _V(ctx)
        self.search = search
        data = data if isinstance(data, dict) else {}
        tex = data.get("textures")
        self.texture_data = tex if isinstance(tex, dict) else {}   # raw: was srgb given explicitly?
        self.color_uses = _color_texture_names(data)                # named textures used as `color`
        self.linear: dict = {}                                      # name -> linear copy for map use

    # -- files
    def resolve(self, path, value, kind):
        value = self.v.string(path, value, f"a {kind} file path")
        p = Path(os.path.expanduser(value))
        if p.is_absolute():
            if p.is_file():
                return p
            if p.is_dir():
                self.v.fail(path, f'"{value}" is a directory, expected a {kind} file')
            self.v.fail(path, f'{kind} file not found: "{value}"')
        tried = [d / p for d in self.search]
        for cand in tried:
            if cand.is_file():
                return cand
        dirs = [t for t in tried if t.is_dir()]
        if dirs:
            self.v.fail(path, f'"{value}" is a directory ({dirs[0]}), expected a {kind} file')
        self.v.fail(path, f'{kind} file not found: "{value}"; looked in: '
                    + ", ".join(str(t) for t in tried)
                    + " (add a folder with --assets or RASTER_ASSETS)")

    # -- sections
    def render(self, d):
        P = ("render",)
        v = self.v
        d = v.mapping(P, d, RENDER_KEYS)
        r = RenderSettings()
        if "width" in d:
            r.width = v.integer(P + ("width",), d["width"], 1, MAX_SIZE)
        if "height" in d:
            r.height = v.integer(P + ("height",), d["height"], 1, MAX_SIZE)
        if "samples" in d:
            r.samples = v.choice(P + ("samples",), d["samples"], SAMPLE_COUNTS)
        if "background" in d:
            r.background = v.rgb(P + ("background",), d["background"])
        if "output" in d:
            r.output = v.string(P + ("output",), d["output"], "an output file path")
        if "color_space" in d:
            r.color_space = v.choice(P + ("color_space",), d["color_space"], ("srgb", "linear"))
        if "exposure" in d:
            r.exposure = v.number(P + ("exposure",), d["exposure"], -64, 64)
        if "cull" in d:
            r.cull = v.choice(P + ("cull",), d["cull"], ("none", "back", "front"))
        if "interpolation" in d:
            r.interpolation = v.choice(P + ("interpolation",), d["interpolation"], ("perspective", "affine"))
        if "coverage" in d:
            r.coverage = v.choice(P + ("coverage",), d["coverage"], COVERAGE_MODES)
        if "precision" in d:
            r.precision = v.choice(P + ("precision",), d["precision"], ("float32", "float64"))
        if "shading" in d:
            r.shading = v.choice(P + ("shading",), d["shading"], ("sample", "pixel"))
        if "tile_size" in d:
            t = d["tile_size"]
            if isinstance(t, float) and t.is_integer():
                t = int(t)
            r.tile_size = int(v.choice(P + ("tile_size",), t, TILE_SIZES))
        if d.get("threads") is not None:
            t = d["threads"]
            if isinstance(t, bool) or not isinstance(t, int) or t < 1:
                v.fail(P + ("threads",), f"expected an integer >= 1 or null (all cores), got {_show(t)}")
            r.threads = int(t)
        total = r.width * r.height * r.samples
        if total > MAX_SAMPLES_TOTAL:
            key = "samples" if "samples" in d else ("width" if "width" in d else "height")
            v.fail(P + (key,), f"width*height*samples = {r.width}*{r.height}*{r.samples} = {total} "
                   f"exceeds the memory guard of 2**28 = {MAX_SAMPLES_TOTAL} samples; "
                   f"lower the resolution or the sample count")
        return r

    def camera(self, d):
        P = ("camera",)
        v = self.v
        d = v.mapping(P, d, CAMERA_KEYS)
        c = Camera()
        if "type" in d:
            c.type = v.choice(P + ("type",), d["type"], ("perspective", "orthographic"))
        for k in ("eye", "target", "up"):
            if k in d:
                setattr(c, k, v.vec3(P + (k,), d[k]))
        if "fov" in d:
            c.fov = v.number(P + ("fov",), d["fov"], 0, 180, lo_open=True, hi_open=True)
        if "height" in d:
            c.height = v.number(P + ("height",), d["height"], 0, lo_open=True)
        if "near" in d:
            c.near = v.number(P + ("near",), d["near"], 0, lo_open=True)
        if "far" in d:
            c.far = v.number(P + ("far",), d["far"])
        if not c.far > c.near:
            v.fail(P + ("far",) if "far" in d else P + ("near",),
                   f"expected far > near, got near = {c.near:g}, far = {c.far:g}")
        fwd = c.target - c.eye
        if np.linalg.norm(fwd) == 0:
            v.fail(P + ("target",) if "target" in d else P + ("eye",),
                   f"target equals eye {_show(c.eye.tolist())}: no view direction")
        if up_parallel(fwd, c.up):
            v.fail(P + ("up",) if "up" in d else P, "up is zero or parallel to the view direction "
                   f"(target − eye = {_show(fwd.tolist())})")
        return c

    def lights(self, d):
        P = ("lights",)
        v = self.v
        d = v.mapping(P, d, LIGHTS_KEYS)
        out = Lights()
        if "ambient" in d:
            out.ambient = v.rgb(P + ("ambient",), d["ambient"])
        pts = d.get("points")
        if pts is None:
            pts = []
        if not isinstance(pts, list):
            v.fail(P + ("points",), f"expected a list of point lights, got {_kind(pts)} {_show(pts)}")
        for i, pl in enumerate(pts):
            q = P + ("points", i)
            pl = v.mapping(q, pl, POINT_KEYS, required=("position",))
            out.points.append(PointLight(v.vec3(q + ("position",), pl["position"]),
                                         v.rgb(q + ("intensity",), pl.get("intensity", 1.0))))
        return out

    def texture(self, path, d, name):
        v = self.v
        if not isinstance(d, dict):
            v.fail(path, f"expected a texture mapping, got {_kind(d)} {_show(d)}")
        ttype = d.get("type", "image")
        ttype = v.choice(path + ("type",), ttype, TEXTURE_TYPES)
        allowed = TEXTURE_KEYS[ttype]

        def hint(k):
            others = [t for t, keys in TEXTURE_KEYS.items() if k in keys and t != ttype]
            return f' ("{k}" is for type {" / ".join(others)}, this texture is type {ttype})' if others else ""

        v.mapping(path, d, allowed, required=("file",) if ttype == "image" else (),
                  what=f" for a texture of type {ttype}" if ttype == "image" else "", hint=hint)
        tex = Texture(name=name, type=ttype)
        if "filter" in d:
            tex.filter = v.choice(path + ("filter",), d["filter"], FILTERS)
        if "wrap" in d:
            tex.wrap = v.choice(path + ("wrap",), d["wrap"], WRAPS)
        if ttype == "image":
            tex.path = self.resolve(path + ("file",), d["file"], "texture")
            if "srgb" in d:
                tex.srgb = v.boolean(path + ("srgb",), d["srgb"])
            return tex
        tex.srgb = False
        params: dict = {"size": 512, "scale": _TEX_SCALE.get(ttype, 8.0)}
        if ttype in _TEX_COLORS:
            params["colors"] = _TEX_COLORS[ttype]
        if "size" in d:
            s = d["size"]
            if isinstance(s, list) and len(s) == 2:
                params["size"] = [v.integer(path + ("size",), x, 1, MAX_SIZE) for x in s]
            elif isinstance(s, int) and not isinstance(s, bool):
                params["size"] = v.integer(path + ("size",), s, 1, MAX_SIZE)
            else:
                v.fail(path + ("size",), f"expected an integer 1..{MAX_SIZE} or [width, height], got {_show(s)}")
        if "scale" in d:
            params["scale"] = v.number(path + ("scale",), d["scale"], 0, 4096, lo_open=True)
        if "colors" in d:
            c = d["colors"]
            if not isinstance(c, list) or len(c) != 2:
                v.fail(path + ("colors",), f"expected a list of two colours [[r, g, b], [r, g, b]], got {_show(c)}")
            params["colors"] = [v.rgb(path + ("colors", i), x).tolist() for i, x in enumerate(c)]
        if "line_width" in d:
            params["line_width"] = v.number(path + ("line_width",), d["line_width"], 0, 1, lo_open=True)
        if "seed" in d:
            params["seed"] = v.integer(path + ("seed",), d["seed"], 0, 2 ** 32 - 1)
        if "octaves" in d:
            params["octaves"] = v.integer(path + ("octaves",), d["octaves"], 1, 16)
        if "mortar" in d:
            params["mortar"] = v.number(path + ("mortar",), d["mortar"], 0, 0.5, lo_open=True, hi_open=True)
        if ttype == "waves":
            params["axis"] = v.choice(path + ("axis",), d["axis"], ("u", "v")) if "axis" in d else "u"
        tex.params = params
        return tex

    def material(self, path, d, name, textures):
        v = self.v
        d = v.mapping(path, d, MATERIAL_KEYS, what=" (material)")
        m = Material(name=name, shader="blinn_phong")
        if "shader" in d:
            m.shader = v.choice(path + ("shader",), d["shader"], SHADERS)
        if "color" in d:
            c = d["color"]
            cp = path + ("color",)
            if c == "vertex":
                m.color_source = "vertex"
                m.color = np.ones(3)
            elif isinstance(c, str):
                if c not in textures:
                    defined = ", ".join(textures) if textures else "none"
                    v.fail(cp, f'unknown texture "{c}"{_suggest(c, list(textures) + ["vertex"])}; color must '
                           f'be an RGB list, a number, "vertex", a texture name (defined: {defined}) '
                           f'or an inline texture mapping')
                m.color_source = "texture"
                m.texture = textures[c]
                m.color = np.ones(3)
            elif isinstance(c, dict):
                m.color_source = "texture"
                m.texture = self.texture(cp, c, _fmt(cp))
                m.color = np.ones(3)
            else:
                m.color = v.rgb(cp, c, 'a number >= 0, a list of 3 numbers >= 0 (RGB), "vertex", '
                                   'a texture name or a texture mapping')
        if "ka" in d:
            m.ka = v.rgb(path + ("ka",), d["ka"])
        if "ks" in d:
            m.ks = v.rgb(path + ("ks",), d["ks"])
        if "shininess" in d:
            m.shininess = v.number(path + ("shininess",), d["shininess"], 0)
        if "tangent_frame" in d:
            m.tangent_frame = v.choice(path + ("tangent_frame",), d["tangent_frame"], TANGENT_FRAMES)
        if d.get("normal_map") is not None:
            m.normal_map = self.normal_map(path + ("normal_map",), d["normal_map"], textures)
        if d.get("bump") is not None:
            m.bump = self.bump(path + ("bump",), d["bump"], textures)
        if d.get("displacement") is not None:
            m.displacement = self.displacement(path + ("displacement",), d["displacement"], textures)
            if m.bump is not None and m.displacement.mode == "shading":
                v.fail(path + ("displacement", "mode"), "shading-mode displacement bends the normal "
                       "from its own height map, so it cannot be combined with bump; use one of "
                       "them, or mode: geometry")
        return m

    # -- normal / bump / displacement maps (linear data)
    def _part(self, path, d, keys, what):
        if isinstance(d, str):
            self.v.fail(path, f"expected a mapping for {what} like {{texture: {d}}}, got a string {_show(d)}")
        return self.v.mapping(path, d, keys, required=("texture",), what=f" for {what}")

    def map_texture(self, path, value, use, textures):
        """The Texture for a normal/height map at `path` (a name or an inline mapping), linear."""
        v = self.v
        if isinstance(value, str):
            if value not in textures:
                defined = ", ".join(textures) if textures else "none"
                v.fail(path, f'unknown texture "{value}"{_suggest(value, textures)}; expected a texture '
                       f'name (defined: {defined}) or an inline texture mapping')
            raw = self.texture_data.get(value)
            if isinstance(raw, dict) and raw.get("srgb") is True:
                v.fail(("textures", value, "srgb"), f'texture "{value}" is used as a {use} by {_fmt(path)}; '
                       f'normal/height maps are linear data; set srgb: false')
            tex = textures[value]
            if tex.srgb:                        # srgb only defaulted: read the map as linear data
                if value in self.color_uses:    # also a colour texture: a separate linear object
                    if value not in self.linear:
                        self.linear[value] = Texture(name=f"{value} (linear)", type=tex.type, path=tex.path,
                                                     params=copy.deepcopy(tex.params), srgb=False,
                                                     filter=tex.filter, wrap=tex.wrap)
                    return self.linear[value]
                tex.srgb = False
            return tex
        if isinstance(value, dict):
            tex = self.texture(path, value, _fmt(path))
            if value.get("srgb") is True:
                v.fail(path + ("srgb",), f"this inline texture is used as a {use}; normal/height maps are "
                       f"linear data; set srgb: false")
            tex.srgb = False
            return tex
        v.fail(path, f"expected a texture name or an inline texture mapping, got {_kind(value)} {_show(value)}")

    def normal_map(self, path, d, textures):
        v = self.v
        d = self._part(path, d, NORMAL_MAP_KEYS, "a normal map")
        nm = NormalMap(texture=self.map_texture(path + ("texture",), d["texture"], "normal map", textures))
        if "space" in d:
            nm.space = v.choice(path + ("space",), d["space"], NORMAL_MAP_SPACES)
        if "strength" in d:
            nm.strength = v.number(path + ("strength",), d["strength"], 0)
        if "flip_green" in d:
            nm.flip_green = v.boolean(path + ("flip_green",), d["flip_green"])
        return nm

    def bump(self, path, d, textures):
        v = self.v
        d = self._part(path, d, BUMP_KEYS, "bump mapping")
        b = Bump(texture=self.map_texture(path + ("texture",), d["texture"], "height map", textures))
        if d.get("height_scale") is not None:
            given = [k for k in ("kh", "kn") if k in d]
            if given:
                v.fail(path + ("height_scale",), f'height_scale and {"/".join(given)} are mutually exclusive: '
                       f'give either height_scale (world units per unit of height) or the course '
                       f'parameters kh, kn')
            b.height_scale = v.number(path + ("height_scale",), d["height_scale"])
        for k in ("kh", "kn"):
            if k in d:
                setattr(b, k, v.number(path + (k,), d[k]))
        return b

    def displacement(self, path, d, textures):
        v = self.v
        d = self._part(path, d, DISPLACEMENT_KEYS, "displacement")
        dp = Displacement(texture=self.map_texture(path + ("texture",), d["texture"], "height map", textures))
        if "scale" in d:
            dp.scale = v.number(path + ("scale",), d["scale"])
        if "midlevel" in d:
            dp.midlevel = v.number(path + ("midlevel",), d["midlevel"])
        if "mode" in d:
            dp.mode = v.choice(path + ("mode",), d["mode"], DISPLACEMENT_MODES)
        if "subdivisions" in d:
            dp.subdivisions = v.integer(path + ("subdivisions",), d["subdivisions"], 0, MAX_SUBDIVISIONS)
        if d.get("budget_px") is not None:
            bp = d["budget_px"]
            if isinstance(bp, bool) or not isinstance(bp, (int, float)) or not math.isfinite(bp) or bp <= 0:
                v.fail(path + ("budget_px",), f"expected a number > 0 (pixels) or null (uniform "
                       f"subdivision), got {_show(bp)}")
            dp.budget_px = float(bp)
        return dp

    def named(self, key, d):
        if d is None:
            return {}
        if not isinstance(d, dict):
            self.v.fail((key,), f"expected a mapping of name: definition, got {_kind(d)} {_show(d)}")
        for name in d:
            if not isinstance(name, str) or not name.strip():
                self.v.fail((key, name), f"{key[:-1]} names must be non-empty strings, got {_show(name)}")
        return d

    def primitive(self, path, d):
        v = self.v
        if not isinstance(d, dict):
            v.fail(path, f"expected a mapping like {{type: uv_sphere, radius: 1}}, got {_kind(d)} {_show(d)}")
        if "type" not in d:
            v.fail(path, f'missing required key "type" (one of {", ".join(PRIMITIVES)})')
        ptype = v.choice(path + ("type",), d["type"], tuple(PRIMITIVES))
        defaults = PRIMITIVES[ptype][1]
        v.mapping(path, d, ("type",) + tuple(defaults), what=f" for primitive {ptype}")
        params = {}
        for k, val in d.items():
            q = path + (k,)
            if k == "type":
                continue
            if k in ("radius", "major", "minor", "height"):
                params[k] = v.number(q, val, 0, lo_open=True)
            elif k == "size":
                if ptype == "plane" and isinstance(val, list):
                    if len(val) != 2:
                        v.fail(q, f"expected a number > 0 or [sx, sz], got {_show(val)}")
                    params[k] = [v.number(q, x, 0, lo_open=True) for x in val]
                else:
                    params[k] = v.number(q, val, 0, lo_open=True)
            elif k == "segments":
                params[k] = v.integer(q, val, 3, 4096)
            elif k == "rings":
                params[k] = v.integer(q, val, 3 if ptype == "torus" else 2, 4096)
            elif k == "subdivisions":
                params[k] = v.integer(q, val, 0, 7)
            elif k == "divisions":
                params[k] = v.integer(q, val, 1, 4096)
        return ptype, params

    def transform(self, path, d):
        v = self.v
        d = v.mapping(path, d, TRANSFORM_KEYS)
        t = v.vec3(path + ("translate",), d["translate"]) if "translate" in d else np.zeros(3)
        r = v.vec3(path + ("rotate",), d["rotate"], "3 angles in degrees [x, y, z]") if "rotate" in d else np.zeros(3)
        s = d.get("scale", 1.0)
        if isinstance(s, list):
            if len(s) != 3:
                v.fail(path + ("scale",), f"expected a number > 0 or 3 numbers > 0, got {_show(s)}")
            s = np.array([v.number(path + ("scale",), x, 0, lo_open=True) for x in s])
        else:
            s = v.number(path + ("scale",), s, 0, lo_open=True)
        return model_matrix(t, r, s)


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


def _read_source(source):
    """-> (data, lines, display file name or None, scene Path or None)."""
    if source is None:
        source = DEFAULT_SCENE
    if isinstance(source, dict):
        return copy.deepcopy(source), {}, None, None
    if isinstance(source, (str, os.PathLike)):
        if str(source) == "":
            raise SceneError('empty scene path ""; give a scene file (or no argument for the '
                             'built-in default scene)')
        path = Path(os.path.expanduser(str(source)))
        name = str(source)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SceneError("scene file not found", file=name) from None
        except IsADirectoryError:
            raise SceneError("is a directory, not a scene file", file=name) from None
        except UnicodeDecodeError as exc:
            raise SceneError(f"scene file is not UTF-8 text ({exc.reason})", file=name) from None
        except OSError as exc:
            raise SceneError(f"cannot read scene file: {exc.strerror or exc}", file=name) from None
        data, lines = _parse_yaml(text, name)
        return data, lines, name, path
    raise TypeError(f"load_scene: source must be a path, a dict or None, got {type(source).__name__}")


def load_scene(source=None, *, overrides=(), assets=()) -> Scene:
    """Load, override, validate and build a scene (see SCENE.md).

    source: a path (str/Path), a plain dict, or None for the built-in default scene.
    overrides: ``"key.path=value"`` strings (``objects[0].material.shininess=2``; value parsed with
    yaml.safe_load; ``[N]`` with N = current length appends).  assets: extra asset search folders.
    Raises SceneError.
    """
    data, lines, fname, spath = _read_source(source)
    ctx = _Ctx(fname, lines)
    if data is None:
        raise SceneError("the scene is empty; expected a mapping with at least an \"objects\" list",
                         file=fname)
    if not isinstance(data, dict):
        raise SceneError(f"expected a mapping at the top level (render, camera, lights, materials, "
                         f"textures, objects), got {_kind(data)}", file=fname, line=1 if fname else None)
    if isinstance(overrides, str):
        overrides = [overrides]
    for o in overrides:
        _apply_override(data, o, ctx)

    search = asset_search_path(spath.parent if spath is not None else None, assets)
    b = _Builder(ctx, search, data)
    v = b.v
    v.mapping((), data, TOP_KEYS)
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
        v.fail(("objects",), f"expected a list of objects, got {_kind(objs)} {_show(objs)}")
    default_material = Material(name="default", shader="normal")
    plans = []
    for i, od in enumerate(objs):
        P = ("objects", i)
        od = v.mapping(P, od, OBJECT_KEYS, what=" (an object)")
        name = v.string(P + ("name",), od["name"], "a non-empty name") if "name" in od else f"object{i}"
        has_mesh, has_prim = "mesh" in od, "primitive" in od
        if has_mesh == has_prim:
            if has_mesh:
                v.fail(P + ("primitive",), 'give either "mesh" (a file) or "primitive", not both')
            v.fail(P, f'object "{name}" needs exactly one of "mesh" (a file) or "primitive"')
        if has_mesh:
            src = ("mesh", b.resolve(P + ("mesh",), od["mesh"], "mesh"))
        else:
            src = ("primitive",) + b.primitive(P + ("primitive",), od["primitive"])
        model = b.transform(P + ("transform",), od.get("transform"))
        mat = od.get("material")
        if mat is None:
            material = default_material
        elif isinstance(mat, str):
            if mat not in materials:
                defined = ", ".join(materials) if materials else "none"
                v.fail(P + ("material",), f'unknown material "{mat}"{_suggest(mat, materials)}; '
                       f'defined materials: {defined}')
            material = materials[mat]
        else:
            material = b.material(P + ("material",), mat, f"{name}.material", textures)
        if material.color_source == "vertex" and not has_mesh:
            v.fail(P + ("material",), f'object "{name}" uses color: vertex but primitive '
                   f'{src[1]} has no vertex colours')
        plans.append((P, name, src, model, material))

    # --- all validated: now do the work (load / build meshes)
    cache: dict = {}
    objects = []
    for P, name, src, model, material in plans:
        if src[0] == "mesh":
            key = str(src[1])
            if key not in cache:
                try:
                    cache[key] = load_mesh(src[1])
                except SceneError as exc:
                    v.fail(P + ("mesh",), f'cannot use mesh "{src[1]}": {exc.message}')
            mesh = cache[key]
            source = key
            if material.color_source == "vertex" and mesh.colors is None:
                v.fail(P + ("material",), f'object "{name}" uses color: vertex but its mesh '
                       f'"{src[1]}" has no vertex colours')
        else:
            try:
                mesh = make_primitive(src[1], **src[2])
            except ValueError as exc:
                v.fail(P + ("primitive",), str(exc))
            source = f"primitive:{src[1]}"
        feats = material.map_features()
        if feats and mesh.uvs is None:
            what = f'mesh "{src[1]}"' if src[0] == "mesh" else f"primitive {src[1]}"
            v.fail(P + ("material",), f'object "{name}" uses {", ".join(feats)} (material '
                   f'"{material.name}"), which need{"s" if len(feats) == 1 else ""} UVs, but its {what} '
                   f'has none')
        objects.append(SceneObject(name=name, mesh=mesh, model=model, material=material, source=source))

    return Scene(path=spath, render=render, camera=camera, lights=lights, materials=materials,
                 textures=textures, objects=objects, data=data)


# ----------------------------------------------------------------------------- summary

def _texture_info(t: Texture) -> dict:
    info = {"name": t.name, "type": t.type, "filter": t.filter, "wrap": t.wrap}
    if t.type == "image":
        info["file"] = str(t.path)
        info["srgb"] = t.srgb
    else:
        info["params"] = copy.deepcopy(t.params)
    return info


def _material_info(m: Material) -> dict:
    info = {"name": m.name, "shader": m.shader, "color_source": m.color_source}
    if m.color_source == "constant":
        info["color"] = m.color.tolist()
    if m.texture is not None:
        info["texture"] = m.texture.name
    info.update(ka=m.ka.tolist(), ks=m.ks.tolist(), shininess=m.shininess)
    if m.normal_map is not None:
        n = m.normal_map
        info["normal_map"] = {"texture": n.texture.name, "space": n.space, "strength": n.strength,
                              "flip_green": n.flip_green}
    if m.bump is not None:
        b = m.bump
        info["bump"] = ({"texture": b.texture.name, "height_scale": b.height_scale}
                        if b.height_scale is not None else {"texture": b.texture.name, "kh": b.kh, "kn": b.kn})
    if m.displacement is not None:
        d = m.displacement
        info["displacement"] = {"texture": d.texture.name, "scale": d.scale, "midlevel": d.midlevel,
                                "mode": d.mode, "subdivisions": d.subdivisions, "budget_px": d.budget_px}
    if m.map_features():
        info["tangent_frame"] = m.tangent_frame
    return info


def _material_textures(m: Material) -> list:
    out = [m.texture] if m.texture is not None else []
    return out + [getattr(m, k).texture for k in m.map_features()]


def scene_summary(scene: Scene) -> dict:
    """Plain, JSON-serialisable description of a loaded scene (for ``raster info``)."""
    r, c = scene.render, scene.camera
    objects = []
    for o in scene.objects:
        objects.append({
            "name": o.name, "source": o.source, "vertices": o.mesh.vertex_count,
            "triangles": o.mesh.triangle_count, "attributes": o.mesh.attributes(),
            "material": o.material.name, "shader": o.material.shader,
            "texture": o.material.texture.name if o.material.texture is not None else None,
        })
    materials = {m.name: m for m in scene.materials.values()}
    for o in scene.objects:
        materials.setdefault(o.material.name, o.material)
    textures = {t.name: t for t in scene.textures.values()}
    for m in materials.values():       # inline textures and linear copies of map textures too
        for t in _material_textures(m):
            textures.setdefault(t.name, t)
    meshes = sorted({o.source for o in scene.objects})
    return {
        "file": str(scene.path) if scene.path is not None else None,
        "render": {"width": r.width, "height": r.height, "samples": r.samples,
                   "background": r.background.tolist(), "output": r.output, "color_space": r.color_space,
                   "exposure": r.exposure, "cull": r.cull, "interpolation": r.interpolation,
                   "coverage": r.coverage, "precision": r.precision, "shading": r.shading,
                   "tile_size": r.tile_size,
                   "threads": r.threads},
        "camera": {"type": c.type, "eye": c.eye.tolist(), "target": c.target.tolist(), "up": c.up.tolist(),
                   "fov": c.fov, "height": c.height, "near": c.near, "far": c.far},
        "lights": {"ambient": scene.lights.ambient.tolist(), "count": len(scene.lights.points),
                   "points": [{"position": p.position.tolist(), "intensity": p.intensity.tolist()}
                              for p in scene.lights.points]},
        "meshes": meshes,
        "objects": objects,
        "materials": [_material_info(m) for m in materials.values()],
        "textures": [_texture_info(t) for t in textures.values()],
        "totals": {"objects": len(objects), "meshes": len(meshes),
                   "vertices": sum(o["vertices"] for o in objects),
                   "triangles": sum(o["triangles"] for o in objects)},
    }
