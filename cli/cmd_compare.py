"""raster compare: image metrics and a diff heat map."""
from __future__ import annotations

import math
from pathlib import Path

import click
import numpy as np

from .common import CliFailure, FiniteFloat, check_writable_file, echo_json, write_one

# heat-map colour ramp: black -> blue -> magenta -> orange -> yellow -> white
_RAMP_T = np.array([0.0, 0.2, 0.45, 0.7, 0.9, 1.0])
_RAMP_RGB = np.array([[0, 0, 0], [0.1, 0.15, 0.9], [0.85, 0.1, 0.75], [1.0, 0.45, 0.05],
                      [1.0, 0.95, 0.1], [1.0, 1.0, 1.0]])


def load_image(path) -> np.ndarray:
    """An image file (8/16-bit -> [0, 1]) or a .npy array, as float64 (H, W, C)."""
    p = Path(path)
    if not p.exists():
        raise CliFailure(f"{p}: file not found", code=2)
    if p.is_dir():
        raise CliFailure(f"{p}: is a directory, expected an image or .npy file", code=2)
    try:
        if p.suffix.lower() == ".npy":
            a = np.load(p, allow_pickle=False)
        else:
            import warnings

            import imageio.v3 as iio
            with warnings.catch_warnings():      # imageio's plugin probing warns on non-images
                warnings.simplefilter("ignore")
                a = iio.imread(p)
    except Exception as e:  # noqa: BLE001 - any decoder failure is "bad input"
        raise CliFailure(f"{p}: cannot read image: {' '.join(str(e).split()) or type(e).__name__}",
                         code=2) from None
    a = np.asarray(a)
    if a.dtype == np.uint8:
        f = a.astype(np.float64) / 255.0
    elif a.dtype == np.uint16:
        f = a.astype(np.float64) / 65535.0
    elif a.dtype == np.bool_ or np.issubdtype(a.dtype, np.number):
        f = a.astype(np.float64)
    else:
        raise CliFailure(f"{p}: unsupported pixel type {a.dtype}", code=2)
    if f.ndim == 2:
        f = f[..., None]
    if f.ndim != 3:
        raise CliFailure(f"{p}: expected a single (H, W) or (H, W, C) image, got shape {a.shape}",
                         code=2)
    return f


def _shape(a) -> str:
    return f"{a.shape[1]}x{a.shape[0]}x{a.shape[2]}"


def metrics(a, b, threshold=1 / 255) -> dict:
    """PSNR (peak 1.0), RMSE, max abs error, pixels whose max channel error > threshold."""
    if a.shape != b.shape:
        raise CliFailure(f"shape mismatch: {_shape(a)} vs {_shape(b)} (width x height x channels)",
                         code=2)
    d = np.abs(a - b)
    mse = float(np.mean(d * d)) if d.size else 0.0
    rmse = math.sqrt(mse)
    px = d.max(axis=2) if d.size else np.zeros(a.shape[:2])
    over = int(np.count_nonzero(px > threshold))
    n = px.size
    return {"width": int(a.shape[1]), "height": int(a.shape[0]), "channels": int(a.shape[2]),
            "rmse": rmse, "psnr": (math.inf if mse == 0 else 10 * math.log10(1.0 / mse)),
            "max_abs": float(d.max()) if d.size else 0.0, "threshold": float(threshold),
            "pixels_over": over, "share_over": over / n if n else 0.0, "pixels": int(n)}


def heat_map(a, b, threshold=1 / 255) -> np.ndarray:
    """uint8 RGB: pixels within threshold show A as a dim grey, others the colour ramp of their
    max channel error scaled to the largest error."""
    d = np.abs(a - b).max(axis=2)
    top = max(float(d.max()) if d.size else 0.0, threshold, 1e-12)
    t = np.clip(d / top, 0.0, 1.0)
    rgb = np.stack([np.interp(t, _RAMP_T, _RAMP_RGB[:, k]) for k in range(3)], axis=2)
    base = a[..., :3].mean(axis=2) if a.shape[2] >= 3 else a[..., 0]
    grey = np.clip(base, 0, 1)[..., None] * 0.3
    out = np.where((d > threshold)[..., None], rgb, grey)
    return (np.clip(out, 0, 1) * 255 + 0.5).astype(np.uint8)


def verdict(m, max_rmse=None, min_psnr=None, max_pixels=None) -> list[str]:
    """Reasons for failing (empty = within thresholds). No limit given = no pixel over threshold."""
    if max_rmse is None and min_psnr is None and max_pixels is None:
        max_pixels = 0
    why = []
    if max_rmse is not None and m["rmse"] > max_rmse:
        why.append(f"RMSE {m['rmse']:.6g} > {max_rmse:g}")
    if min_psnr is not None and m["psnr"] < min_psnr:
        why.append(f"PSNR {m['psnr']:.2f} dB < {min_psnr:g} dB")
    if max_pixels is not None and m["pixels_over"] > max_pixels:
        why.append(f"{m['pixels_over']} pixel(s) over the threshold > {max_pixels}")
    return why


def fmt_metrics(m) -> str:
    psnr = "inf" if math.isinf(m["psnr"]) else f"{m['psnr']:.2f}"
    return (f"PSNR {psnr} dB  RMSE {m['rmse']:.6f}  max abs {m['max_abs']:.6f}  "
            f"pixels over {m['threshold']:.4g}: {m['pixels_over']} ({m['share_over'] * 100:.3f}%)")


@click.command(short_help="Compare two images (PSNR, RMSE, changed pixels).")
@click.argument("a", type=click.Path(dir_okay=True))
@click.argument("b", type=click.Path(dir_okay=True))
@click.option("--diff", "diff_path", type=click.Path(dir_okay=False), default=None,
              help="Write a heat map of the per-pixel error to this PNG.")
@click.option("--max-rmse", type=FiniteFloat(0), default=None, help="Fail if RMSE > X.")
@click.option("--min-psnr", type=FiniteFloat(), default=None, help="Fail if PSNR < Y dB.")
@click.option("--max-pixels", type=click.IntRange(0), default=None,
              help="Fail if more than N pixels differ by more than --threshold.")
@click.option("--threshold", type=FiniteFloat(0), default=1 / 255, show_default="1/255",
              help="Per-pixel error (max over channels, values in [0, 1]) that counts as changed.")
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
def compare(a, b, diff_path, max_rmse, min_psnr, max_pixels, threshold, as_json):
    """Compare images A and B: PNG/JPEG/TIFF or anything imageio reads (8/16-bit scaled to
    [0, 1]), or .npy arrays (values as stored).

    Exit status 0 when within the limits, 1 outside, 2 on bad input. Without any of --max-rmse,
    --min-psnr, --max-pixels, every pixel must be within --threshold.
    """
    if diff_path is not None:
        diff_path = check_writable_file(diff_path, (".png",))
    ia, ib = load_image(a), load_image(b)
    m = metrics(ia, ib, threshold)
    why = verdict(m, max_rmse, min_psnr, max_pixels)
    if diff_path is not None:
        from rasterizer.output import write_png8
        heat = heat_map(ia, ib, threshold)
        write_one(diff_path, lambda t: write_png8(t, heat))
    if as_json:
        echo_json({"a": str(a), "b": str(b), **m, "identical": m["max_abs"] == 0.0,
                   "ok": not why, "failures": why,
                   "diff": str(diff_path) if diff_path is not None else None})
    else:
        click.echo(fmt_metrics(m) + ("  ok" if not why else "  FAIL: " + "; ".join(why)))
        if diff_path is not None:
            click.echo(f"diff: {diff_path}")
    return 1 if why else 0
