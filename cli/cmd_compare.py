"""raster compare: image metrics and a diff heat map (rasterizer.core.metrics)."""
from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from .common import CliFailure, FiniteFloat, check_writable_file, echo_json, write_one

THRESHOLD_HELP = ("Per-pixel error (max over channels) that counts as changed, in [0, 1] units: "
                  "for two 8-bit images 1/255 is one level (compared in integers), for two "
                  "16-bit images 1/65535 is one level, for float data (.npy) it is the raw "
                  "difference; mixed inputs are compared as floats in [0, 1].")


def load_image(path):
    """An image file or a .npy array as rasterizer.core.metrics.Pixels (8/16-bit kept as
    integers), read through the checked reader (a FIFO or a device is refused, never waited on)."""
    from rasterizer.assets.textures import decode_image
    from rasterizer.core import metrics
    from rasterizer.core.files import BadFile, read_checked
    from rasterizer.core.limits import MAX_COMPARE_BYTES
    p = Path(path)
    try:
        data = read_checked(p, MAX_COMPARE_BYTES, "image")
    except BadFile as e:
        msg = "file not found" if e.message.endswith("not found") else e.message
        raise CliFailure(f"{p}: {msg}", code=2) from None
    try:
        a = decode_image(data, p.suffix)
    except MemoryError:
        raise
    except Exception as e:  # noqa: BLE001 - any decoder failure is "bad input"
        raise CliFailure(f"{p}: cannot read image: {' '.join(str(e).split()) or type(e).__name__}",
                         code=2) from None
    del data
    try:
        return metrics.as_pixels(a, str(p))
    except metrics.ImageError as e:
        raise CliFailure(str(e), code=2) from None


def compare_pixels(a, b, threshold):
    """rasterizer.core.metrics.compare with its errors as usage failures (exit 2)."""
    from rasterizer.core import metrics
    try:
        return metrics.compare(a, b, threshold)
    except metrics.ImageError as e:
        raise CliFailure(str(e), code=2) from None


@click.command(short_help="Compare two images (PSNR, RMSE, changed pixels).")
@click.argument("a", type=click.Path(dir_okay=True))
@click.argument("b", type=click.Path(dir_okay=True))
@click.option("--diff", "diff_path", type=click.Path(dir_okay=False), default=None,
              help="Write a heat map of the per-pixel error (with a colour scale) to this PNG.")
@click.option("--max-rmse", type=FiniteFloat(0), default=None, help="Fail if RMSE > X.")
@click.option("--min-psnr", type=FiniteFloat(), default=None, help="Fail if PSNR < Y dB.")
@click.option("--max-pixels", type=click.IntRange(0), default=None,
              help="Fail if more than N pixels differ by more than --threshold.")
@click.option("--threshold", type=FiniteFloat(0), default=1 / 255, show_default="1/255",
              help=THRESHOLD_HELP)
@click.option("--json", "as_json", is_flag=True, help="Print the metrics as JSON.")
def compare(a, b, diff_path, max_rmse, min_psnr, max_pixels, threshold, as_json):
    """Compare images A and B: PNG/JPEG/TIFF or anything imageio reads, or .npy arrays.
    RMSE, PSNR and max abs are in [0, 1] units (8/16-bit levels divided by 255/65535).

    Exit status 0 when within the limits, 1 outside (or when any pixel is NaN or infinite),
    2 on bad input. Without any of --max-rmse, --min-psnr, --max-pixels, every pixel must be
    within --threshold.
    """
    from rasterizer.core import metrics
    if diff_path is not None:
        diff_path = check_writable_file(diff_path, (".png",))
    ia, ib = load_image(a), load_image(b)
    m = compare_pixels(ia, ib, threshold)
    why = metrics.verdict(m, max_rmse, min_psnr, max_pixels)
    if diff_path is not None:
        from rasterizer.frame.output import save_png8
        heat = metrics.heat_map(ia, ib, threshold)
        write_one(diff_path, lambda t: save_png8(t, heat))
    if as_json:
        echo_json({"a": str(a), "b": str(b), **m, "identical": m["max_abs"] == 0.0
                   and not m["nonfinite"], "ok": not why, "failures": why,
                   "diff": str(diff_path) if diff_path is not None else None})
    else:
        click.echo(metrics.summary_text(m) + ("  ok" if not why else "  FAIL: " + "; ".join(why)))
        if diff_path is not None:
            click.echo(f"diff: {diff_path}")
    return 1 if why else 0
