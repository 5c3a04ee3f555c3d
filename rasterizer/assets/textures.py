"""Textures: the Texture object and its scene keys, mip chains and the reference sampler (image
files and sRGB decoding are in images.py, procedural patterns in procedural.py; both re-exported
here).

Every image this module returns is float32, shape (H, W, C) with C in {1, 3, 4}, C-contiguous,
linear values, **row 0 = top of the image** (as stored in the file).

UV convention (see README "Conventions"): u to the right, v = 0 at the BOTTOM row, v = 1 at the top.  Internally the
samplers work in "GL space" where t = v and GL row g counts from the bottom; array row = H − 1 − g.

`sample_reference` is the slow, obviously-correct oracle for the fast Numba sampler; its exact
formulas are in its docstring.  `Texture` is the model object scenes and the Python API share:
built from an (H, W[, C]) array, an image file or procedural parameters (`TEXTURE_KEYS` declares
every scene key of a texture once).  Files are read through `files.read_checked` (regular files
within MAX_IMAGE_BYTES only).  Pure NumPy: this module never imports numba.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rasterizer.assets import asset_cache as assetcache
from rasterizer.core import memo
from rasterizer.core.errors import RenderError, SceneError
from rasterizer.core.files import BadFile, check_file
from rasterizer.core.keys import (REQUIRED, Bool, Choice, Colors2, Custom, Int, Key, Number,
                                  TexSize, parse_arg, show, strict, suggest)
from rasterizer.assets.procedural import (PROCEDURAL, bricks_normal, checker, grid, noise,
                                          noise_height, waves)

__all__ = [
    "FILTERS", "WRAPS", "TEXTURE_TYPES", "srgb_to_linear", "linear_to_srgb", "load_image", "to_rgb",
    "checker", "grid", "noise_height", "noise", "bricks_normal", "waves", "luminance", "build_mips",
    "mip_sizes", "sample_reference", "Texture", "TEXTURE_KEYS", "PROCEDURAL_DEFAULTS", "image_header",
]

from rasterizer.core.limits import (F32_MAX, FILTERS, MAX_ANISOTROPY, MAX_IMAGE_BYTES, MAX_OCTAVES,
                                    MAX_SEED, MAX_SIZE, MAX_TEXTURE_SCALE, TEXTURE_TYPES, WRAPS)

_GENERATORS = (checker, grid, noise_height, noise, bricks_normal, waves)   # re-exported


from rasterizer.assets.images import (  # noqa: F401  (part of this module's API)
    IMAGE_KINDS, _PNG_SIGNATURE, _ROWS_VALUES, _as8, _normalise_pixels, _read_pixels, _table8, decode_image, image_header, linear_to_srgb, load_image, load_image8, luminance, not_an_image, oversized, pil_pixels, png_depth, srgb_to_linear, to_rgb)


from rasterizer.assets.sampler import build_mips, mip_sizes, sample_reference


# ----------------------------------------------------------------------------- scene keys

def _signature_defaults(fn) -> dict:
    return {n: p.default for n, p in inspect.signature(fn).parameters.items()
            if p.default is not inspect.Parameter.empty}


PROCEDURAL_DEFAULTS = {t: _signature_defaults(fn) for t, fn in PROCEDURAL.items()}
"""{type: {parameter: default}}: the defaults of procedural textures are the generators' own."""

_PROC = tuple(PROCEDURAL)

TEXTURE_KEYS = {
    "type": Key(Choice(TEXTURE_TYPES), "image",
                "an image file or a procedural pattern (bricks_normal: a tangent-space brick normal map; "
                "waves: height 0.5 + 0.5·sin(2π·scale·u or v); leaf: RGBA leaves, alpha 0 around "
                "them, for alpha masks)"),
    "file": Key(Custom("an image file path"), REQUIRED,
                "the image (PNG, JPEG, TIFF, BMP, GIF, ..., or a .npy array; palette images through "
                "their palette, CMYK to RGB, an animation's first frame; at most "
                f"{MAX_SIZE} pixels a side), found like mesh files",
                ("image",)),
    "srgb": Key(Bool(), True, "decode 8/16-bit sRGB-encoded colours to linear (float images are "
                "linear; normal and height maps are always read as linear data)", ("image",)),
    "size": Key(TexSize(MAX_SIZE), REQUIRED, "resolution in texels", _PROC),
    "scale": Key(Number(0, MAX_TEXTURE_SCALE, lo_open=True), REQUIRED,
                 "checks / grid cells / bricks across u / noise frequency / wave periods / "
                 "leaves across u", _PROC),
    "colors": Key(Colors2(), REQUIRED, "the two linear RGB colours (grid: background, lines; "
                  "leaf: veins, leaf)", ("checker", "grid", "noise", "leaf")),
    "line_width": Key(Number(0, 1, lo_open=True), REQUIRED, "line width as a fraction of a cell",
                      ("grid",)),
    "seed": Key(Int(0, MAX_SEED), REQUIRED, "lattice seed (deterministic)", ("noise",)),
    "octaves": Key(Int(1, MAX_OCTAVES), REQUIRED, "number of octaves", ("noise",)),
    "mortar": Key(Number(0, 0.5, lo_open=True, hi_open=True), REQUIRED,
                  "mortar width as a fraction of a brick", ("bricks_normal",)),
    "axis": Key(Choice(("u", "v")), REQUIRED, "the coordinate the waves run along", ("waves",)),
    "filter": Key(Choice(FILTERS), "bilinear", "nearest, bilinear, trilinear (mip-mapped, the "
                  "level from the uv derivatives; bump heights: one level for all three taps) or "
                  "anisotropic (up to max_anisotropy trilinear taps along the pixel's footprint); "
                  "displacement in mode geometry samples at vertices: nearest or bilinear only"),
    "wrap": Key(Choice(WRAPS), "repeat", "what lies outside [0, 1]"),
    "max_anisotropy": Key(Int(1, MAX_ANISOTROPY), 16, "filter anisotropic: the most trilinear "
                          "taps along one pixel's footprint (1: trilinear with the footprint's "
                          "major axis)"),
}
"""Every scene key of a texture. Procedural parameters take their defaults from the generator
signatures (PROCEDURAL_DEFAULTS); `only` lists the types a key belongs to."""

PARAM_KEYS = tuple(k for k, d in TEXTURE_KEYS.items() if set(d.only) & set(_PROC))


def texture_keys(ttype: str) -> tuple:
    """The keys a texture of type `ttype` accepts, in declaration order."""
    return tuple(k for k, d in TEXTURE_KEYS.items() if not d.only or ttype in d.only)


def procedural_params(ttype: str, given: dict, where="Texture") -> dict:
    """Complete, validated parameters of a procedural texture (defaults filled in)."""
    if ttype not in PROCEDURAL:
        raise SceneError(f"expected a procedural type ({', '.join(PROCEDURAL)}), got {show(ttype)}",
                         key=f"{where}(type)")
    allowed = [k for k in PARAM_KEYS if ttype in TEXTURE_KEYS[k].only]
    out = {}
    for k, v in (given or {}).items():
        if k not in allowed:
            raise SceneError(f'unknown parameter "{k}" for a {ttype} texture; allowed: '
                             f'{", ".join(allowed)}', key=f"{where}(params)")
        out[k] = parse_arg(TEXTURE_KEYS[k].kind, v, where, f"params.{k}")
    for k in allowed:
        if k not in out:
            out[k] = TEXTURE_KEYS[k].kind.parse(PROCEDURAL_DEFAULTS[ttype][k])
    return {k: out[k] for k in allowed}


# ----------------------------------------------------------------------------- Texture object

_ARRAY_KINDS = {np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float16), np.dtype(np.float32),
                np.dtype(np.float64)}


def _is_pil(a) -> bool:
    return type(a).__module__.startswith("PIL.") and hasattr(a, "mode") and hasattr(a, "getbands")


def _check_array(a, where="Texture", name="image") -> np.ndarray:
    """The texture array the renderer keeps: its own C-contiguous writable copy when the input is
    read-only, non-contiguous or a view (a PIL image, a read-only buffer, a slice), (H, W, 1|3|4)
    with grey+alpha expanded to RGBA; 16-bit integer data as uint16."""
    if _is_pil(a):
        a = pil_pixels(a)
    elif not isinstance(a, np.ndarray):
        try:
            a = np.asarray(a)
        except (TypeError, ValueError) as exc:
            raise SceneError(f"expected an (H, W, 1|3|4) array of uint8, uint16 or float, got "
                             f"{type(a).__name__} ({exc})", key=f"{where}({name})") from None
    if a.dtype not in _ARRAY_KINDS:
        raise SceneError(f"expected an (H, W, 1|3|4) array of uint8, uint16 or float, got dtype "
                         f"{a.dtype} (shape {a.shape})", key=f"{where}({name})")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim == 3 and a.shape[2] == 2:          # grey + alpha -> RGBA
        a = np.concatenate([a[:, :, :1]] * 3 + [a[:, :, 1:]], axis=2)
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or a.shape[0] == 0 or a.shape[1] == 0:
        raise SceneError(f"expected an (H, W, 1|2|3|4) array, got shape {a.shape}",
                         key=f"{where}({name})")
    if a.shape[0] > MAX_SIZE or a.shape[1] > MAX_SIZE:
        raise SceneError(f"expected at most {MAX_SIZE}x{MAX_SIZE} texels, got shape {a.shape}",
                         key=f"{where}({name})")
    if a.dtype.kind == "f":
        if not np.isfinite(a).all():
            raise SceneError(f"the {a.shape} array contains NaN or infinite values",
                             key=f"{where}({name})")
        big = float(np.abs(a).max(initial=0.0))
        if big > F32_MAX:
            raise SceneError(f"the {a.shape} array holds {big:.4g}, beyond float32's range "
                             f"(|x| <= {F32_MAX:.4g}), which the renderer computes in",
                             key=f"{where}({name})")
    # the copy rule: a Texture owns a copy of the caller's array (later writes never reach it)
    return np.array(a, order="C", copy=True)


def _nbytes(v) -> int:
    """Bytes of an array or of the arrays in a tuple/list (cache sizing)."""
    if isinstance(v, np.ndarray):
        return int(v.nbytes)
    return sum(_nbytes(x) for x in v) if isinstance(v, (tuple, list)) else 0


@strict
@dataclass(eq=False, init=False)
class Texture:
    """A texture: an image (a file or an array) or a procedural pattern.

        Texture(array)                      # (H, W[, 1|3|4]) uint8 / uint16 / float
        Texture("wood.png", srgb=True, filter="trilinear", wrap="repeat")
        Texture(type="checker", params={"scale": 4})

    uint8/uint16 data are scaled to [0, 1] and, with srgb (the default), decoded from sRGB to
    linear, exactly as an image file with the same pixels; float arrays are linear values.
    `image()` converts/loads/generates once and caches; `mips()` caches the chain.  A missing or
    corrupt file found only when `image()` runs raises RenderError.
    """
    name: str | None
    type: str
    path: Path | None
    params: dict
    srgb: bool
    filter: str
    wrap: str
    max_anisotropy: int
    _extra_attrs = ("srgb_given", "linear_of")

    def __init__(self, source=None, *, name=None, type=None, path=None, params=None, srgb=None,
                 filter=None, wrap=None, max_anisotropy=None):
        self._image = self._mips = self._image8 = self._array = self._linear = None
        self.name = name
        self.srgb_given = srgb is not None
        if source is not None:
            if type not in (None, "image") or path is not None or params:
                raise SceneError("give either an image (array or file) or type/path/params",
                                 key="Texture")
            if isinstance(source, (str, Path)) or hasattr(source, "__fspath__"):
                path = Path(source)
                try:
                    check_file(path, MAX_IMAGE_BYTES, "texture")
                except BadFile as e:
                    raise SceneError(f'"{path}" {e.message}' if not e.message.endswith("not found")
                                     else f'texture file not found: "{path}"', key="Texture(path)") from None
                why = not_an_image(path)
                if why is not None:
                    raise SceneError(f'"{path}" {why}; give an image file or an (H, W, C) array',
                                     key="Texture(path)")
                why = oversized(path)
                if why is not None:
                    raise SceneError(f'"{path}" {why}', key="Texture(path)")
            else:
                self._array = _check_array(source)
            type = "image"
        type = "image" if type is None else parse_arg(TEXTURE_KEYS["type"].kind, type, "Texture", "type")
        self.type = type
        self.path = Path(path) if path is not None else None
        self.params = dict(params or {})
        if type in PROCEDURAL:
            self.params = procedural_params(type, self.params)
        self.srgb = parse_arg(Bool(), TEXTURE_KEYS["srgb"].default if srgb is None else srgb,
                              "Texture", "srgb")
        self.filter = parse_arg(TEXTURE_KEYS["filter"].kind,
                                TEXTURE_KEYS["filter"].default if filter is None else filter,
                                "Texture", "filter")
        self.wrap = parse_arg(TEXTURE_KEYS["wrap"].kind,
                              TEXTURE_KEYS["wrap"].default if wrap is None else wrap, "Texture", "wrap")
        self.max_anisotropy = parse_arg(
            TEXTURE_KEYS["max_anisotropy"].kind, TEXTURE_KEYS["max_anisotropy"].default
            if max_anisotropy is None else max_anisotropy, "Texture", "max_anisotropy")

    @classmethod
    def from_mapping(cls, d: dict, where: str = "Texture") -> "Texture":
        """A texture from a scene file's texture mapping ({"file": ...} or {"type": ...})."""
        if not isinstance(d, dict):
            raise SceneError(f"expected a texture mapping, got {type(d).__name__}", key=where)
        ttype = parse_arg(TEXTURE_KEYS["type"].kind, d.get("type", "image"), where, "type")
        allowed = texture_keys(ttype)
        for k in d:
            if k not in allowed:
                raise SceneError(f'unknown key "{k}"{suggest(k, allowed)} for a texture of type '
                                 f'{ttype}; allowed: {", ".join(allowed)}', key=where)
        kw = {k: d[k] for k in ("filter", "wrap", "srgb") if k in d}
        if ttype == "image":
            if "file" not in d:
                raise SceneError('missing required key "file" for a texture of type image', key=where)
            return cls(d["file"], **kw)
        return cls(type=ttype, params={k: v for k, v in d.items() if k in PARAM_KEYS}, **kw)

    @property
    def array(self):
        """The array this texture was built from (None for files and procedural textures)."""
        return self._array

    def image(self) -> np.ndarray:
        if self._image is None:
            if self._array is not None:
                self._image = _normalise_pixels(self._array, self.srgb)
            elif self.type == "image":
                if self.path is None:
                    raise RenderError(f"texture {self.name!r} has no file")
                self._image = memo.cached(
                    memo.file_key("image", self.path, self.srgb),
                    lambda: self._on_disk("image", lambda: [load_image(self.path, self.srgb)])[0],
                    np.copy, _nbytes)
            elif self.type in PROCEDURAL:
                self._image = memo.cached(
                    self._procedural_key(),
                    lambda: self._on_disk("image", lambda: [_generate(self.type, self.params)])[0],
                    np.copy, _nbytes)
            else:
                raise RenderError(f"texture {self.name!r}: unknown type {self.type!r}")
        return self._image

    def image8(self):
        """(uint8 image, (C, 256) decode table) for 8-bit images (files and uint8 arrays), else
        None (see load_image8); lets single-level textures be sampled with a quarter of the memory."""
        if self.type != "image":
            return None
        if self._image8 is None:
            if self._array is not None:
                a8 = _as8(self._array)
                self._image8 = (a8, _table8(a8.shape[2], self.srgb)) if a8 is not None else ()
            elif self.path is not None:
                self._image8 = memo.cached(
                    memo.file_key("image8", self.path, self.srgb),
                    lambda: tuple(self._on_disk(
                        "image8", lambda: list(load_image8(self.path, self.srgb) or ()))),
                    lambda v: tuple(a.copy() for a in v), _nbytes)
            else:
                self._image8 = ()
        return self._image8 or None

    def mips(self) -> list[np.ndarray]:
        if self._mips is None:
            if self._array is not None:
                key = None
            elif self.type == "image":
                key = memo.file_key("mips", self.path, self.srgb) if self.path else None
            else:
                key = ("mips",) + self._procedural_key()
            make = (lambda: _fast_mips(self.image())) if key is None else \
                (lambda: self._on_disk("mips", lambda: _fast_mips(self.image())))
            self._mips = memo.cached(key, make, lambda v: [a.copy() for a in v], _nbytes)
        return self._mips

    def packed_mips(self, alloc=None):
        """(data, table) of this texture's mip chain packed flat (level 0 first), by the
        preparation kernels; a procedural texture's generator writes level 0 in place; data from
        alloc(count, dtype) when given (asset_cache.fetch_into)."""
        from rasterizer.assets import prep_kernels
        if self._array is None and self._image is None and self.type in PROCEDURAL:
            return prep_kernels.packed_procedural(self.type, self.params, alloc)
        return prep_kernels.packed_mips(self.image(), alloc)

    def content_key(self):
        """What this texture's texels are made from, for cache keys: its file's digest and srgb,
        its generator and parameters, or its array's bytes and srgb; None when that cannot be
        told (a file that cannot be read: loading it reports the error, nothing is cached)."""
        if self._array is not None:
            return ("array", np.asarray(self._array), self.srgb)
        if self.type == "image":
            digest = assetcache.file_digest(self.path) if self.path is not None else None
            return None if digest is None else ("file", digest, self.srgb)
        return self._procedural_key()

    def _on_disk(self, kind, make):
        """make() (a list of arrays) through the on-disk asset cache, keyed by this texture's
        file bytes or generator parameters (in-memory arrays are not cached)."""
        ck = self.content_key() if self._array is None else None
        return assetcache.fetch(None if ck is None else assetcache.key(kind, *ck), make)

    def _on_disk_into(self, kind, make):
        """_on_disk for a make(alloc) whose big array comes from alloc(count, dtype): made
        inside the cache entry's file (asset_cache.fetch_into)."""
        ck = self.content_key() if self._array is None else None
        return assetcache.fetch_into(None if ck is None else assetcache.key(kind, *ck), make)

    def _procedural_key(self):
        import json
        return ("procedural", self.type, json.dumps(self.params, sort_keys=True, default=str))

    def linear(self) -> "Texture":
        """This texture read as linear data (srgb off): itself when srgb is off, else a copy kept
        with this texture (for use as a normal or height map)."""
        if not self.srgb:
            return self
        if self._linear is None:
            t = Texture(name=f"{self.name} (linear)" if self.name else None, type=self.type,
                        path=self.path, params=self.params, srgb=False, filter=self.filter,
                        wrap=self.wrap, max_anisotropy=self.max_anisotropy)
            t._array = self._array
            t.linear_of = self
            self._linear = t
        return self._linear

    def __repr__(self):
        what = (f"array {self._array.shape} {self._array.dtype}" if self._array is not None
                else str(self.path) if self.type == "image" else f"{self.type} {self.params}")
        aniso = (f", max_anisotropy={self.max_anisotropy}" if self.filter == "anisotropic"
                 else "")
        return (f"Texture(name={self.name!r}, {what}, srgb={self.srgb}, filter={self.filter!r}, "
                f"wrap={self.wrap!r}{aniso})")


def _generate(kind, params):
    """A procedural texture, generated by its kernel (assets.prep_kernels) where it has one."""
    from rasterizer.assets.prep_kernels import generate
    return generate(kind, params)


def _fast_mips(img):
    """build_mips in kernels (assets.prep_kernels.build_mips: the same levels, bit for bit)."""
    from rasterizer.assets.prep_kernels import build_mips as kernel_mips
    return kernel_mips(img)
