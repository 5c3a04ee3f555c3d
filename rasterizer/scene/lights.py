"""The lights of the scene model: ambient, point, directional and spot lights, each with an
optional shadow map (`shadow:`), and rectangle area lights (an optional soft shadow).

Every key is one `key(kind, default, doc)` declaration (validation, `--set`, defaults, the
summary, save_scene and the scene reference read it). Checks that relate several keys or need
more than a kind (a zero direction, cone angles out of order) are `light_problems`, run by the
loader at the key's path and by the constructors. Pure Python + NumPy: imports keys, limits,
errors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import (REQUIRED, RGB, Bool, Choice, Custom, Int, Number, OrNull, Vec, coerce,
                                  key, strict)
from rasterizer.core.limits import (MAX_AREA_SHADOW_MAPS, MAX_SHADOW_RESOLUTION, MAX_SPOT_ANGLE,
                                    MIN_SHADOW_RESOLUTION, SHADOW_PCF)

__all__ = ["Shadow", "AreaShadow", "PointLight", "DirectionalLight", "SpotLight", "AreaLight", "Lights",
           "light_problems"]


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

    def __post_init__(self):
        coerce(self, "Shadow")


@strict
@dataclass(eq=False)
class AreaShadow:
    """An area light's soft shadow: n x n shadow maps, rendered from the centres of an n x n grid
    of cells of the rectangle (perspective maps looking along its normal, fitted to the scene;
    twice as many for a two-sided light), each looked up with the bilinear 2x2 filter and the
    bias of Shadow, averaged with the weights of the light's diffuse and specular integrands
    (rasterizer.tiles.area_light.soft_visibility): the exact unshadowed terms times the share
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

    def __post_init__(self):
        coerce(self, "AreaShadow")


def _shadow_kind(cls=None, doc="a mapping (shadow below)"):
    cls = cls or Shadow
    return OrNull(Custom(f"a {cls.__name__} or a mapping of its keys",
                         accept=lambda v: isinstance(v, (cls, dict)),
                         convert=lambda v: v if isinstance(v, cls) else cls(**v),
                         doc=doc), "no shadows")


def light_problems(cls, vals: dict) -> list:
    """[(key, message)] for what a kind cannot check: a zero direction, cone angles out of
    order. vals: the light's (parsed) keys."""
    out = []
    d = vals.get("direction")
    if d is not None and not np.linalg.norm(np.asarray(d, np.float64)) > 0:
        out.append(("direction", "expected a non-zero direction [x, y, z], got [0, 0, 0]"))
    if cls is AreaLight:
        out += AreaLight.problems(vals)
    if cls is SpotLight:
        ks = SpotLight.__dataclass_fields__
        inner = vals.get("inner_angle", ks["inner_angle"].default)
        outer = vals.get("outer_angle", ks["outer_angle"].default)
        if inner > outer:
            which = "inner_angle" if "inner_angle" in vals else "outer_angle"
            out.append((which, f"expected inner_angle <= outer_angle (degrees), got inner_angle = "
                               f"{inner:g}, outer_angle = {outer:g}"))
    return out


def _check(obj):
    name = type(obj).__name__
    coerce(obj, name)
    vals = {k: getattr(obj, k) for k in obj.__dataclass_fields__}
    for k, msg in light_problems(type(obj), vals):
        raise SceneError(msg, key=f"{name}({k})")


@strict
@dataclass(eq=False)
class PointLight:
    position: np.ndarray = key(Vec(3), REQUIRED, "world position")
    intensity: np.ndarray = key(RGB(), 1.0, "scalar or RGB intensity I >= 0; the falloff is 1/r²")
    shadow: Shadow | None = key(_shadow_kind(), None, "a cube shadow map (six faces)")

    def __post_init__(self):
        _check(self)


@strict
@dataclass(eq=False)
class DirectionalLight:
    """A light at infinity (the sun): every surface sees the same direction and irradiance."""
    direction: np.ndarray = key(Vec(3), REQUIRED, "the direction the light travels (towards the "
                                "scene), any non-zero length")
    irradiance: np.ndarray = key(RGB(), 1.0, "scalar or RGB irradiance E >= 0 on a surface facing "
                                 "the light; no falloff")
    shadow: Shadow | None = key(_shadow_kind(), None, "an orthographic shadow map fitted to the "
                                "scene's bounds")

    def __post_init__(self):
        _check(self)


@strict
@dataclass(eq=False)
class SpotLight:
    """A point light limited to a cone: full intensity inside inner_angle, a smooth (smoothstep
    in cos) falloff to zero at outer_angle, 1/r² with distance."""
    position: np.ndarray = key(Vec(3), REQUIRED, "world position")
    direction: np.ndarray = key(Vec(3), REQUIRED, "the cone's axis (where the light points), any "
                                "non-zero length")
    intensity: np.ndarray = key(RGB(), 1.0, "scalar or RGB intensity I >= 0 on the axis; 1/r²")
    inner_angle: float = key(Number(0, MAX_SPOT_ANGLE, unit="degrees"), 20.0,
                             "half-angle of the fully lit cone; <= outer_angle")
    outer_angle: float = key(Number(0, MAX_SPOT_ANGLE, lo_open=True, unit="degrees"), 30.0,
                             "half-angle where the light reaches zero")
    shadow: Shadow | None = key(_shadow_kind(), None, "a perspective shadow map of the outer cone")

    def __post_init__(self):
        _check(self)

    @property
    def cos_cone(self) -> tuple:
        """(cos outer_angle, cos inner_angle)."""
        return math.cos(math.radians(self.outer_angle)), math.cos(math.radians(self.inner_angle))


@strict
@dataclass(eq=False)
class AreaLight:
    """A rectangle of uniform radiance L, emitting on its normal's side (both sides when
    two_sided). Its corners are position ± (w/2)·e_w ± (h/2)·e_h, with e_h the unit projection
    of `up` into the light's plane and e_w = e_h × normal (so e_w, e_h, normal are right-handed).
    Seen from far away (distance r ≫ √(w·h)) it is a point light of intensity L·w·h·cos θ_l,
    θ_l measured from its normal. `shadow:` gives it a soft shadow (AreaShadow)."""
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

    def __post_init__(self):
        _check(self)

    @staticmethod
    def problems(vals) -> list:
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


def _list_kind(cls, what, where):
    def conv(v):
        return [p if isinstance(p, cls) else cls(**p) for p in v]
    return Custom(f"a list of {what}",
                  accept=lambda v: isinstance(v, (list, tuple))
                  and all(isinstance(p, (cls, dict)) for p in v),
                  convert=conv, doc=f"a list of {what} ({where}[i])")


LIGHT_CLASSES = {"points": PointLight, "directional": DirectionalLight, "spots": SpotLight,
                 "areas": AreaLight}


@strict
@dataclass(eq=False)
class Lights:
    """Ambient light plus lists of point, directional and spot lights; list-like over the
    points as before (``scene.lights.append(PointLight(...))``, ``len(scene.lights)``,
    iteration); `all()` is every light. append() takes any light type."""
    _extra_attrs = ("from_files", "default_rig")   # lights a glTF file or its default rig gave
    ambient: np.ndarray = key(RGB(), 0.0, "ambient intensity Ia, scalar or RGB (a material adds "
                              "ka·Ia)")
    points: list = key(_list_kind(PointLight, "point lights", "lights.points"), [],
                       "point lights in world space (any number, none included)")
    directional: list = key(_list_kind(DirectionalLight, "directional lights",
                                       "lights.directional"), [],
                            "directional lights (any number)")
    spots: list = key(_list_kind(SpotLight, "spot lights", "lights.spots"), [],
                      "spot lights (any number)")
    areas: list = key(_list_kind(AreaLight, "area lights", "lights.areas"), [],
                      "rectangle area lights (any number)")

    def __post_init__(self):
        coerce(self, "Lights")

    @classmethod
    def of(cls, lights) -> "Lights":
        """Lights from a list of light objects of any type."""
        out = cls()
        out.extend(lights)
        return out

    def append(self, light):
        for name, c in LIGHT_CLASSES.items():
            if isinstance(light, c):
                getattr(self, name).append(light)
                return
        raise SceneError(f"expected a PointLight, DirectionalLight, SpotLight or AreaLight, got "
                         f"{type(light).__name__}", key="Lights.append")

    def extend(self, lights):
        for p in lights:
            self.append(p)

    def all(self) -> list:
        """Every light: points, directional, spots, then areas (the order the kernels use)."""
        return list(self.points) + list(self.directional) + list(self.spots) + list(self.areas)

    def shadowed(self) -> list:
        return [l for l in self.all() if l.shadow is not None]

    def __len__(self):
        return len(self.points)

    def __iter__(self):
        return iter(self.points)

    def __getitem__(self, i):
        return self.points[i]
