"""raster golden check|update: regression images of the shipped scenes at a CI-friendly size."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import click

from .cmd_compare import THRESHOLD_HELP, compare_pixels, load_image
from .common import (CliFailure, echo_json, find_scenes, finite_float, is_missing_asset, load,
                     maybe_compile_note, progress, scene_options, write_one)

GOLDEN_WIDTH = 160


def golden_name(rel: Path) -> str:
    return "__".join(rel.with_suffix("").parts) + ".png"


def golden_size(w, h, width=GOLDEN_WIDTH):
    gw = min(width, w)
    return gw, max(1, round(gw * h / w))


@click.command(short_help="Check or update the golden images of the shipped scenes.")
@click.argument("action", type=click.Choice(["check", "update"]))
@click.option("--golden-dir", "golden_dir", type=click.Path(file_okay=False),
              default="tests/golden", show_default=True,
              help="Folder of golden PNGs (<path with / -> __>.png).")
@click.option("--dir", "old_golden_dir", type=click.Path(file_okay=False), default=None, hidden=True)
@click.option("--diff-dir", type=click.Path(file_okay=False), default="tests/_failures",
              show_default=True, help="Where check writes <name>.actual.png / .diff.png on failure.")
@click.option("--scenes", "scenes_dir", type=click.Path(file_okay=False), default="scenes",
              show_default=True, help="Folder searched recursively for *.yaml scenes.")
@click.option("--width", type=click.IntRange(1, 16384), default=GOLDEN_WIDTH, show_default=True,
              help="Render width (height follows the scene's aspect; samples are kept).")
@click.option("--max-rmse", type=finite_float(0), default=0.01, show_default=True,
              help="Fail a scene if RMSE against its golden > X.")
@click.option("--min-psnr", type=finite_float(), default=None, help="Fail a scene if PSNR < Y dB.")
@click.option("--max-pixels", type=click.IntRange(0), default=None,
              help="Fail a scene if more than N pixels differ by more than --threshold.")
@click.option("--threshold", type=finite_float(0), default=1 / 255, show_default="1/255",
              help="Counted as changed (for --max-pixels and the report): " + THRESHOLD_HELP)
@click.option("--builtin/--no-builtin", default=True, show_default=True,
              help="Include the built-in default scene (as default.png).")
@scene_options
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON.")
def golden(action, golden_dir, old_golden_dir, diff_dir, scenes_dir, width, max_rmse, min_psnr,
           max_pixels, threshold, builtin, overrides, assets, as_json):
    """Render every scene under --scenes at a reduced size and compare it with (check) or write
    it as (update) its golden PNG. Scenes whose assets are missing are skipped with a note
    (--assets / RASTER_ASSETS apply). Exit status 1 if any scene fails.

    The folders are relative to the current directory: in your own project pass --scenes and
    --golden-dir (e.g. `raster golden check --scenes my_scenes --golden-dir my_goldens`).
    """
    golden_dir = old_golden_dir or golden_dir     # --dir: the name before 0.2
    import rasterizer
    from rasterizer import metrics, output
    from rasterizer.errors import RenderError, SceneError

    root = Path(scenes_dir)
    if not root.is_dir():
        raise CliFailure(f"{root}: scenes folder not found (use --scenes DIR)", code=2)
    scenes = find_scenes(root)
    if not scenes:
        raise CliFailure(f"{root}: no *.yaml scenes found", code=2)
    if builtin:
        scenes = [None] + scenes          # the built-in default scene, as default.png
    gdir, ddir = Path(golden_dir), Path(diff_dir)
    if action == "update":
        gdir.mkdir(parents=True, exist_ok=True)
    results = []
    with progress() as bar:
        task = bar.add_task(f"golden {action}", total=len(scenes))
        for path in scenes:
            name = golden_name(path.relative_to(root)) if path is not None else "default.png"
            gpath = gdir / name
            res = {"scene": str(path) if path is not None else "(built-in default)",
                   "golden": str(gpath)}
            results.append(res)
            bar.advance(task)
            try:
                sc = load(str(path) if path is not None else None, overrides, assets)
                gw, gh = golden_size(sc.render.width, sc.render.height, width)
                sc.render = dataclasses.replace(sc.render, width=gw, height=gh)
                maybe_compile_note()
                img8 = rasterizer.Renderer(sc).render(encode8=True).image8
            except SceneError as e:
                msg = " ".join(str(e).split())
                if is_missing_asset(e):
                    res.update(status="skipped", reason=msg)
                else:
                    res.update(status="failed", reason=msg)
                continue
            except RenderError as e:
                res.update(status="failed", reason=" ".join(str(e).split()))
                continue
            res.update(width=gw, height=gh, samples=sc.render.samples)
            if action == "update":
                write_one(gpath, lambda t: output.save_png8(t, img8))
                res["status"] = "updated"
                continue
            if not gpath.is_file():
                res.update(status="failed",
                           reason=f"no golden image {gpath} (run 'raster golden update')")
                _write_failure(ddir, name, img8, None, threshold, res)
                continue
            actual = metrics.as_pixels(img8)
            try:
                ref = load_image(gpath)
                m = compare_pixels(actual, ref, threshold)
            except CliFailure as e:
                res.update(status="failed", reason=f"{e.message} (run 'raster golden update')")
                _write_failure(ddir, name, img8, None, threshold, res)
                continue
            why = metrics.verdict(m, max_rmse, min_psnr, max_pixels)
            res.update({k: m[k] for k in ("rmse", "psnr", "max_abs", "pixels_over", "share_over")})
            if why:
                res.update(status="failed", reason="; ".join(why))
                _write_failure(ddir, name, img8, (actual, ref), threshold, res)
            else:
                res["status"] = "ok"
    known = {golden_name(p.relative_to(root)) if p is not None else "default.png" for p in scenes}
    stale = sorted(p.name for p in gdir.glob("*.png") if p.name not in known) if gdir.is_dir() else []
    counts = {s: sum(1 for r in results if r["status"] == s)
              for s in ("ok", "updated", "failed", "skipped")}
    if as_json:
        echo_json({"action": action, "dir": str(gdir), "diff_dir": str(ddir), "results": results,
                   "stale_goldens": stale, **counts})
    else:
        for r in results:
            line = f"{r['status']:<8} {r['scene']}"
            if "rmse" in r:
                psnr = "inf" if math.isinf(r["psnr"]) else f"{r['psnr']:.2f}"
                line += f"  RMSE {r['rmse']:.6f}  PSNR {psnr} dB  changed px {r['pixels_over']}"
            if r["status"] == "updated":
                line += f"  -> {r['golden']} ({r['width']}x{r['height']})"
            if r.get("reason"):
                line += f"  ({r['reason']})"
            if r.get("diff"):
                line += f"  diff {r['diff']}"
            click.echo(line)
        for s in stale:
            click.echo(f"note: {gdir / s} matches no scene (stale golden?)")
        parts = [f"{counts[k]} {k}" for k in ("ok", "updated", "failed", "skipped") if counts[k]]
        click.echo(f"golden {action}: " + ", ".join(parts))
    return 1 if counts["failed"] else 0


def _write_failure(ddir: Path, name: str, img8, pair, threshold, res):
    from rasterizer.output import save_png8
    ddir.mkdir(parents=True, exist_ok=True)
    stem = name[:-4]
    actual = ddir / f"{stem}.actual.png"
    write_one(actual, lambda t: save_png8(t, img8))
    res["actual"] = str(actual)
    if pair is not None:
        diff = ddir / f"{stem}.diff.png"
        from rasterizer import metrics
        heat = metrics.heat_map(pair[0], pair[1], threshold)
        write_one(diff, lambda t: save_png8(t, heat))
        res["diff"] = str(diff)
