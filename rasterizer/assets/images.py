"""Image files and pixels: sRGB transfer functions, decoding (8/16-bit PNG, TIFF, JPEG, EXR, .npy),
header-only size checks, 8-bit texel tables and pixel normalisation to linear float32 (H, W, C).

Every image returned is float32, (H, W, C) with C in {1, 3, 4}, C-contiguous, linear values,
row 0 = top of the image (as stored in the file). Files are read through files.read_checked
(regular files within MAX_IMAGE_BYTES only). Pure NumPy: this module never imports numba.
"""
from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np

from rasterizer.core.arrays import owned
from rasterizer.core.errors import RenderError, SceneError
from rasterizer.core.files import BadFile, open_checked, read_checked
from rasterizer.core.limits import MAX_IMAGE_BYTES, MAX_SIZE


# ----------------------------------------------------------------------------- transfer functions

def srgb_to_linear(c) -> np.ndarray:
    """IEC 61966-2-1 sRGB decode, elementwise on values in [0, 1]:
    L = c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4.  Returns float64 (or the input's
    float dtype if it is float32)."""
    c = np.asarray(c)
    if c.dtype != np.float32:
        c = c.astype(np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4).astype(c.dtype)


def linear_to_srgb(x) -> np.ndarray:
    """IEC 61966-2-1 sRGB encode (inverse of srgb_to_linear), values clipped to [0, 1] first:
    c = 12.92·L if L <= 0.0031308 else 1.055·L^(1/2.4) − 0.055."""
    x = np.asarray(x)
    if x.dtype != np.float32:
        x = x.astype(np.float64)
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * np.maximum(x, 0.0031308) ** (1.0 / 2.4) - 0.055).astype(x.dtype)


# ----------------------------------------------------------------------------- image files

_ROWS_VALUES = 1 << 20             # values converted per block of rows (bounded float64 temporaries)
_TABLE_TEXELS = 1 << 12            # 8-bit images this large are converted by table look-up


def _normalise_pixels(arr: np.ndarray, srgb: bool, lookup: bool = True) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim == 4:              # animated / multi-page: first frame
        arr = arr[0]
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"unsupported image shape {arr.shape}")
    kind = arr.dtype.kind
    if kind not in "buif":
        raise ValueError(f"unsupported pixel type {arr.dtype}")
    scale = None
    if kind in "ui":
        if arr.dtype.itemsize == 1:
            scale = 255.0
        elif arr.dtype.itemsize == 2 or int(arr.max(initial=0)) <= 65535:
            scale = 65535.0                # 16-bit data (Pillow may hand it over as int32)
        else:
            scale = float(np.iinfo(arr.dtype).max)
    integer = kind in "bui"                # float files (EXR/float TIFF) are already linear
    h, w, c = arr.shape
    out = np.empty((h, w, 4 if c == 2 else c), np.float32)
    if lookup and arr.dtype == np.uint8 and h * w >= _TABLE_TEXELS:
        # elementwise, so each 8-bit code's value is the conversion below applied to that code:
        # look the codes up in _table8 (which is that conversion of 0..255), ~3x faster
        table = _table8(c, srgb)
        for k, src in enumerate((0, 0, 0, 1) if c == 2 else range(c)):
            out[:, :, k] = table[k][arr[:, :, src]]
        return out
    step = max(1, _ROWS_VALUES // (w * c))
    for r in range(0, h, step):            # elementwise, so blocks give the same values
        block = arr[r:r + step].astype(np.float64)
        if scale is not None:
            block = np.clip(block / scale, 0.0, 1.0)
        if c == 2:                         # grey + alpha -> RGBA
            block = np.concatenate([block[:, :, :1]] * 3 + [block[:, :, 1:]], axis=2)
        if srgb and integer:
            nc = 3 if block.shape[2] == 4 else block.shape[2]
            block[:, :, :nc] = srgb_to_linear(block[:, :, :nc])
        out[r:r + step] = block
    return out


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_depth(data: bytes) -> int | None:
    """Bits per sample of PNG bytes, from the IHDR chunk (None when not a PNG)."""
    if len(data) >= 29 and data[:8] == _PNG_SIGNATURE and data[12:16] == b"IHDR":
        return data[24]
    return None


def pil_pixels(im) -> np.ndarray:
    """A PIL image's pixels as a writable (H, W[, C]) array in a form Texture takes: palette
    ("P"/"PA") images through their palette to RGB or RGBA (with transparency), bilevel to grey,
    CMYK / YCbCr / LAB / HSV to RGB, premultiplied "La"/"RGBa" to straight alpha, 16-bit grey
    ("I;16*", or "I" within 0..65535) to uint16, "F" to float32; grey+alpha stays 2 channels."""
    mode = im.mode
    if mode in ("P", "PA"):
        im = im.convert("RGBA" if mode == "PA" or "transparency" in im.info else "RGB")
    elif mode == "1":
        im = im.convert("L")
    elif mode in ("CMYK", "YCbCr", "LAB", "HSV"):
        im = im.convert("RGB")
    elif mode in ("La", "RGBa"):
        im = im.convert(mode[0] + "A" if mode == "La" else "RGBA")
    a = np.array(im)
    if mode.startswith("I;16"):
        a = a.astype(np.uint16)
    elif mode in ("I", "I;32") or a.dtype.kind in "iu" and a.dtype.itemsize > 2:
        if a.size and (int(a.min()) < 0 or int(a.max()) > 65535):
            raise SceneError(f"a 32-bit integer image (PIL mode {mode}) with values outside "
                             f"0..65535 has no texture encoding; convert it to 8 or 16 bits",
                             key="Texture(image)")
        a = a.astype(np.uint16)
    return a


def decode_image(data: bytes, suffix: str) -> np.ndarray:
    """The pixels of image file bytes at their full depth: 16-bit PNGs with imagecodecs (libpng;
    Pillow reads 16-bit RGB as 8-bit), TIFF with imageio's tifffile plugin (16 bits kept), 8-bit
    PNG/JPEG/BMP with Pillow, anything else with imageio; .npy with NumPy (no pickles). Raises
    whatever the decoder raises (callers name the file)."""
    suffix = suffix.lower()
    if suffix == ".npy":
        return np.load(io.BytesIO(data), allow_pickle=False)
    if png_depth(data) == 16:
        import imagecodecs
        return imagecodecs.png_decode(data)
    if suffix in (".png", ".jpg", ".jpeg", ".bmp", ".gif"):
        # Pillow directly, every mode through pil_pixels: palette through its palette, CMYK
        # (print JPEGs) to RGB, bilevel to grey, the first frame of an animation; imageio would
        # give CMYK's four channels as RGBA. Also skips the ~130 ms of importing imageio.
        try:
            from PIL import Image
            with warnings.catch_warnings():     # sizes are checked by the budget, not Pillow
                warnings.simplefilter("ignore")
                limit, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None
                try:
                    with Image.open(io.BytesIO(data)) as im:
                        im.seek(0)
                        return np.array(im) if im.mode in ("L", "RGB", "RGBA") else pil_pixels(im)
                finally:
                    Image.MAX_IMAGE_PIXELS = limit
        except (MemoryError, SceneError):
            raise
        except Exception:       # anything unusual: imageio decides (and reports) below
            pass
    import imageio.v3 as iio
    with warnings.catch_warnings():          # imageio's plugin probing warns on non-images
        warnings.simplefilter("ignore")
        if suffix in (".tif", ".tiff"):
            return iio.imread(data, extension=suffix, plugin="tifffile")
        return iio.imread(data, extension=suffix or None)


def _read_pixels(path) -> np.ndarray:
    """Decode an image file read with read_checked; .npy files hold a float/uint array."""
    path = Path(path)
    try:
        data = read_checked(path, MAX_IMAGE_BYTES, "texture")
    except BadFile as e:
        raise RenderError(e.message, file=path) from None
    try:
        return decode_image(data, path.suffix)
    except MemoryError:
        raise
    except Exception as exc:
        hint = " (EXR needs an imageio EXR plugin, e.g. imageio[freeimage] or OpenEXR)" \
            if path.suffix.lower() == ".exr" else ""
        raise RenderError(f"cannot read image: {type(exc).__name__}: {exc}{hint}", file=path) from None


def _table8(channels: int, srgb: bool) -> np.ndarray:
    """(C, 256) float32: the exact per-channel values _normalise_pixels gives each 8-bit code."""
    ramp = np.repeat(np.arange(256, dtype=np.uint8)[None, :, None], channels, axis=2)
    return np.ascontiguousarray(_normalise_pixels(ramp, srgb, lookup=False)[0].T, dtype=np.float32)


def _as8(arr):
    arr = np.asarray(arr)
    if arr.ndim == 4:
        arr = arr[0]
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (1, 3, 4):
        return None
    return owned(arr)


def load_image8(path, srgb: bool = True):
    """The 8-bit form of an image file, or None when it is not 8-bit RGB(A)/grey:
    (uint8 (H, W, C) C-contiguous, (C, 256) float32 table) such that table[c, raw[..., c]] equals
    load_image(path, srgb)[..., c] exactly (the table is the same conversion applied to 0..255)."""
    try:
        arr = _as8(_read_pixels(path))
    except RenderError:
        return None
    if arr is None:
        return None
    return arr, _table8(arr.shape[2], srgb)


def load_image(path, srgb: bool = True) -> np.ndarray:
    """Read an image with imageio (PNG, JPEG, TIFF, BMP, ...; EXR if an EXR plugin is installed;
    .npy arrays with NumPy).

    8-bit data is divided by 255, 16-bit by 65535; if `srgb`, colour channels (not alpha) are then
    decoded with `srgb_to_linear`.  Float images are taken as linear and never decoded.  Grey images
    give C = 1, grey+alpha is expanded to RGBA.  Raises RenderError naming the file on failure
    (including a file that is not a regular file or is over MAX_IMAGE_BYTES).
    """
    path = Path(path)
    arr = _read_pixels(path)
    try:
        return _normalise_pixels(arr, srgb)
    except ValueError as exc:
        raise RenderError(str(exc), file=path) from None


def image_header(path):
    """(H, W, C) of an image file from its header (nothing decoded), or None when unknown.
    Raises BadFile for a file that is not a regular file within MAX_IMAGE_BYTES."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        with open_checked(path, MAX_IMAGE_BYTES, "texture") as f:
            try:
                fmt = np.lib.format
                version = fmt.read_magic(f)
                if hasattr(fmt, "_read_array_header"):      # older NumPy: any version
                    shape = fmt._read_array_header(f, version)[0]
                else:
                    shape = (fmt.read_array_header_1_0 if version == (1, 0)
                             else fmt.read_array_header_2_0)(f)[0]
            except Exception:
                return None
        shape = tuple(int(x) for x in shape)
        if len(shape) == 2:
            return shape + (1,)
        return shape if len(shape) == 3 else None
    from PIL import Image
    with open_checked(path, MAX_IMAGE_BYTES, "texture") as f:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                limit, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None   # we check the size
                try:
                    with Image.open(f) as im:
                        return int(im.size[1]), int(im.size[0]), len(im.getbands())
                finally:
                    Image.MAX_IMAGE_PIXELS = limit
        except Exception:
            return None


IMAGE_KINDS = "PNG, JPEG, TIFF, BMP, EXR with an imageio EXR plugin, or a .npy array"


def not_an_image(path) -> str | None:
    """None when `path` starts like an image this package decodes (Pillow's header reader,
    imageio's for the rest, e.g. EXR), else why not (load_scene and Texture(path) check it)."""
    path = Path(path)
    try:
        if image_header(path) is not None:
            return None
    except BadFile as e:
        return e.message
    if path.suffix.lower() == ".npy":
        return "is not a NumPy .npy array of shape (H, W) or (H, W, C)"
    try:
        import imageio.v3 as iio
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            iio.improps(read_checked(path, MAX_IMAGE_BYTES, "texture"),
                        extension=path.suffix.lower() or None)
        return None
    except Exception:
        pass
    with open_checked(path, MAX_IMAGE_BYTES, "texture") as f:
        head = f.read(8)
    for magic, kind in ((_PNG_SIGNATURE, "PNG"), (b"\xff\xd8\xff", "JPEG"), (b"GIF8", "GIF"),
                        (b"II*\0", "TIFF"), (b"MM\0*", "TIFF"), (b"BM", "BMP")):
        if head.startswith(magic):
            return f"starts like a {kind} file but cannot be read (truncated or corrupt)"
    return f"is not an image file (expected {IMAGE_KINDS})"


def oversized(path) -> str | None:
    """Why an image file is too large to be a texture (a side over MAX_SIZE, from its header,
    before anything is decoded: a 400 KB PNG can hold 20000 x 20000 pixels), else None."""
    try:
        hdr = image_header(path)
    except BadFile:
        return None
    if hdr is not None and max(hdr[0], hdr[1]) > MAX_SIZE:
        return (f"is {hdr[1]} x {hdr[0]} pixels; a texture side may be at most {MAX_SIZE} "
                f"pixels (limits.MAX_SIZE): scale the image down")
    return None


def to_rgb(img: np.ndarray) -> np.ndarray:
    """(H,W,C) -> (H,W,3) float32: grey is broadcast, alpha dropped."""
    img = np.asarray(img, dtype=np.float32)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img[:, :, :3])


def luminance(img) -> np.ndarray:
    """Height from a texture image: (H, W[, C]) -> (H, W) float32.  One channel is taken as is;
    RGB(A) gives the Rec. 709 luminance 0.2126·R + 0.7152·G + 0.0722·B of the (linear) values."""
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] < 3:
        return np.ascontiguousarray(img[:, :, 0], dtype=np.float32)
    rgb = img[:, :, :3].astype(np.float64)
    return np.ascontiguousarray(rgb @ np.array([0.2126, 0.7152, 0.0722]), dtype=np.float32)
