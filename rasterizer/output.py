"""Image output: the scene's transfer (exposure, clamp, sRGB or linear) and atomic file writes.

Nothing is ever half-written: data goes to a temporary file in the destination folder, which is
renamed over the target only when complete, so an existing output survives any failure.
"""
import os
import tempfile
from pathlib import Path

import numpy as np

from . import resolve
from .errors import RenderError
from .jit import call

from .limits import IMAGE_OUTPUTS as WRITABLE  # noqa: E402


class UnsupportedOutput(RenderError, ValueError):
    """An output file type this writer cannot produce (a usage error, not a runtime failure)."""


def encode8(color, color_space="srgb", exposure=0.0) -> np.ndarray:
    """Linear float (H, W, 3) -> uint8 (H, W, 3) with exposure (stops), clamp and transfer."""
    c = np.ascontiguousarray(color, dtype=np.float32)
    out = np.empty(c.size, np.uint8)
    scale = np.float32(2.0 ** exposure)
    if color_space == "srgb":
        call("resolve.encode_srgb8", resolve.encode_srgb8, c.reshape(-1), scale, out,
             resolve.SRGB8_BASE, resolve.SRGB8_THR)
    else:
        call("resolve.encode_linear8", resolve.encode_linear8, c.reshape(-1), scale, out)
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


def _atomic(path: Path, write):
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent or ".")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)       # mkstemp makes 0600; outputs get the usual mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_image(path, color, color_space="srgb", exposure=0.0):
    """Write a linear (H, W, 3) float image. .npy and .exr keep float32 linear values (exposure
    applied, no clamp); PNG/JPEG/TIFF get the 8-bit transfer."""
    p = check_output_path(path)
    ext = p.suffix.lower()
    if ext == ".npy":
        data = np.asarray(color, dtype=np.float32) * np.float32(2.0 ** exposure)
        _atomic(p, lambda t: np.save(open(t, "wb"), data))
        return p
    if ext == ".png":       # Pillow directly, no imageio import on the common path
        data = encode8(color, color_space, exposure)
        _atomic(p, lambda t: _save_png(t, data))
        return p
    import imageio.v3 as iio
    if ext == ".exr":
        data = np.asarray(color, dtype=np.float32) * np.float32(2.0 ** exposure)
        try:
            _atomic(p, lambda t: iio.imwrite(t, data, extension=".exr"))
        except RenderError:
            raise
        except Exception as e:  # no EXR-capable plugin installed
            raise RenderError(f"{p}: cannot write EXR here ({type(e).__name__}); install an "
                              "imageio EXR plugin (e.g. imageio[freeimage]) or use .npy") from None
        return p
    data = encode8(color, color_space, exposure)
    _atomic(p, lambda t: iio.imwrite(t, data, extension=ext))
    return p


def _save_png(path, rgb8):
    # Pillow directly: imageio's plugin discovery costs ~35 ms per process for the same bytes
    # zlib level 1: 2.5x faster than the default 6 (16 vs 40 ms at 960x540), ~25 % larger files
    from PIL import Image
    Image.fromarray(np.ascontiguousarray(rgb8)).save(path, format="PNG", compress_level=1)


def write_array(path, array):
    """Write an exact array (.npy) atomically."""
    p = Path(path)
    _atomic(p, lambda t: np.save(open(t, "wb"), np.asarray(array)))
    return p


def visualise_aov(name, a) -> np.ndarray:
    """AOV -> uint8 RGB picture: depth near=bright, normal (n+1)/2, ids hashed to colours."""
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
    raise ValueError(name)


def write_png8(path, rgb8):
    p = Path(path)
    _atomic(p, lambda t: _save_png(t, rgb8))
    return p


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
