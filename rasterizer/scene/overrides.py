"""`--set key.path=value` overrides, applied to the plain scene dict before validation.

The value is parsed as YAML (through yamlmap.parse_yaml, so the same caps apply). ``[N]`` indexes
a list; ``[len]`` (or N equal to the list's length, for a whole item) appends; a path into a list
item or a named texture/material that does not exist is refused, naming what there is. An override replaces the line
numbers under its path with a tag, so later errors there say ``(from --set ...)``. Touches only
the dict it is given and the Ctx.
"""
from __future__ import annotations

import re

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import kind_of, show
from rasterizer.scene.yamlmap import Ctx, fmt_path, parse_yaml

__all__ = ["apply_override"]

_TOKEN = re.compile(r"\[(\d+|len)\]|\.?([^.\[\]]+)")


_NAMED = {"textures": "texture", "materials": "material"}   # sections of name: definition


class _Append:
    """The [len] token: the index one past the end of the list (append)."""

    def __repr__(self):
        return "len"


APPEND = _Append()


def _fmt(tokens) -> str:
    out = ""
    for t in tokens:
        if t is APPEND:
            out += "[len]"
        elif isinstance(t, int):
            out += f"[{t}]"
        else:
            out += ("." if out else "") + t
    return out


def _parse_path(text: str, path_text: str):
    tokens = []
    pos = 0
    while pos < len(path_text):
        m = _TOKEN.match(path_text, pos)
        if not m or (m.group(2) is not None and pos == 0 and path_text[0] == "."):
            raise SceneError(f'bad --set override "{text}": cannot parse the key path at '
                             f'"{path_text[pos:]}" (expected e.g. objects[0].material.shininess=2)')
        if m.group(2) is not None and pos > 0 and path_text[pos] != "." and path_text[pos - 1] != "]":
            raise SceneError(f'bad --set override "{text}": cannot parse the key path')
        if m.group(1) is not None:
            tokens.append(APPEND if m.group(1) == "len" else int(m.group(1)))
        else:
            tokens.append(m.group(2).strip())
        pos = m.end()
    if not tokens or not isinstance(tokens[0], str):
        raise SceneError(f'bad --set override "{text}": the key path must start with a key name')
    return tokens


def _container(next_token):
    return {} if isinstance(next_token, str) else []


def apply_override(data: dict, text: str, ctx: Ctx):
    """Apply one ``key.path=value`` to `data` in place; record its paths in ctx."""
    if not isinstance(text, str) or "=" not in text:
        raise SceneError(f'bad --set override {show(text)}: expected key.path=value '
                         f'(e.g. camera.fov=35)')
    path_text, value_text = text.split("=", 1)
    tokens = _parse_path(text, path_text.strip())
    where = _fmt(tokens)
    value = None
    if value_text.strip():
        try:
            value = parse_yaml(value_text, None)[0]
        except SceneError as e:
            msg = e.message.removeprefix("invalid YAML: ")
            raise SceneError(f'bad --set override "{text}": cannot parse the value: {msg}',
                             key=where) from None
    cur = data
    done: list = []
    created: list = []
    for n, tok in enumerate(tokens):
        last = n == len(tokens) - 1
        here = fmt_path(done) or "the scene"
        if isinstance(tok, str):
            if not isinstance(cur, dict):
                raise SceneError(f'bad --set override "{text}": {here} is {kind_of(cur)}, not a mapping, '
                                 f'so it has no key "{tok}"', key=where)
            if n == 1 and not last and tokens[0] in _NAMED and tok not in cur:
                what = _NAMED[tokens[0]]
                have = ", ".join(str(k) for k in cur) or "none"
                raise SceneError(f'bad --set override "{text}": the scene has no {what} "{tok}" '
                                 f'(its {tokens[0]}: {have}); to add one, set the whole mapping: '
                                 f'--set \'{tokens[0]}.{tok}={{...}}\'', key=where)
            if last:
                cur[tok] = value
            elif not isinstance(cur.get(tok), (dict, list)):
                if tok in cur and cur[tok] is not None:
                    raise SceneError(f'bad --set override "{text}": {fmt_path(done + [tok])} is '
                                     f'{kind_of(cur[tok])}, not a mapping or list', key=where)
                cur[tok] = _container(tokens[n + 1])
                created.append(tuple(done + [tok]))
        else:
            if not isinstance(cur, list):
                item = "[len]" if tok is APPEND else f"[{tok}]"
                raise SceneError(f'bad --set override "{text}": {here} is {kind_of(cur)}, not a list, '
                                 f'so it has no item {item}', key=where)
            if tok is APPEND:
                tok = len(cur)
            if tok > len(cur):
                raise SceneError(f'bad --set override "{text}": index [{tok}] is out of range '
                                 f'({here} has {len(cur)} item{"s" if len(cur) != 1 else ""}; '
                                 f'[{len(cur)}] appends)', key=where)
            if tok == len(cur) and not last and tokens[n] is not APPEND:
                raise SceneError(f'bad --set override "{text}": {here} has {len(cur)} '
                                 f'entr{"y" if len(cur) == 1 else "ies"}, so there is no '
                                 f'{here}[{tok}] to change; use {here}[len]={{...}} to append a '
                                 f'whole new one', key=where)
            if tok == len(cur):
                cur.append(None)
            if last:
                cur[tok] = value
            elif not isinstance(cur[tok], (dict, list)):
                cur[tok] = _container(tokens[n + 1])
                created.append(tuple(done + [tok]))
        done.append(tok)
        if not last:
            cur = cur[tok]
    key = tuple(done)
    for p in [p for p in ctx.lines if p[:len(key)] == key]:
        del ctx.lines[p]
    for p in [p for p in ctx.tags if p[:len(key)] == key]:
        del ctx.tags[p]
    ctx.tags[key] = text
    for c in created:                 # containers this override had to create
        ctx.tags.setdefault(c, text)
