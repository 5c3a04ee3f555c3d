"""The scene keys of sections that are not model dataclasses: the top level, objects, transforms.

Together with the `key(...)` fields of the model dataclasses (model.py), `TEXTURE_KEYS`
(textures.py) and `PRIMITIVE_KEYS` (meshes.py) this is every key a scene file may contain, each
declared once; `SECTIONS` lists them all in reference order for the generator (docs.py). Pure data
(and one small matrix parser): touches nothing else.
"""
from __future__ import annotations

import numpy as np

from rasterizer.core.keys import REQUIRED, Custom, Invalid, Key, Number, OneOrList, Text, Vec, show

__all__ = ["TOP_KEYS", "OBJECT_KEYS", "TRANSFORM_KEYS", "Matrix4"]


class Matrix4(Custom):
    """A 4x4 affine matrix (nested lists or an array): finite, last row (0, 0, 0, 1), invertible."""

    def __init__(self):
        super().__init__("a 4x4 affine matrix (4 rows of 4 numbers, last row [0, 0, 0, 1], "
                         "invertible)")

    def parse(self, v):
        try:
            m = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            self.bad(v)
        if m.shape != (4, 4):
            raise Invalid(f"expected {self.what}, got shape {m.shape}: {show(v)}")
        if not np.isfinite(m).all() or not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
            self.bad(v)
        if not np.linalg.cond(m[:3, :3]) < 1e12:
            raise Invalid(f"expected {self.what}, got a singular matrix: {show(v)}")
        return m

    def plain(self, v):
        return np.asarray(v, dtype=np.float64).tolist()


_POS = Number(0, lo_open=True)

TOP_KEYS = {
    "render": Key(Custom("a mapping"), {}, "image size, samples and output (see render)"),
    "camera": Key(Custom("a mapping"), {}, "the view (see camera)"),
    "lights": Key(Custom("a mapping"), {}, "ambient and point lights (see lights)"),
    "materials": Key(Custom("a mapping of name: material"), {}, "named materials"),
    "textures": Key(Custom("a mapping of name: texture"), {}, "named textures"),
    "objects": Key(Custom("a list of objects (may be empty)"), REQUIRED, "what is drawn, in order"),
}

OBJECT_KEYS = {
    "name": Key(Text("a non-empty name"), "object<i>", "the object's name (AOVs, statistics)"),
    "mesh": Key(Custom("a mesh file path"), None,
                "a mesh file: OBJ, PLY, STL, OFF, GLB/glTF or .npz arrays (give mesh or primitive)"),
    "primitive": Key(Custom("a mapping like {type: uv_sphere, radius: 1}"), None,
                     "a built-in primitive (see primitive)"),
    "transform": Key(Custom("a mapping of translate, rotate, scale or matrix"), None,
                     "the model matrix (see transform)"),
    "material": Key(Custom("a material name or an inline material mapping"), None,
                    "a material name or an inline mapping; none: the normal shader"),
}

TRANSFORM_KEYS = {
    "translate": Key(Vec(3), [0, 0, 0], "world position"),
    "rotate": Key(Vec(3, "3 angles in degrees [x, y, z]"), [0, 0, 0],
                  "degrees about X, Y, Z; R = Rz·Ry·Rx (X applied first)"),
    "scale": Key(OneOrList(_POS, 3, "a number > 0 or 3 numbers > 0"), 1.0,
                 "uniform, or [sx, sy, sz]; model = T·R·S"),
    "matrix": Key(Matrix4(), None, "the whole model matrix, row by row (instead of "
                  "translate/rotate/scale)"),
}
