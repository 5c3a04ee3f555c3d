"""The lights of the scene model: ambient, point, directional and spot lights, each with an
optional shadow map (`shadow:`), and rectangle area lights (an optional soft shadow).

Each light type is ONE class here, and LIGHT_TYPES (the registry, in the order of the kernels'
light table) is the only list of them. A class carries:
- its scene keys: `key(kind, default, doc)` declarations (validation, `--set`, defaults, the
  summary, save_scene and the scene reference read them), the list of `Lights` it lives in
  (`list_key`, `list_doc`, `what`), and `problems(vals)`: checks a kind cannot make (cone angles
  out of order), run by the loader at the key's path and by the constructors (light_problems);
- `code`, its integer type in the kernels' light table (the numba kernels branch on it; a type
  absent from a scene is never reached), and `pack(row)`, its row of that table (limits.LX_*);
  `table_free`: an unshadowed light of this type needs no table (the point-light fast path);
- its shadow: the class of its `shadow` key (`shadow_type`: Shadow, or AreaShadow) and its
  shadow-map layout `shadow_map` = (map kind, maps): "cube" (six faces around `position`),
  "ortho" (along `direction`, fitted to the scene), "perspective" (from `position` along
  `direction`, `outer_angle` the half-angle), "grid" (an area light's n x n perspective maps,
  rasterizer.prepare.area_lights.map_views); `map_count()` how many maps it renders, and its
  line in the effect set's shadow passes (`shadow_pass`) and in `raster info` (`info_shadow`);
- its light in float64: `arriving(pos)` -> (unit direction to the light, what arrives) for the
  NumPy oracle (None: shaded by its own stage, as area lights), and the exact-visibility rule of
  accuracy.visibility: `towards(points, far)` -> (unit direction, distance to the light; `far`
  for a light at infinity) and `reaches(directions)` (inside a cone); `soft`: its shadow's
  exact reference is accuracy.area_shadow's integral over the rectangle instead;
- its `raster info` line (`info_line`), its scene-reference entry (`doc_intro`) and its glTF
  KHR_lights_punctual type (`gltf_type`, `from_gltf`).
Everything else (the export lists, `Lights`' fields, build/save/summary/budget, the generated
reference, glTF, the oracle, the effect set, accuracy) iterates over LIGHT_TYPES. Pure Python +
NumPy: imports keys, limits, errors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import (REQUIRED, RGB, Bool, Choice, Custom, Int, Number, OrNull, Vec, coerce,
                                  key, keys_of, strict)
from rasterizer.core.limits import (LX_AREA_MAPS, LX_AX, LX_AZ, LX_B, LX_BX, LX_BZ, LX_COS_INNER,
                                    LX_COS_OUTER, LX_DX, LX_DZ, LX_PX, LX_PZ, LX_R, LX_TWO_SIDED,
                                    LX_TYPE, MAX_AREA_SHADOW_MAPS, MAX_SHADOW_RESOLUTION,
                                    MAX_SPOT_ANGLE, MIN_SHADOW_RESOLUTION, SHADOW_PCF)


@strict
@dataclass(eq=False)
class Shadow:
    """A light's shadow map: rendered depth-only by the tile rasterizer (a cube of six maps for
    a point light, an orthographic map fitted to the scene for a directional light, a
    perspective map of the cone for a spot light) and looked up per shading sample:
    shadowed when the map holds something nearer than depth - bias, with
    bias = texel · (bias + slope_bias · (pcf + 1)/2 · tan θ) (texel: the map's texel size in
    world units at that depth, θ: the angle between the surface and the light direction)."""
    resolution: int = key(Int(MIN_SHADOW_RESOLUTION, MAX_SHADOW_RESOLUTION), 1024,
                          "texels per side of each map (a point light renders six)")
    bias: float = key(Number(0, unit="texels"), 0.5, "constant depth bias, in texels of the map")
    slope_bias: float = key(Number(0, unit="texels"), 1.0,
                            "slope-scaled bias: texels per unit of tan θ and of the filter's "
                            "reach (θ: angle between the surface normal and the light)")
    pcf: int = key(Choice(SHADOW_PCF), 2, "percentage-closer filter: 1 tap, 2 (the bilinear-"
                   "weighted 2×2 taps around the point, as a GPU's shadow sampler), 3×3 or 5×5 "
                   "taps (the lit share of the taps; 3 and 5 are softer and dearer)")

    what = "a shadow map"            # in the loader's messages
    doc_name = "shadow"              # its section of the scene reference (rasterizer.scene.docs)
    doc_intro = ("In a {lights} light: `shadow: {{resolution, bias, slope_bias, pcf}}` (absent: the "
                 "light casts no shadows and no shadow code runs). Depth bias in world units = "
                 "texel · (bias + slope_bias · (pcf + 1)/2 · tan θ), texel = the map's texel size "
                 "at that depth.")

    def __post_init__(self):
        coerce(self, "Shadow")


@strict
@dataclass(eq=False)
class AreaShadow:
    """An area light's soft shadow: n x n shadow maps, rendered from the centres of an n x n grid
    of cells of the rectangle (perspective maps looking along its normal, fitted to the scene;
    twice as many for a two-sided light), each looked up with the bilinear 2x2 filter and the
    bias of Shadow, averaged with the weights of the light's diffuse and specular integrands
    (rasterizer.tiles.area_light.soft_pass): the exact unshadowed terms times the share
    the maps see lit. More maps: smoother penumbrae (n = 1 is the hard shadow of the centre)."""
    maps: int = key(Int(1, MAX_AREA_SHADOW_MAPS), 4,
                    "n: an n x n grid of shadow maps over the rectangle (n² maps)")
    resolution: int = key(Int(MIN_SHADOW_RESOLUTION, MAX_SHADOW_RESOLUTION), 512,
                          "texels per side of each map")
    bias: float = key(Number(0, unit="texels"), 0.5, "constant depth bias, in texels of the map")
    slope_bias: float = key(Number(0, unit="texels"), 1.0,
                            "slope-scaled bias: texels per unit of tan θ and of the filter's "
                            "reach (θ: angle between the surface normal and the map's point)")
    pcf = 2                              # each map: the bilinear-weighted 2x2 taps (fixed)
    what = "an area light's soft shadow"
    doc_name = "area shadow"
    doc_intro = ("In an {lights} light: `shadow: {{maps, resolution, bias, slope_bias}}` (absent: "
                 "no shadow and no soft-shadow code runs). n x n perspective maps from the centres "
                 "of an n x n grid of cells of the rectangle, each filtered bilinearly (2x2) with "
                 "the bias of a shadow map; their lit shares averaged with the weights of the "
                 "light's diffuse and specular integrands scale its exact unshadowed terms "
                 "([lights](lights.md)).")

    def __post_init__(self):
        coerce(self, "AreaShadow")


def _shadow_kind(cls=None, doc="a mapping (shadow below)"):
    cls = cls or Shadow
    return OrNull(Custom(f"a {cls.__name__} or a mapping of its keys",
                         accept=lambda v: isinstance(v, (cls, dict)),
                         convert=lambda v: v if isinstance(v, cls) else cls(**v),
                         doc=doc), "no shadows")


def light_problems(cls, vals: dict) -> list:
    """[(key, message)] for what a kind cannot check: a zero direction, then the type's own
    problems (cone angles out of order, ...). vals: the light's (parsed) keys."""
    out = []
    d = vals.get("direction")
    if d is not None and not np.linalg.norm(np.asarray(d, np.float64)) > 0:
        out.append(("direction", "expected a non-zero direction [x, y, z], got [0, 0, 0]"))
    return out + cls.problems(vals)


def _check(obj):
    name = type(obj).__name__
    coerce(obj, name)
    vals = {k: getattr(obj, k) for k in obj.__dataclass_fields__}
    for k, msg in light_problems(type(obj), vals):
        raise SceneError(msg, key=f"{name}({k})")


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


class _Light:
    """What every light type declares (see the module docstring); the defaults here."""
    table_free = False
    at_infinity = False           # towards() gives one direction and `far` for every point
    soft = False                  # a soft shadow: its exact reference is accuracy.area_shadow's,
                                  # not one segment's (accuracy.visibility)
    shadow_type = Shadow          # the class of its `shadow` key
    shadow_map = None             # (map kind, maps): see the module docstring
    gltf_type = None

    def __post_init__(self):
        _check(self)

    @classmethod
    def problems(cls, vals) -> list:
        return []

    def arriving(self, pos):
        return None

    def map_count(self) -> int:
        """How many shadow maps it renders (0 without a shadow)."""
        return 0 if self.shadow is None else self.shadow_map[1]

    def shadow_pass(self, i) -> str:
        """Its line in the effect set's shadow passes (i: its index in Lights.all())."""
        s = self.shadow
        kind, faces = self.shadow_map
        maps = f"{kind} {faces}x" if faces > 1 else f"{kind} "
        pcf = "2x2 bilinear" if s.pcf == 2 else f"{s.pcf}x{s.pcf}"
        return (f"{self.what} light {i}: {maps}{s.resolution}², pcf {pcf}, "
                f"bias {s.bias:g}+{s.slope_bias:g}·slope texels")

    @classmethod
    def info_shadow(cls, s, v) -> str:
        """Its shadow in `raster info` (s: the summary's shadow mapping, v: the number format)."""
        kind, faces = cls.shadow_map
        maps = f"{kind} {faces}×" if faces > 1 else ""
        return (f", shadow {maps}{s['resolution']}², pcf {s['pcf']}, bias {v(s['bias'])} + "
                f"{v(s['slope_bias'])}·slope texels")

    def reaches(self, d) -> np.ndarray:
        return np.ones(len(d), bool)

    def _from_position(self, pos):
        """(l, I/r²) float64 of a light at self.position with intensity I."""
        lvec = self.position - pos
        r2 = (lvec ** 2).sum(axis=1)
        ok = r2 > 1e-30
        n = np.linalg.norm(lvec, axis=1, keepdims=True)
        l = np.divide(lvec, n, out=np.zeros_like(lvec), where=n > 1e-300)
        att = np.where(ok, 1.0 / np.where(ok, r2, 1.0), 0.0)[:, None]
        return l, np.minimum(self.intensity[None, :] * att, 1e30)

    def towards(self, pts, far):
        v = np.asarray(self.position, np.float64) - pts
        ln = np.linalg.norm(v, axis=1)
        return v / np.maximum(ln, 1e-300)[:, None], ln


@strict
@dataclass(eq=False)
class PointLight(_Light):
    list_key, what, code = "points", "point", 0
    list_doc = "point lights in world space (any number, none included)"
    doc_intro = "A point light:"
    table_free = True
    shadow_map = ("cube", 6)
    gltf_type = "point"
    position: np.ndarray = key(Vec(3), REQUIRED, "world position")
    intensity: np.ndarray = key(RGB(), 1.0, "scalar or RGB intensity I >= 0; the falloff is 1/r²")
    shadow: Shadow | None = key(_shadow_kind(), None, "a cube shadow map (six faces)")

    def pack(self, row):
        row[LX_TYPE] = self.code
        row[LX_PX:LX_PZ + 1] = self.position
        row[LX_R:LX_B + 1] = self.intensity

    def arriving(self, pos):
        return self._from_position(pos)

    @staticmethod
    def info_line(p, v) -> str:
        return f"point at {v(p['position'])}, intensity {v(p['intensity'])}"

    @classmethod
    def from_gltf(cls, pos, d, e, L):
        return cls(position=pos, intensity=e)


@strict
@dataclass(eq=False)
class DirectionalLight(_Light):
    """A light at infinity (the sun): every surface sees the same direction and irradiance."""
    list_key, what, code = "directional", "directional", 1
    list_doc = "directional lights (any number)"
    doc_intro = "A directional light (at infinity):"
    shadow_map = ("ortho", 1)
    at_infinity = True
    gltf_type = "directional"
    direction: np.ndarray = key(Vec(3), REQUIRED, "the direction the light travels (towards the "
                                "scene), any non-zero length")
    irradiance: np.ndarray = key(RGB(), 1.0, "scalar or RGB irradiance E >= 0 on a surface facing "
                                 "the light; no falloff")
    shadow: Shadow | None = key(_shadow_kind(), None, "an orthographic shadow map fitted to the "
                                "scene's bounds")

    def pack(self, row):
        row[LX_TYPE] = self.code
        row[LX_DX:LX_DZ + 1] = _unit(self.direction)
        row[LX_R:LX_B + 1] = self.irradiance

    def arriving(self, pos):
        d = np.asarray(self.direction, np.float64)
        l = np.broadcast_to(-d / np.linalg.norm(d), pos.shape)
        return l, np.broadcast_to(np.minimum(self.irradiance, 1e30), pos.shape).copy()

    def towards(self, pts, far):
        d = -np.asarray(self.direction, np.float64)
        d = d / np.linalg.norm(d)
        return np.broadcast_to(d, pts.shape), np.full(len(pts), far)

    @staticmethod
    def info_line(p, v) -> str:
        return f"directional towards {v(p['direction'])}, irradiance {v(p['irradiance'])}"

    @classmethod
    def from_gltf(cls, pos, d, e, L):
        return cls(direction=d, irradiance=e)


@strict
@dataclass(eq=False)
class SpotLight(_Light):
    """A point light limited to a cone: full intensity inside inner_angle, a smooth (smoothstep
    in cos) falloff to zero at outer_angle, 1/r² with distance."""
    list_key, what, code = "spots", "spot", 2
    list_doc = "spot lights (any number)"
    doc_intro = "A spot light (direction and angles: world space, degrees):"
    shadow_map = ("perspective", 1)
    gltf_type = "spot"
    position: np.ndarray = key(Vec(3), REQUIRED, "world position")
    direction: np.ndarray = key(Vec(3), REQUIRED, "the cone's axis (where the light points), any "
                                "non-zero length")
    intensity: np.ndarray = key(RGB(), 1.0, "scalar or RGB intensity I >= 0 on the axis; 1/r²")
    inner_angle: float = key(Number(0, MAX_SPOT_ANGLE, unit="degrees"), 20.0,
                             "half-angle of the fully lit cone; <= outer_angle")
    outer_angle: float = key(Number(0, MAX_SPOT_ANGLE, lo_open=True, unit="degrees"), 30.0,
                             "half-angle where the light reaches zero")
    shadow: Shadow | None = key(_shadow_kind(), None, "a perspective shadow map of the outer cone")

    @property
    def cos_cone(self) -> tuple:
        """(cos outer_angle, cos inner_angle)."""
        return math.cos(math.radians(self.outer_angle)), math.cos(math.radians(self.inner_angle))

    @classmethod
    def problems(cls, vals) -> list:
        ks = cls.__dataclass_fields__
        inner = vals.get("inner_angle", ks["inner_angle"].default)
        outer = vals.get("outer_angle", ks["outer_angle"].default)
        if inner > outer:
            which = "inner_angle" if "inner_angle" in vals else "outer_angle"
            return [(which, f"expected inner_angle <= outer_angle (degrees), got inner_angle = "
                            f"{inner:g}, outer_angle = {outer:g}")]
        return []

    def pack(self, row):
        row[LX_TYPE] = self.code
        row[LX_PX:LX_PZ + 1] = self.position
        row[LX_R:LX_B + 1] = self.intensity
        row[LX_DX:LX_DZ + 1] = _unit(self.direction)
        co, ci = self.cos_cone
        row[LX_COS_OUTER] = co
        row[LX_COS_INNER] = max(ci, co)  # float32 rounding must not turn inner < outer round

    def arriving(self, pos):
        l, e = self._from_position(pos)
        d = np.asarray(self.direction, np.float64)
        cd = -(l @ (d / np.linalg.norm(d)))
        co, ci = self.cos_cone
        if ci > co:
            t = np.clip((cd - co) / (ci - co), 0.0, 1.0)
        else:
            t = (cd >= co).astype(np.float64)
        return l, e * (t * t * (3.0 - 2.0 * t))[:, None]

    def reaches(self, d) -> np.ndarray:
        axis = np.asarray(self.direction, np.float64)
        return -(d @ (axis / np.linalg.norm(axis))) > self.cos_cone[0]

    @staticmethod
    def info_line(p, v) -> str:
        return (f"spot at {v(p['position'])} towards {v(p['direction'])}, intensity "
                f"{v(p['intensity'])}, cone {v(p['inner_angle'])}°–{v(p['outer_angle'])}°")

    @classmethod
    def from_gltf(cls, pos, d, e, L):
        outer = min(math.degrees(L["outer"]), MAX_SPOT_ANGLE)
        inner = min(math.degrees(L["inner"]), outer)
        return cls(position=pos, direction=d, intensity=e, inner_angle=inner, outer_angle=outer)


@strict
@dataclass(eq=False)
class AreaLight(_Light):
    """A rectangle of uniform radiance L, emitting on its normal's side (both sides when
    two_sided). Its corners are position ± (w/2)·e_w ± (h/2)·e_h, with e_h the unit projection
    of `up` into the light's plane and e_w = e_h × normal (so e_w, e_h, normal are right-handed).
    Seen from far away (distance r ≫ √(w·h)) it is a point light of intensity L·w·h·cos θ_l,
    θ_l measured from its normal. `shadow:` gives it a soft shadow (AreaShadow). Shaded by its
    own stage (rasterizer.tiles.area_light; float64: rasterizer.prepare.area_lights), so
    arriving() is None."""
    list_key, what, code = "areas", "area", 3
    list_doc = "rectangle area lights (any number)"
    doc_intro = ("A rectangle area light of radiance L (diffuse: the exact clipped polygon "
                 "integral; specular: linearly transformed cosines; an optional soft shadow):")
    shadow_type = AreaShadow
    soft = True
    shadow_map = ("grid", None)             # n x n perspective maps (AreaShadow.maps), see map_count
    position: np.ndarray = key(Vec(3), REQUIRED, "world position of the rectangle's centre")
    normal: np.ndarray = key(Vec(3), REQUIRED, "the side it emits on (any non-zero length)")
    size: np.ndarray = key(Vec(2, "2 numbers [w, h]"), REQUIRED,
                           "[w, h] >= 0 world units: w along up × normal, h along up")
    up: np.ndarray | None = key(OrNull(Vec(3), "+y, or +z when the normal is along y"), None,
                                "orients the rectangle: h runs along up projected into its plane")
    radiance: np.ndarray = key(RGB(), 1.0, "scalar or RGB radiance L >= 0 leaving every point "
                               "of the rectangle in every direction of its emitting side(s)")
    two_sided: bool = key(Bool(), False, "emit from both sides")
    shadow: AreaShadow | None = key(_shadow_kind(AreaShadow, "a mapping (area shadow below)"),
                                    None, "a soft shadow from n x n shadow maps")

    @classmethod
    def problems(cls, vals) -> list:
        out = []
        n = vals.get("normal")
        if n is not None and not np.linalg.norm(np.asarray(n, np.float64)) > 0:
            out.append(("normal", "expected a non-zero normal [x, y, z], got [0, 0, 0]"))
        s = vals.get("size")
        if s is not None and not (np.asarray(s) >= 0).all():
            out.append(("size", f"expected [w, h] >= 0, got [{s[0]:g}, {s[1]:g}]"))
        up = vals.get("up")
        if up is not None and n is not None and np.linalg.norm(n) > 0:
            nn = np.asarray(n, np.float64) / np.linalg.norm(n)
            u = np.asarray(up, np.float64)
            if not np.linalg.norm(u - nn * (u @ nn)) > 1e-9 * max(np.linalg.norm(u), 1e-300):
                out.append(("up", "expected an up direction not parallel to the normal, got "
                                  f"[{u[0]:g}, {u[1]:g}, {u[2]:g}]"))
        return out

    def map_count(self) -> int:
        """How many shadow maps its soft shadow renders: the n x n grid, twice for a two-sided
        light (0 without a shadow)."""
        return 0 if self.shadow is None else int(self.shadow.maps) ** 2 * (1 + bool(self.two_sided))

    def shadow_pass(self, i) -> str:
        s = self.shadow
        return (f"area light {i}: soft {self.map_count()}x perspective {s.resolution}² "
                f"({s.maps}x{s.maps} grid{', both sides' if self.two_sided else ''}), "
                f"pcf soft {s.maps}x{s.maps} maps x 2x2 bilinear, "
                f"bias {s.bias:g}+{s.slope_bias:g}·slope texels")

    @classmethod
    def info_shadow(cls, s, v) -> str:
        return (f", soft shadow {s['maps']}×{s['maps']} maps of {s['resolution']}², bias "
                f"{v(s['bias'])} + {v(s['slope_bias'])}·slope texels")

    def frame(self) -> tuple:
        """(unit normal, e_w, e_h) float64: the rectangle's axes."""
        n = np.asarray(self.normal, np.float64)
        n = n / np.linalg.norm(n)
        if self.up is not None:
            up = np.asarray(self.up, np.float64)
        else:
            up = np.array([0.0, 0.0, 1.0]) if abs(n[1]) > 0.999 else np.array([0.0, 1.0, 0.0])
        eh = up - n * (up @ n)
        eh = eh / np.linalg.norm(eh)
        return n, np.cross(eh, n), eh

    def corners(self) -> np.ndarray:
        """(4, 3) float64: the corners, counter-clockwise seen from the emitting side."""
        n, ew, eh = self.frame()
        hw, hh = 0.5 * float(self.size[0]), 0.5 * float(self.size[1])
        c = np.asarray(self.position, np.float64)
        return np.array([c - hw * ew - hh * eh, c + hw * ew - hh * eh, c + hw * ew + hh * eh,
                         c - hw * ew + hh * eh])

    def pack(self, row):
        """P centre, D unit normal, AX..AZ / BX..BZ the half edges, RGB radiance, TWO_SIDED."""
        n, ew, eh = self.frame()
        row[LX_TYPE] = self.code
        row[LX_PX:LX_PZ + 1] = self.position
        row[LX_DX:LX_DZ + 1] = n
        row[LX_AX:LX_AZ + 1] = 0.5 * float(self.size[0]) * ew
        row[LX_BX:LX_BZ + 1] = 0.5 * float(self.size[1]) * eh
        row[LX_R:LX_B + 1] = self.radiance
        row[LX_TWO_SIDED] = 1.0 if self.two_sided else 0.0
        if self.shadow is not None:
            row[LX_AREA_MAPS] = self.shadow.maps    # (the shadow columns: light_table)

    @staticmethod
    def info_line(p, v) -> str:
        return (f"area at {v(p['position'])} facing {v(p['normal'])}, {v(p['size'])}, "
                f"radiance {v(p['radiance'])}{', two-sided' if p['two_sided'] else ''}")


# The registry: every light type, in the order of Lights.all() and of the kernels' light table.
LIGHT_TYPES = (PointLight, DirectionalLight, SpotLight, AreaLight)
LIGHT_CLASSES = {c.list_key: c for c in LIGHT_TYPES}     # by scene list (lights.points, ...)
LIGHT_WHAT = {c.what: c for c in LIGHT_TYPES}             # by short name (point, ...)
PRIMARY = LIGHT_TYPES[0]      # the list Lights is list-like over (always saved and summarised)
# the kernels' integer type codes (numba freezes these globals)
LIGHT_POINT, LIGHT_DIRECTIONAL, LIGHT_SPOT, LIGHT_AREA = (c.code for c in LIGHT_TYPES)
assert len({c.code for c in LIGHT_TYPES}) == len(LIGHT_TYPES)

__all__ = ["Shadow", "AreaShadow", *(c.__name__ for c in LIGHT_TYPES), "Lights", "LIGHT_TYPES",
           "light_problems", "light_key"]


def light_key(light) -> tuple:
    """Every number a light's table row and shadow maps are made from (equal keys: same
    maps): its type and key values."""
    out = [type(light).__name__]
    for k, kk in keys_of(type(light)).items():
        if k != "shadow":
            v = kk.kind.plain(getattr(light, k))
            out.append(tuple(v) if isinstance(v, list) else v)
    s = light.shadow
    out += [None] if s is None else [getattr(s, k) for k in keys_of(type(s))]
    return tuple(out)


def _list_kind(cls, what, where):
    def conv(v):
        return [p if isinstance(p, cls) else cls(**p) for p in v]
    return Custom(f"a list of {what}",
                  accept=lambda v: isinstance(v, (list, tuple))
                  and all(isinstance(p, (cls, dict)) for p in v),
                  convert=conv, doc=f"a list of {what} ({where}[i])")


class Lights:
    """Ambient light plus one list per light type (LIGHT_TYPES: points, directional, spots,
    areas); list-like over the points as before (``scene.lights.append(PointLight(...))``,
    ``len(scene.lights)``, iteration); `all()` is every light. append() takes any light type."""
    _extra_attrs = ("from_files", "default_rig")   # lights a glTF file or its default rig gave
    ambient: np.ndarray = key(RGB(), 0.0, "ambient intensity Ia, scalar or RGB (a material adds "
                              "ka·Ia)")
    # then one list per light type (added below, before the class becomes a dataclass)

    def __post_init__(self):
        coerce(self, "Lights")

    @classmethod
    def of(cls, lights) -> "Lights":
        """Lights from a list of light objects of any type."""
        out = cls()
        out.extend(lights)
        return out

    def append(self, light):
        for c in LIGHT_TYPES:
            if isinstance(light, c):
                getattr(self, c.list_key).append(light)
                return
        names = [c.__name__ for c in LIGHT_TYPES]
        raise SceneError(f"expected a {', '.join(names[:-1])} or {names[-1]}, got "
                         f"{type(light).__name__}", key="Lights.append")

    def extend(self, lights):
        for p in lights:
            self.append(p)

    def all(self) -> list:
        """Every light: points, directional, spots, then areas (the order the kernels use)."""
        return [l for c in LIGHT_TYPES for l in getattr(self, c.list_key)]

    def shadowed(self) -> list:
        return [l for l in self.all() if l.shadow is not None]

    def __len__(self):
        return len(self.points)

    def __iter__(self):
        return iter(self.points)

    def __getitem__(self, i):
        return self.points[i]


for _c in LIGHT_TYPES:
    Lights.__annotations__[_c.list_key] = "list"
    setattr(Lights, _c.list_key, key(_list_kind(_c, f"{_c.what} lights", f"lights.{_c.list_key}"),
                                     [], _c.list_doc))
Lights = strict(dataclass(eq=False)(Lights))
