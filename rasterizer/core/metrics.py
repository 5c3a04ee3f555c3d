"""Image metrics: the one implementation behind `raster compare`, `raster golden`, the accuracy
study and the benchmarks' image check.

Values are compared in the images' own units: two 8-bit (or two 16-bit) images are compared in
integer levels, so a one-level difference is exactly one level whatever the values (in floats,
33/255 - 32/255 exceeds 1/255 by an ulp while 101/255 - 100/255 does not). Anything else is
compared as float64 in [0, 1] (8/16-bit scaled, float as stored). Pixels that are NaN or
infinite in either image are counted and make every check fail: a gate must never pass on a
broken image. NumPy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_THRESHOLD = 1.0 / 255.0
INT_SCALES = {np.dtype(np.uint8): 255, np.dtype(np.uint16): 65535}

# error colour ramp (heat maps, colour bars): black -> blue -> magenta -> orange -> yellow -> white
RAMP_T = np.array([0.0, 0.2, 0.45, 0.7, 0.9, 1.0])
RAMP_RGB = np.array([[0, 0, 0], [0.1, 0.15, 0.9], [0.85, 0.1, 0.75], [1.0, 0.45, 0.05],
                     [1.0, 0.95, 0.1], [1.0, 1.0, 1.0]])


class ImageError(ValueError):
    """An image that cannot be compared (empty, complex, wrong rank, mismatched shapes)."""


@dataclass
class Pixels:
    """An image for comparison: data (H, W, C) as stored; scale 255 / 65535 for integer
    images (values / scale are in [0, 1]), None for float data."""
    data: np.ndarray
    scale: int | None = None

    @property
    def shape(self):
        return self.data.shape

    def unit(self) -> np.ndarray:
        """float64 values, integers scaled to [0, 1]."""
        d = self.data.astype(np.float64)
        return d / self.scale if self.scale else d


def as_pixels(a, what="image") -> Pixels:
    """Check and wrap an array: (H, W) or (H, W, C), real numbers, not empty."""
    a = np.asarray(a)
    if a.dtype.kind == "c":
        raise ImageError(f"{what}: complex pixel values ({a.dtype}) cannot be compared")
    if not (a.dtype == np.bool_ or np.issubdtype(a.dtype, np.number)):
        raise ImageError(f"{what}: unsupported pixel type {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise ImageError(f"{what}: expected a single (H, W) or (H, W, C) image, got shape {a.shape}")
    if a.size == 0:
        raise ImageError(f"{what}: empty image (shape {a.shape})")
    scale = INT_SCALES.get(a.dtype)
    return Pixels(a if scale else a.astype(np.float64), scale)


def shape_text(shape) -> str:
    return f"{shape[1]}x{shape[0]}x{shape[2]}"


def _check_shapes(a: Pixels, b: Pixels):
    if a.shape != b.shape:
        raise ImageError(f"shape mismatch: {shape_text(a.shape)} vs {shape_text(b.shape)} "
                         "(width x height x channels)")


def _common(a: Pixels, b: Pixels, rows=slice(None)):
    """(a values, b values, scale) of the rows `rows`: integer levels (int64) when both share an
    integer type, else float64 in [0, 1]."""
    _check_shapes(a, b)
    if a.scale and a.scale == b.scale:
        return a.data[rows].astype(np.int64), b.data[rows].astype(np.int64), a.scale
    ua, ub = a.data[rows].astype(np.float64), b.data[rows].astype(np.float64)
    return (ua / a.scale if a.scale else ua), (ub / b.scale if b.scale else ub), 1


BLOCK_VALUES = 1 << 20      # values per block of rows compared at once: the int64/float64 copies
                            # of two images are a few MiB at a time, whatever the image size


def row_blocks(shape):
    """Slices of rows holding about BLOCK_VALUES values each."""
    step = max(1, BLOCK_VALUES // max(1, shape[1] * shape[2]))
    return [slice(r, min(shape[0], r + step)) for r in range(0, shape[0], step)]


def _levels(threshold: float, scale: int) -> float:
    # a threshold meant as a whole number of levels (1/255 at 8 bits) must not miss by an ulp
    t = float(threshold) * scale
    r = round(t)
    return float(r) if abs(t - r) <= 1e-9 * max(1.0, abs(t)) else t


def compare(a, b, threshold=DEFAULT_THRESHOLD, mask=None) -> dict:
    """Metrics of a against b (arrays or Pixels). Errors are in [0, 1] units (8/16-bit
    differences divided by 255/65535); `threshold` likewise (per pixel, max over channels).
    -> width, height, channels, rmse, psnr (peak 1), max_abs, mean_abs, threshold, pixels_over,
    share_over, pixels, nonfinite (pixels NaN/inf in either image; excluded from the other
    numbers), levels (the threshold in the images' integer levels, or None), and with `mask`
    (H, W) bool also edge_rmse over the masked pixels."""
    a = a if isinstance(a, Pixels) else as_pixels(a, "A")
    b = b if isinstance(b, Pixels) else as_pixels(b, "B")
    _check_shapes(a, b)
    integer = bool(a.scale and a.scale == b.scale)
    scale = a.scale if integer else 1
    limit = _levels(threshold, scale) if scale > 1 else float(threshold)
    # floats: a difference equal to the threshold up to rounding does not count as over it
    cut = limit if scale > 1 else limit * (1 + 1e-9)
    over = n_ok = 0
    sq = total = 0 if integer else 0.0      # integers: exact sums of levels
    top = 0
    m = np.asarray(mask, bool) if mask is not None else None
    edge_sq, edge_n = 0.0, 0
    for rows in row_blocks(a.shape):        # a block of rows at a time (bounded temporaries)
        va, vb, _ = _common(a, b, rows)
        if integer:
            d = np.abs(va - vb)
            finite = np.ones(d.shape[:2], bool)
        else:
            finite = np.isfinite(va).all(axis=2) & np.isfinite(vb).all(axis=2)
            d = np.abs(va - vb) if finite.all() else np.abs(np.where(finite[..., None],
                                                                     va - vb, 0))
        del va, vb
        px = d.max(axis=2)
        over += int(np.count_nonzero((px > cut) & finite))
        n_ok += int(finite.sum())
        if integer:
            sq += int(np.sum(d * d))
            total += int(d.sum())
            top = max(top, int(d.max()))
        else:
            sq += float(np.sum(d * d))
            total += float(d.sum())
            top = max(top, float(d.max()))
        if m is not None:
            mb = m[rows] & finite
            du = d[mb] / scale if scale > 1 else d[mb]
            edge_sq += float(np.sum(du.astype(np.float64) ** 2))
            edge_n += du.size
    c = a.shape[2]
    pixels = a.shape[0] * a.shape[1]
    mse = sq / (scale * scale) / (n_ok * c) if n_ok else 0.0
    out = {"width": int(a.shape[1]), "height": int(a.shape[0]), "channels": int(c),
           "rmse": math.sqrt(mse), "psnr": math.inf if mse == 0 else 10 * math.log10(1.0 / mse),
           "max_abs": float(top) / scale,
           "mean_abs": total / scale / (n_ok * c) if n_ok else 0.0,
           "threshold": float(threshold), "pixels_over": over,
           "share_over": over / pixels, "pixels": int(pixels),
           "nonfinite": int(pixels - n_ok), "levels": limit if scale > 1 else None}
    if mask is not None:
        out["edge_rmse"] = math.sqrt(edge_sq / edge_n) if edge_n else None
    return out


def verdict(m, max_rmse=None, min_psnr=None, max_pixels=None) -> list[str]:
    """Reasons for failing (empty = within limits). No limit given = no pixel over threshold.
    Non-finite pixels always fail."""
    for name, v in (("max_rmse", max_rmse), ("min_psnr", min_psnr)):
        if v is not None and not math.isfinite(v):
            raise ImageError(f"{name} must be a finite number, got {v}")
    if max_rmse is None and min_psnr is None and max_pixels is None:
        max_pixels = 0
    why = []
    if m.get("nonfinite"):
        why.append(f"{m['nonfinite']} pixel(s) NaN or infinite")
    if max_rmse is not None and m["rmse"] > max_rmse:
        why.append(f"RMSE {m['rmse']:.6g} > {max_rmse:g}")
    if min_psnr is not None and m["psnr"] < min_psnr:
        why.append(f"PSNR {m['psnr']:.2f} dB < {min_psnr:g} dB")
    if max_pixels is not None and m["pixels_over"] > max_pixels:
        why.append(f"{m['pixels_over']} pixel(s) over the threshold > {max_pixels}")
    return why


def summary_text(m) -> str:
    psnr = "inf" if math.isinf(m["psnr"]) else f"{m['psnr']:.2f}"
    lv = f" ({m['levels']:g} level{'s' if m['levels'] != 1 else ''})" if m.get("levels") else ""
    bad = f"  non-finite {m['nonfinite']}" if m.get("nonfinite") else ""
    return (f"PSNR {psnr} dB  RMSE {m['rmse']:.6f}  max abs {m['max_abs']:.6f}  "
            f"pixels over {m['threshold']:.4g}{lv}: {m['pixels_over']} "
            f"({m['share_over'] * 100:.3f}%){bad}")


def error_colors(t) -> np.ndarray:
    """t in [0, 1] (any shape) -> float RGB (..., 3) on the error ramp."""
    t = np.clip(np.asarray(t, np.float64), 0.0, 1.0)
    return np.stack([np.interp(t, RAMP_T, RAMP_RGB[:, k]) for k in range(3)], axis=-1)


def error_map(a, b):
    """-> (per-pixel max channel |a - b| in [0, 1] units, non-finite mask), both (H, W)."""
    a = a if isinstance(a, Pixels) else as_pixels(a, "A")
    b = b if isinstance(b, Pixels) else as_pixels(b, "B")
    _check_shapes(a, b)
    d = np.empty(a.shape[:2], np.float64)
    bad = np.zeros(a.shape[:2], bool)
    for rows in row_blocks(a.shape):
        va, vb, scale = _common(a, b, rows)
        if scale == 1:
            bad[rows] = ~(np.isfinite(va).all(axis=2) & np.isfinite(vb).all(axis=2))
            va = np.where(bad[rows][..., None], 0, va)
            vb = np.where(bad[rows][..., None], 0, vb)
        e = np.abs(va - vb).max(axis=2).astype(np.float64)
        d[rows] = e / scale if scale > 1 else e
    return d, bad


def heat_map(a, b, threshold=DEFAULT_THRESHOLD, legend=True) -> np.ndarray:
    """uint8 RGB picture of the error: pixels within threshold show A as a dim grey, the others
    the ramp colour of their error scaled to the largest error, non-finite pixels pure red.
    legend: a colour bar under the map labelled in [0, 1] units (and 8-bit levels)."""
    pa = a if isinstance(a, Pixels) else as_pixels(a, "A")
    d, bad = error_map(pa, b)
    top = max(float(d.max()), float(threshold), 1e-12)
    img = np.empty(d.shape + (3,), np.uint8)
    for rows in row_blocks(pa.shape):       # float64 temporaries a block of rows at a time
        rgb = error_colors(d[rows] / top)
        u = np.nan_to_num(Pixels(pa.data[rows], pa.scale).unit(), nan=0.0, posinf=1.0,
                          neginf=0.0)
        base = u[..., :3].mean(axis=2) if u.shape[2] >= 3 else u[..., 0]
        grey = np.clip(base, 0, 1)[..., None] * 0.3
        out = np.where((d[rows] > threshold)[..., None], rgb, grey)
        out[bad[rows]] = (1.0, 0.0, 0.0)
        img[rows] = (np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8)
    return _with_colour_bar(img, top, threshold) if legend else img


def _with_colour_bar(img, top, threshold):
    """img with a strip below it: the ramp from 0 to `top`, its end values, and what the colours
    mean. PIL's built-in bitmap font (about 6 px per character)."""
    from PIL import Image, ImageDraw
    h, w = img.shape[:2]
    W = max(w, 330)
    pad, bar_h, line = 4, 10, 12
    canvas = np.full((h + 3 * pad + bar_h + 2 * line, W, 3), 24, np.uint8)
    canvas[:h, :w] = img
    x = np.linspace(0.0, 1.0, W - 2 * pad)
    canvas[h + pad:h + pad + bar_h, pad:W - pad] = (error_colors(x) * 255 + 0.5).astype(np.uint8)
    pic = Image.fromarray(canvas)
    draw = ImageDraw.Draw(pic)
    y = h + 2 * pad + bar_h - 2
    hi = f"{top:.4g} ({top * 255:.3g}/255)"
    draw.text((pad, y), "0", fill=(230, 230, 230))
    draw.text((W - pad - 6 * len(hi), y), hi, fill=(230, 230, 230))
    draw.text((pad, y + line), f"|A-B| max over channels, 1 = full scale; grey <= {threshold:.3g}",
              fill=(170, 170, 170))
    return np.asarray(pic)
