"""Typed keys: one declaration per scene key, and the one parser for every scene value.

A key is declared once, as a dataclass field made by `key(kind, default, doc)` (or as a `Key` in a
small table for sections that are not dataclasses). Its *kind* (Int, Number, Choice, RGB, ...)
parses and checks a value; the YAML loader, `--set`, the Python constructors, `scene_summary`,
`save_scene` and the scene reference tables all read the same declaration.

Numbers: `Number` accepts ints and floats (never booleans), rejects NaN, inf and ints too large for
a float; `Int` accepts ints and integral floats (``4.0`` is 4, ``4.5`` is refused) within its
range. Both always name what is allowed. Kinds raise `Invalid` (a message, optionally a sub-path);
callers turn that into a located `SceneError`.

Pure Python + NumPy: imports only limits and errors (used by meshes.py and textures.py too).
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import json
import math
import re

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.limits import F32_MAX



class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED = _Required()          # the default of a key that must be given


class Invalid(Exception):
    """A value its kind does not accept. `message` is the whole 'expected ..., got ...' text;
    `sub` is a key path below the key itself (e.g. (1,) for the second of two colours)."""

    def __init__(self, message: str, sub: tuple = ()):
        super().__init__(message)
        self.message = message
        self.sub = tuple(sub)


# ----------------------------------------------------------------------------- showing values

class _Full(Exception):
    pass


def show(v, limit: int = 60) -> str:
    """A short JSON-style preview of v (at most `limit` characters). It stops as soon as enough is
    written, so shared (aliased) or huge structures are never walked in full."""
    out: list = []
    size = [0]

    def emit(s):
        out.append(s)
        size[0] += len(s)
        if size[0] > limit:
            raise _Full

    def walk(x, depth):
        if depth > 16:
            emit("...")
            return
        if isinstance(x, np.generic):
            x = x.item()
        if x is None:
            emit("null")
        elif x is True or x is False:
            emit("true" if x else "false")
        elif isinstance(x, int):
            if x.bit_length() > 200:      # str() of a huge int is slow (and refused past 4300 digits)
                emit(f"{'-' if x < 0 else ''}<an integer of {int(x.bit_length() * 0.30103) + 1} digits>")
            else:
                emit(str(x))
        elif isinstance(x, float):
            emit("NaN" if x != x else "Infinity" if x == math.inf else "-Infinity" if x == -math.inf
                 else repr(x))
        elif isinstance(x, str):
            emit(json.dumps(x[:limit + 1], ensure_ascii=False))
        elif isinstance(x, np.ndarray):
            if x.size <= 16 and x.dtype.kind in "biuf":
                walk(x.tolist(), depth)
            else:
                emit(f"an array of shape {x.shape} {x.dtype}")
        elif isinstance(x, (list, tuple)):
            emit("[")
            for i, e in enumerate(x):
                if i:
                    emit(", ")
                walk(e, depth + 1)
            emit("]")
        elif isinstance(x, dict):
            emit("{")
            for i, (k, e) in enumerate(x.items()):
                if i:
                    emit(", ")
                emit(json.dumps(k if isinstance(k, str) else show(k, limit), ensure_ascii=False) + ": ")
                walk(e, depth + 1)
            emit("}")
        else:
            emit(json.dumps(str(x)[:limit + 1], ensure_ascii=False))

    try:
        walk(v, 0)
    except _Full:
        pass
    s = "".join(out)
    return s if len(s) <= limit else s[:limit - 3] + "..."


def kind_of(v) -> str:
    """'a number', 'a list', ... for messages."""
    if isinstance(v, np.generic):
        v = v.item()
    if v is None:
        return "nothing (null)"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, (list, tuple)):
        return "a list"
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, np.ndarray):
        return f"an array of shape {v.shape}"
    return type(v).__name__


def suggest(word, choices) -> str:
    """' (did you mean "x"?)' for the closest choice (difflib, case-insensitive), or ''."""
    lower: dict = {}
    for c in choices:
        lower.setdefault(str(c).lower(), str(c))
    m = difflib.get_close_matches(str(word).lower(), list(lower), n=1, cutoff=0.6)
    return f' (did you mean "{lower[m[0]]}"?)' if m and lower[m[0]] != str(word) else ""


def plain(v):
    """Plain YAML/JSON data: arrays -> lists, NumPy scalars -> Python numbers, tuples -> lists."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    return v


# ----------------------------------------------------------------------------- the number parser

def as_number(v):
    """The float value of a real number (int, float or NumPy number; not a boolean), or None when v
    is not one, is NaN/infinite, or is beyond float32's range (the kernels' type)."""
    if isinstance(v, (bool, np.bool_)):
        return None
    if isinstance(v, (int, np.integer)):
        try:
            f = float(v)
        except OverflowError:
            return None
        return f if abs(f) <= F32_MAX else None
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) and abs(f) <= F32_MAX else None
    return None


def as_int(v):
    """The int value of an integer (or an integral float: 4.0 -> 4), or None."""
    if isinstance(v, (bool, np.bool_)):
        return None
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)) and math.isfinite(float(v)) and float(v).is_integer():
        return int(v)
    return None


def _f32_hint(v) -> str:
    """' (beyond float32...)' when v is, or holds, a finite number too large for float32."""
    try:
        vals = np.asarray(v, dtype=np.float64).ravel() if not isinstance(v, (str, bytes, dict)) \
            else ()
    except (TypeError, ValueError, OverflowError):
        return ""
    if any(math.isfinite(x) and abs(x) > F32_MAX for x in vals[:4096]):
        return f" (beyond float32's range |x| <= {F32_MAX:.4g}, which the renderer computes in)"
    return ""


def _text_number_hint(v) -> str:
    if isinstance(v, str):
        try:
            float(v)
            return " (a quoted number is text in YAML; write it without quotes)"
        except ValueError:
            pass
    return ""


# ----------------------------------------------------------------------------- kinds

class Kind:
    """How one key's value is read: parse() returns the value in its model form or raises Invalid;
    expected() says what is allowed (messages and docs)."""

    what = "a value"

    def expected(self) -> str:
        return self.what

    def describe(self) -> str:
        """What is allowed, for the scene reference (defaults to expected())."""
        return self.expected()

    def parse(self, v):
        raise NotImplementedError

    def bad(self, v, hint=""):
        raise Invalid(f"expected {self.expected()}, got {show(v)}{hint or _f32_hint(v)}")

    def plain(self, v):
        return plain(v)


class Number(Kind):
    def __init__(self, lo=None, hi=None, lo_open=False, hi_open=False, unit=None):
        self.lo, self.hi, self.lo_open, self.hi_open, self.unit = lo, hi, lo_open, hi_open, unit

    def expected(self):
        cond = []
        if self.lo is not None:
            cond.append(f"{'>' if self.lo_open else '>='} {self.lo:g}")
        if self.hi is not None:
            cond.append(f"{'<' if self.hi_open else '<='} {self.hi:g}")
        return ("a number" + (" " + " and ".join(cond) if cond else "")
                + (f" ({self.unit})" if self.unit else ""))

    def parse(self, v):
        f = as_number(v)
        if f is None:
            self.bad(v, _text_number_hint(v))
        lo, hi = self.lo, self.hi
        if lo is not None and (f < lo or (self.lo_open and f == lo)):
            self.bad(v)
        if hi is not None and (f > hi or (self.hi_open and f == hi)):
            self.bad(v)
        return f


class Int(Kind):
    def __init__(self, lo, hi=None):
        self.lo, self.hi = lo, hi

    def expected(self):
        return f"an integer {self.lo}..{self.hi}" if self.hi is not None else f"an integer >= {self.lo}"

    def parse(self, v):
        i = as_int(v)
        if i is None or i < self.lo or (self.hi is not None and i > self.hi):
            self.bad(v, _text_number_hint(v))
        return i


class Choice(Kind):
    def __init__(self, options):
        self.options = tuple(options)

    def expected(self):
        return "one of " + ", ".join(str(o) for o in self.options)

    def parse(self, v):
        if isinstance(v, (bool, np.bool_)):
            self.bad(v)
        if all(isinstance(o, int) for o in self.options):
            i = as_int(v)
            if i is not None and i in self.options:
                return i
            self.bad(v, _text_number_hint(v))       # no "did you mean 8" for 48
        if isinstance(v, str) and v in self.options:
            return v
        self.bad(v, suggest(v, self.options) if isinstance(v, str) else "")


class Bool(Kind):
    what = "true or false"

    def parse(self, v):
        if isinstance(v, (bool, np.bool_)):
            return bool(v)
        self.bad(v)


class Text(Kind):
    def __init__(self, what="a string"):
        self.what = what

    def parse(self, v):
        if isinstance(v, str) and v.strip():
            return v
        self.bad(v)


def _seq(v):
    """v as a list when it is a list, tuple or 1-D array, else None."""
    if isinstance(v, (list, tuple)):
        return list(v)
    if isinstance(v, np.ndarray) and v.ndim == 1:
        return list(v)
    return None


class Vec(Kind):
    """n finite numbers -> float64 array."""

    def __init__(self, n=3, what=None):
        self.n = n
        self.what = what or ("3 numbers [x, y, z]" if n == 3 else f"{n} numbers")

    def parse(self, v):
        s = _seq(v)
        if s is None or len(s) != self.n:
            self.bad(v)
        vals = [as_number(x) for x in s]
        if any(x is None for x in vals):
            self.bad(v)
        return np.array(vals, dtype=np.float64)


class RGB(Kind):
    """A number >= 0 (grey) or 3 numbers >= 0 -> float64 array (3,)."""

    def __init__(self, what="a number >= 0 or a list of 3 numbers >= 0 (RGB)"):
        self.what = what

    def parse(self, v):
        f = as_number(v)
        if f is not None:
            if f < 0:
                self.bad(v)
            return np.full(3, f)
        s = _seq(v)
        if s is None or len(s) != 3:
            self.bad(v)
        vals = [as_number(x) for x in s]
        if any(x is None or x < 0 for x in vals):
            self.bad(v)
        return np.array(vals, dtype=np.float64)


class OrNull(Kind):
    def __init__(self, kind: Kind, meaning: str):
        self.kind, self.meaning = kind, meaning

    def expected(self):
        return f"{self.kind.expected()} or null ({self.meaning})"

    def describe(self):
        return f"{self.kind.describe()} or null ({self.meaning})"

    def parse(self, v):
        return None if v is None else self._inner(v)

    def _inner(self, v):
        try:
            return self.kind.parse(v)
        except Invalid as e:
            if e.sub:
                raise
            self.bad(v)


class OneOrList(Kind):
    """One value of `item`, or a list of exactly n of them (a list is returned as a list)."""

    def __init__(self, item: Kind, n: int, what: str):
        self.item, self.n, self.what = item, n, what

    def parse(self, v):
        s = _seq(v)
        if s is None:
            if isinstance(v, dict):
                self.bad(v)
            return self.item.parse(v)
        if len(s) != self.n:
            self.bad(v)
        return [self.item.parse(x) for x in s]


class TexSize(Kind):
    def __init__(self, hi):
        self.item = Int(1, hi)
        self.what = f"an integer 1..{hi} or [width, height]"

    def parse(self, v):
        s = _seq(v)
        if s is not None and len(s) == 2:
            return [self.item.parse(x) for x in s]
        if as_int(v) is not None:
            return self.item.parse(v)
        self.bad(v)


class Colors2(Kind):
    what = "a list of two colours [[r, g, b], [r, g, b]]"

    def __init__(self):
        self.rgb = RGB()

    def parse(self, v):
        s = _seq(v)
        if s is None or len(s) != 2:
            self.bad(v)
        out = []
        for i, c in enumerate(s):
            try:
                out.append(self.rgb.parse(c).tolist())
            except Invalid as e:
                raise Invalid(e.message, (i,)) from None
        return out


_SIZE = re.compile(r"^\s*([0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE]([+-]?[0-9]+))?\s*"
                   r"([kKmMgGtT]i?[bB]|[bB])?\s*$")
_UNITS = {"b": 1, "kb": 10 ** 3, "mb": 10 ** 6, "gb": 10 ** 9, "tb": 10 ** 12,
          "kib": 1 << 10, "mib": 1 << 20, "gib": 1 << 30, "tib": 1 << 40}


class ByteSize(Kind):
    """Bytes: a number >= 1, or text with a unit (B, KB/MB/GB/TB = 1000^n, KiB/MiB/GiB/TiB = 1024^n)."""

    what = "a size: bytes, or a number with a unit (KiB, MiB, GiB, TiB; KB, MB, GB, TB)"

    def parse(self, v):
        if isinstance(v, str):
            m = _SIZE.match(v)
            if not m:
                self.bad(v)
            num = float(m.group(1) + (f"e{m.group(2)}" if m.group(2) else ""))
            f = num * _UNITS[(m.group(3) or "b").lower()]
        else:
            f = as_number(v)
        if f is None or not math.isfinite(f) or f < 1 or f > 2.0 ** 62:
            self.bad(v)
        return int(f)


class Custom(Kind):
    """A key read by hand-written code (a section, a texture reference, a file path); parse()
    accepts what `accept` returns truthy for (for the Python constructors) and nothing else."""

    def __init__(self, what, accept=lambda v: False, convert=lambda v: v, doc=None):
        self.what, self._accept, self._convert, self._doc = what, accept, convert, doc

    def describe(self):
        return self._doc or self.what

    def parse(self, v):
        if self._accept(v):
            return self._convert(v)
        self.bad(v)


# ----------------------------------------------------------------------------- declarations

@dataclasses.dataclass(frozen=True)
class Key:
    """One scene key: its kind, default (REQUIRED when it must be given), one-line doc, and for
    typed sections (textures, primitives) the types it applies to."""
    kind: Kind
    default: object = REQUIRED
    doc: str = ""
    only: tuple = ()

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def default_value(self):
        """A fresh model value for the default."""
        return None if self.required else self.kind.parse(copy.deepcopy(self.default))


def key(kind: Kind, default=REQUIRED, doc: str = "", **field_kw):
    """A dataclass field declaring a scene key (its default is validated by its own kind)."""
    k = Key(kind, default, doc)
    meta = {"key": k}
    if k.required:
        return dataclasses.field(metadata=meta, **field_kw)
    value = k.default_value()
    if isinstance(value, (np.ndarray, list, dict)):
        return dataclasses.field(default_factory=lambda: copy.deepcopy(value), metadata=meta, **field_kw)
    return dataclasses.field(default=value, metadata=meta, **field_kw)


def keys_of(cls) -> dict:
    """{name: Key} of the key fields of a dataclass, in declaration order."""
    return {f.name: f.metadata["key"] for f in dataclasses.fields(cls) if "key" in f.metadata}


def coerce(obj, where: str | None = None, names=None):
    """Parse every key field of a dataclass instance in place (Python-constructor validation);
    a bad value raises SceneError keyed ``Where(name)``."""
    where = where or type(obj).__name__
    for name, k in keys_of(type(obj)).items():
        if names is not None and name not in names:
            continue
        try:
            setattr(obj, name, k.kind.parse(getattr(obj, name)))
        except Invalid as e:
            sub = "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in e.sub)
            raise SceneError(e.message, key=f"{where}({name}){sub}") from None
    return obj


def parse_arg(kind: Kind, value, where: str, name: str):
    """kind.parse(value) for one constructor argument; SceneError keyed ``Where(name)``."""
    try:
        return kind.parse(value)
    except Invalid as e:
        sub = "".join(f"[{s}]" if isinstance(s, int) else f".{s}" for s in e.sub)
        raise SceneError(e.message, key=f"{where}({name}){sub}") from None


# ----------------------------------------------------------------------------- strict model classes

_NAMES: dict = {}          # class -> its public names (checked on every attribute set)


def _public_names(cls) -> frozenset:
    names = _NAMES.get(cls)
    if names is None:
        found = set(getattr(cls, "__dataclass_fields__", {}))
        for c in cls.__mro__:
            found.update(k for k in vars(c) if not k.startswith("_"))
            found.update(getattr(c, "_extra_attrs", ()))
        names = _NAMES[cls] = frozenset(found)
    return names


def strict(cls):
    """Make a model class refuse what it does not declare: a keyword its constructor does not
    take (SceneError with "did you mean", like a scene key) and an attribute set that is neither
    a field nor declared (AttributeError: ``scene.ambient = 0.3`` would otherwise be ignored).
    Names starting with "_" stay free for the class's own caches. Hints: cls._attr_hints
    {name: text}."""
    init = cls.__init__
    import inspect
    params = inspect.signature(init).parameters
    takes = [p for p in params if p != "self" and params[p].kind in
             (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)]
    open_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())

    def __init__(self, *args, **kwargs):
        if not open_kw:
            for k in kwargs:
                if k not in takes:
                    hint = getattr(cls, "_attr_hints", {}).get(k) or suggest(k, takes)
                    raise SceneError(f'unknown keyword "{k}"{hint}; allowed: {", ".join(takes)}',
                                     key=cls.__name__)
        init(self, *args, **kwargs)

    __init__.__wrapped__ = init
    __init__.__doc__ = init.__doc__
    __init__.__signature__ = inspect.signature(init)
    cls.__init__ = __init__

    def __setattr__(self, name, value):
        if not name.startswith("_") and name not in _public_names(type(self)):
            allowed = sorted(n for n in getattr(type(self), "__dataclass_fields__", {})
                             if not n.startswith("_")) or sorted(_public_names(type(self)))
            hint = getattr(type(self), "_attr_hints", {}).get(name) or suggest(name, allowed)
            raise AttributeError(f'{type(self).__name__} has no attribute "{name}"{hint}; '
                                 f'its attributes: {", ".join(allowed)}')
        own_set(self, name, value)

    own_set = cls.__dict__.get("__setattr__", object.__setattr__)
    cls.__setattr__ = __setattr__
    return cls
