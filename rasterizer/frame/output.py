"""Image output: the scene's transfer (exposure, clamp, sRGB or linear) and image files.

save_* functions write one file at exactly the path given (the format from its extension), for
use inside an atomic.OutputSet; write_* functions are the same wrapped in atomic.write_file, so
nothing is ever half-written and an existing output survives any failure.
"""
import os
from pathlib import Path

import numpy as np

from rasterizer.tiles import encode
from rasterizer.core.atomic import write_file
from rasterizer.core.errors import RenderError
from rasterizer.core.jit import call
from rasterizer.core.limits import IMAGE_OUTPUTS as WRITABLE


class UnsupportedOutput(RenderError, ValueError):
    """An output file type this writer cannot produce (a usage error, not a runtime failure)."""


def encode8(color, color_space="srgb", exposure=0.0) -> np.ndarray:
    """Linear float (H, W, 3) -> uint8 (H, W, 3) with exposure (stops), clamp and transfer."""
    c = np.ascontiguousarray(color, dtype=np.float32)
    out = np.empty(c.size, np.uint8)
    scale = np.float32(2.0 ** exposure)
    if color_space == "srgb":
        call("resolve.encode_srgb8", encode.encode_srgb8, c.reshape(-1), scale, out,
             encode.SRGB8_BASE, encode.SRGB8_THR)
    else:
        call("resolve.encode_linear8", encode.encode_linear8, c.reshape(-1), scale, out)
    return out.reshape(c.shape)


def check_output_path(path, allowed=WRITABLE) -> Path:
    """Fail early (before rendering) on an output path that cannot be written.
    An unsupported extension is a ValueError (a usage error); folder problems are RenderErrors."""
    p = Path(path)
    ext = p.suffix.lower()
    if ext not in allowed:
        raise UnsupportedOutput(f"{p}: cannot write '{ext or 'no extension'}' files; "
                                f"allowed: {', '.join(allowed)}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise RenderError(f"{p}: output folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise RenderError(f"{p}: output folder {parent} is not writable")
    if p.is_dir():
        raise RenderError(f"{p}: is a directory, expected an output file path")
    return p


EIGHT_BIT = (".png", ".jpg", ".jpeg", ".tif", ".tiff")


def is_8bit(path) -> bool:
    """True when `path` gets the 8-bit transfer (PNG/JPEG/TIFF), so the renderer may encode it
    in its tile loop (Renderer.render(encode8=True))."""
    return Path(path).suffix.lower() in EIGHT_BIT


def save_image(path, color, color_space="srgb", exposure=0.0, rgb8=None):
    """Write a linear (H, W, 3) float image to exactly `path` (format from its extension).
    .npy and .exr keep float32 linear values (exposure applied, no clamp); PNG/JPEG/TIFF get
    the 8-bit transfer - `rgb8`, when given, is that image already encoded (Frame.image8: the
    same bytes as encode8)."""
    ext = Path(path).suffix.lower()
    if ext not in WRITABLE:
        raise UnsupportedOutput(f"cannot write '{ext or 'no extension'}' files; "
                                f"allowed: {', '.join(WRITABLE)}")
    if rgb8 is not None and ext in EIGHT_BIT:
        if ext == ".png":
            _save_png(path, rgb8)
            return
        import imageio.v3 as iio
        iio.imwrite(path, rgb8, extension=ext)
        return
    if ext == ".npy":
        save_array(path, np.asarray(color, dtype=np.float32) * np.float32(2.0 ** exposure))
        return
    if ext == ".png":       # Pillow directly, no imageio import on the common path
        _save_png(path, encode8(color, color_space, exposure))
        return
    import imageio.v3 as iio
    if ext == ".exr":
        data = np.asarray(color, dtype=np.float32) * np.float32(2.0 ** exposure)
        try:
            iio.imwrite(path, data, extension=".exr")
        except Exception as e:  # no EXR-capable plugin installed
            raise RenderError(f"cannot write EXR here ({type(e).__name__}); install an imageio "
                              "EXR plugin (e.g. imageio[freeimage]) or use .npy") from None
        return
    iio.imwrite(path, encode8(color, color_space, exposure), extension=ext)


def write_image(path, color, color_space=None, exposure=None, rgb8=None):
    """Write an image file atomically (nothing half-written, an existing file kept on failure),
    after checking the path (check_output_path); the format comes from the extension (see
    save_image). `color` is a Frame (its scene's colour space and exposure, and its 8-bit image
    when it has one) or a linear (H, W, 3) float array (color_space default "srgb", exposure 0).
    Returns the path written."""
    if hasattr(color, "color") and hasattr(color, "transfer"):          # a Frame
        frame = color
        color = frame.color
        color_space = frame.transfer[0] if color_space is None else color_space
        exposure = frame.transfer[1] if exposure is None else exposure
        if rgb8 is None and (color_space, exposure) == tuple(frame.transfer):
            rgb8 = frame.image8
    color_space = "srgb" if color_space is None else color_space
    exposure = 0.0 if exposure is None else exposure
    p = check_output_path(path)
    return write_file(p, lambda t: save_image(t, color, color_space, exposure, rgb8))


def save_array(path, array):
    """An exact array as .npy at exactly `path`."""
    with open(path, "wb") as f:
        np.save(f, np.asarray(array))


def _save_png(path, rgb8):
    # Pillow directly: imageio's plugin discovery costs ~35 ms per process for the same bytes
    # zlib level 1: 2.5x faster than the default 6 (16 vs 40 ms at 960x540), ~25 % larger files
    from PIL import Image
    Image.fromarray(np.ascontiguousarray(rgb8)).save(path, format="PNG", compress_level=1)


def visualise_aov(name, a) -> np.ndarray:
    """AOV -> uint8 RGB picture: depth near=bright, normal (n+1)/2, ids hashed to colours, alpha
    as grey."""
    if name == "depth":
        m = a > 0
        g = np.zeros(a.shape, np.float64)
        if m.any():
            lo, hi = a[m].min(), a[m].max()
            g[m] = 1.0 - (a[m] - lo) / (hi - lo) if hi > lo else 1.0
        return (np.repeat(g[..., None], 3, axis=2) * 255 + 0.5).astype(np.uint8)
    if name == "normal":
        v = np.where(np.any(a != 0, axis=2, keepdims=True), (a + 1) * 0.5, 0.0)
        return (np.clip(v, 0, 1) * 255 + 0.5).astype(np.uint8)
    if name == "triangle_id":
        h = (a.astype(np.uint64) * np.uint64(2654435761)) & np.uint64(0xFFFFFF)
        rgb = np.stack([(h >> np.uint64(s)) & np.uint64(255) for s in (16, 8, 0)], axis=2)
        rgb[a == 0] = 0
        return rgb.astype(np.uint8)
    if name == "uv":
        out = np.zeros(a.shape[:2] + (3,), np.float64)
        out[..., :2] = np.clip(a, 0, 1)
        return (out * 255 + 0.5).astype(np.uint8)
    if name == "position":
        m = np.any(a != 0, axis=2)
        out = np.zeros(a.shape, np.float64)
        if m.any():
            lo, hi = a[m].min(axis=0), a[m].max(axis=0)
            out[m] = (a[m] - lo) / np.where(hi > lo, hi - lo, 1)
        return (out * 255 + 0.5).astype(np.uint8)
    if name == "alpha":
        g = np.clip(np.asarray(a, np.float64), 0, 1)
        return (np.repeat(g[..., None], 3, axis=2) * 255 + 0.5).astype(np.uint8)
    raise ValueError(name)


def save_png8(path, rgb8):
    _save_png(path, rgb8)


def write_png8(path, rgb8):
    return write_file(path, lambda t: _save_png(t, rgb8))


def to_jsonable(o):
    """Plain JSON types for stats/results: numpy scalars and arrays become Python numbers and
    lists, paths strings, and non-finite floats null (JSON has no inf/NaN)."""
    import math
    if isinstance(o, dict):
        return {str(k): to_jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, set)):
        return [to_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return to_jsonable(o.tolist())
    if isinstance(o, np.generic):
        return to_jsonable(o.item())
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, (str, int, bool)) or o is None:
        return o
    if isinstance(o, os.PathLike):
        return str(o)
    return str(o)


def save_gif_frames(tmp, pngs, fps):
    """Assemble palette PNG frames into a GIF exactly as imageio's pillow plugin writes the RGB
    frames (same palettes, same bytes)."""
    import io

    from PIL import Image
    ims = []
    for data in pngs:
        im = Image.open(io.BytesIO(data))
        im.load()
        ims.append(im)
    ims[0].save(tmp, format="GIF", save_all=True, append_images=ims[1:],
                duration=max(1, round(1000 / fps)), loop=0)
