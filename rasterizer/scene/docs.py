"""The scene reference (docs/scenes.md), generated from the key declarations.

    python -m rasterizer.scene.docs            # rewrite docs/scenes.md between the markers
    python -m rasterizer.scene.docs --check    # exit 1 when docs/scenes.md is out of date

The block between ``<!-- scene-reference -->`` and ``<!-- /scene-reference -->`` is
`markdown()`; tests/test_scene_reference.py fails when docs/scenes.md and the model disagree.
Reads the declarations only (and docs/scenes.md when run as a script).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rasterizer.core.keys import REQUIRED, keys_of, plain
from rasterizer.assets.meshes import PRIMITIVE_KEYS
from rasterizer.assets.textures import PROCEDURAL_DEFAULTS, TEXTURE_KEYS
from rasterizer.scene.lights import LIGHT_TYPES
from rasterizer.scene.model import (Bump, Camera, Displacement, Lights, Material, NormalMap,
                                    RenderSettings)
from rasterizer.scene.schema import OBJECT_KEYS, TOP_KEYS, TRANSFORM_KEYS

BEGIN = "<!-- scene-reference -->"
END = "<!-- /scene-reference -->"
DOC = Path(__file__).resolve().parents[2] / "docs" / "scenes.md"


def _value(v) -> str:
    v = plain(v)
    if v is REQUIRED:
        return "required"
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return str(v)


def _cell(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _code(s: str) -> str:
    return s if s == "required" else f"`{s}`"


def _table(keys: dict, default=None) -> list[str]:
    """| key | allowed | default | meaning | rows for {name: Key}."""
    out = ["| key | allowed | default | meaning |", "| --- | --- | --- | --- |"]
    for name, k in keys.items():
        d = default(name, k) if default else _code(_value(k.default))
        out.append(f"| `{name}` | {_cell(k.kind.describe())} | {_cell(d)} | {_cell(k.doc)} |")
    return out


def _texture_default(name, k):
    if not (set(k.only) & set(PROCEDURAL_DEFAULTS)):
        return _code(_value(k.default))
    vals = {t: _value(k.kind.parse(PROCEDURAL_DEFAULTS[t][name])) for t in k.only}
    common = max(sorted(set(vals.values())), key=list(vals.values()).count)
    other = [f"{t}: `{v}`" for t, v in vals.items() if v != common]
    return _code(common) + (f" ({'; '.join(other)})" if other else "")


def _texture_table() -> list[str]:
    out = ["| key | types | allowed | default | meaning |", "| --- | --- | --- | --- | --- |"]
    for name, k in TEXTURE_KEYS.items():
        types = ", ".join(k.only) if k.only else "all"
        out.append(f"| `{name}` | {types} | {_cell(k.kind.describe())} | "
                   f"{_cell(_texture_default(name, k))} | {_cell(k.doc)} |")
    return out


def _primitive_table() -> list[str]:
    out = ["| type | key | allowed | default | meaning |", "| --- | --- | --- | --- | --- |"]
    for t, keys in PRIMITIVE_KEYS.items():
        for name, k in keys.items():
            d = _code(_value(k.default))
            out.append(f"| `{t}` | `{name}` | {_cell(k.kind.describe())} | {_cell(d)} | {_cell(k.doc)} |")
    return out


def _shadow_parts() -> list:
    """(title, intro, rows) of each shadow class the light types use (Shadow, AreaShadow), its
    intro naming the types that take it ("point, directional or spot")."""
    out = []
    for sc in dict.fromkeys(c.shadow_type for c in LIGHT_TYPES):
        w = [c.what for c in LIGHT_TYPES if c.shadow_type is sc]
        users = w[0] if len(w) == 1 else ", ".join(w[:-1]) + " or " + w[-1]
        out.append((sc.doc_name, sc.doc_intro.format(lights=users), _table(keys_of(sc))))
    return out


def markdown() -> str:
    """The generated reference (without the markers)."""
    parts = [
        ("top level", "Only `objects` is required (it may be an empty list).", _table(TOP_KEYS)),
        ("render", "", _table(keys_of(RenderSettings))),
        ("camera", "", _table(keys_of(Camera))),
        ("lights", "", _table(keys_of(Lights))),
        *((f"lights.{c.list_key}[i]", c.doc_intro, _table(keys_of(c))) for c in LIGHT_TYPES),
        *_shadow_parts(),
        ("textures", "Named textures, referenced by name from a material's `color` or a map's "
         "`texture` (or written inline there). Procedural defaults are the generators' own.",
         _texture_table()),
        ("materials", "Named materials, referenced by name from objects (or written inline in an "
         "object). An object without a material uses the normal shader (`Material.unassigned()`).",
         _table(keys_of(Material))),
        ("normal_map", "In a material: `normal_map: {texture: ..., ...}`; the map is linear data: "
         "rgb·2−1, xy scaled by strength.", _table(keys_of(NormalMap))),
        ("bump", "In a material: `bump: {texture, kh, kn}` or `bump: {texture, height_scale}`.",
         _table(keys_of(Bump))),
        ("displacement", "In a material: `displacement: {texture: ..., ...}`.",
         _table(keys_of(Displacement))),
        ("objects[i]", "Drawn in order (on equal depth the earlier object wins); each has exactly "
         "one of `mesh` or `primitive`.", _table(OBJECT_KEYS)),
        ("transform", "In an object.", _table(TRANSFORM_KEYS)),
        ("primitive", "In an object: `primitive: {type: ..., ...}`; every primitive has unit normals "
         "and UVs.", _primitive_table()),
    ]
    out = ["<!-- generated by `python -m rasterizer.scene.docs` from the key declarations; "
           "edit those, not this block -->"]
    for title, intro, rows in parts:
        out += ["", f"### {title}", ""]
        if intro:
            out += [intro, ""]
        out += rows
    return "\n".join(out) + "\n"


def replace_block(text: str, block: str) -> str:
    i, j = text.index(BEGIN), text.index(END)
    return text[:i + len(BEGIN)] + "\n" + block + text[j:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rasterizer.scene.docs",
                                 description="Regenerate the scene reference in docs/scenes.md.")
    ap.add_argument("doc", nargs="?", default=str(DOC))
    ap.add_argument("--check", action="store_true", help="only check; exit 1 when out of date")
    a = ap.parse_args(argv)
    path = Path(a.doc)
    text = path.read_text(encoding="utf-8")
    if BEGIN not in text or END not in text:
        print(f"{path}: no {BEGIN} ... {END} markers", file=sys.stderr)
        return 2
    new = replace_block(text, markdown())
    if a.check:
        if new != text:
            print(f"{path}: the scene reference is out of date; run python -m "
                  f"rasterizer.scene.docs", file=sys.stderr)
            return 1
        return 0
    if new != text:
        path.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
