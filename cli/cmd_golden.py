"""raster golden check|update: regression images of the shipped scenes at a CI-friendly size."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import click

from . import dist
from .cmd_compare import THRESHOLD_HELP, compare_pixels, load_image
from .common import (CliFailure, FiniteFloat, check, echo_json, find_scenes, is_missing_asset,
                     loaded, maybe_compile_note, progress, repo_root_guess, scene_options, write_one)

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
@click.option("--max-rmse", type=FiniteFloat(0), default=0.01, show_default=True,
              help="Fail a scene if RMSE against its golden > X.")
@click.option("--min-psnr", type=FiniteFloat(), default=None, help="Fail a scene if PSNR < Y dB.")
@click.option("--max-pixels", type=click.IntRange(0), default=None,
              help="Fail a scene if more than N pixels differ by more than --threshold.")
@click.option("--threshold", type=FiniteFloat(0), default=1 / 255, show_default="1/255",
              help="Counted as changed (for --max-pixels and the report): " + THRESHOLD_HELP)
@click.option("--builtin/--no-builtin", default=None,
              help="Include the built-in default scene (as default.png). Default: when --scenes "
                   "is this checkout's scenes/ folder, or (check) the golden folder has a "
                   "default.png.")
@scene_options
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON.")
@dist.cluster_options
@dist.shard_option
def golden(action, golden_dir, old_golden_dir, diff_dir, scenes_dir, width, max_rmse, min_psnr,
           max_pixels, threshold, builtin, overrides, assets, as_json, workers, scheduler,
           scheduler_file, shard):
    """Render every scene under --scenes at a reduced size and compare it with (check) or write
    it as (update) its golden PNG. Scenes whose assets are missing are skipped with a note
    (--assets / RASTER_ASSETS apply). Exit status 1 if any scene fails.

    The folders are relative to the current directory: in your own project pass --scenes and
    --golden-dir (e.g. `raster golden check --scenes my_scenes --golden-dir my_goldens`).
    """
    golden_dir = old_golden_dir or golden_dir     # --dir: the name before 0.2

    root = Path(scenes_dir)
    if not root.is_dir():
        raise CliFailure(f"{root}: scenes folder not found (use --scenes DIR)", code=2)
    scenes = find_scenes(root)
    if not scenes:
        raise CliFailure(f"{root}: no *.yaml scenes found", code=2)
    gdir, ddir = Path(golden_dir), Path(diff_dir)
    if builtin is None:               # in your own folder the built-in scene is not yours to check
        shipped = root.resolve() == (repo_root_guess() / "scenes").resolve()
        builtin = shipped or (action == "check" and (gdir / "default.png").is_file())
    if builtin:
        scenes = [None] + scenes          # the built-in default scene, as default.png
    hint = _update_hint(click.get_current_context())
    if action == "update":
        gdir.mkdir(parents=True, exist_ok=True)
    d = dist.Dist(workers, scheduler, scheduler_file)
    names = {p: golden_name(p.relative_to(root)) if p is not None else "default.png" for p in scenes}
    scenes = dist.take_shard(scenes, shard, key=lambda p: names[p])
    results = []
    rendered = _render_goldens(scenes, names, gdir, overrides, assets, width, d, f"golden {action}")
    for path, (res, img8) in zip(scenes, rendered):
        results.append(res)
        if img8 is not None:
            _judge(action, res, img8, names[path], gdir, ddir, hint,
                   (max_rmse, min_psnr, max_pixels, threshold))
    known = set(names.values())
    stale = sorted(p.name for p in gdir.glob("*.png") if p.name not in known) if gdir.is_dir() else []
    counts = {s: sum(1 for r in results if r["status"] == s)
              for s in ("ok", "updated", "failed", "skipped")}
    if as_json:
        echo_json({"action": action, "dir": str(gdir), "diff_dir": str(ddir), "results": results,
                   "stale_goldens": stale, **counts})
    else:
        _print_report(action, results, stale, counts, gdir)
    return 1 if counts["failed"] else 0


def _judge(action, res, img8, name, gdir: Path, ddir: Path, hint, limits):
    """One rendered scene: write its golden (update) or compare it with its golden (check) under
    limits = (max_rmse, min_psnr, max_pixels, threshold) -> res["status"] (and the failure files)."""
    from rasterizer.core import metrics
    from rasterizer.frame import output

    max_rmse, min_psnr, max_pixels, threshold = limits
    gpath = gdir / name
    gw, gh = res.pop("_render")
    res.update(width=gw, height=gh, samples=res.pop("_samples"))
    if action == "update":
        write_one(gpath, lambda t: output.save_png8(t, img8))
        res["status"] = "updated"
        return
    if not gpath.is_file():
        res.update(status="failed", reason=f"no golden image {gpath} (run '{hint}')")
        _write_failure(ddir, name, img8, None, threshold, res)
        return
    actual = metrics.as_pixels(img8)
    try:
        ref = load_image(gpath)
        m = compare_pixels(actual, ref, threshold)
    except CliFailure as e:
        res.update(status="failed", reason=f"{e.message} (run '{hint}')")
        _write_failure(ddir, name, img8, None, threshold, res)
        return
    why = metrics.verdict(m, max_rmse, min_psnr, max_pixels)
    res.update({k: m[k] for k in ("rmse", "psnr", "max_abs", "pixels_over", "share_over")})
    if why:
        res.update(status="failed", reason="; ".join(why))
        _write_failure(ddir, name, img8, (actual, ref), threshold, res)
    else:
        res["status"] = "ok"


def _print_report(action, results, stale, counts, gdir: Path):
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


def _update_hint(ctx) -> str:
    """`raster golden update` with the options of this command that decide what it writes
    (folders, width, builtin, --set, --assets), as they were given."""
    import shlex
    from click.core import ParameterSource
    out = ["raster", "golden", "update"]
    for name, flag in (("scenes_dir", "--scenes"), ("golden_dir", "--golden-dir"),
                       ("old_golden_dir", "--golden-dir"), ("width", "--width"),
                       ("overrides", "--set"), ("assets", "--assets")):
        if ctx.get_parameter_source(name) != ParameterSource.COMMANDLINE:
            continue
        v = ctx.params[name]
        for item in (v if isinstance(v, (list, tuple)) else [v]):
            out += [flag, str(item)]
    if ctx.get_parameter_source("builtin") == ParameterSource.COMMANDLINE:
        out.append("--builtin" if ctx.params["builtin"] else "--no-builtin")
    return " ".join(shlex.quote(x) for x in out)


def _write_failure(ddir: Path, name: str, img8, pair, threshold, res):
    from rasterizer.frame.output import save_png8
    ddir.mkdir(parents=True, exist_ok=True)
    stem = name[:-4]
    actual = ddir / f"{stem}.actual.png"
    write_one(actual, lambda t: save_png8(t, img8))
    res["actual"] = str(actual)
    if pair is not None:
        diff = ddir / f"{stem}.diff.png"
        from rasterizer.core import metrics
        heat = metrics.heat_map(pair[0], pair[1], threshold)
        write_one(diff, lambda t: save_png8(t, heat))
        res["diff"] = str(diff)


def _stand_ins(sc) -> str:
    """The generated stand-in asset a scene (checked) would use
    (rasterizer.scene.asset_paths.GENERATED), or ""."""
    from rasterizer.scene.asset_paths import GENERATED
    for m in sc.object_materials():
        for t in m.textures():
            if t.path is not None and Path(t.path).resolve() in GENERATED:
                return f"spot/{Path(t.path).name}"
    return ""


def _render_goldens(scenes, names, gdir, overrides, assets, width, d, what):
    """-> [(result dict, uint8 image or None)] per scene, rendered at the golden size in this
    process or on the cluster; a scene that fails or lacks assets gets its status here."""
    import rasterizer
    from rasterizer.core.errors import RenderError, SceneError

    out = []
    todo = []                         # (index, scene, bundle, local files) for the cluster
    with progress() as bar:
        task = bar.add_task(what, total=len(scenes))
        for path in scenes:
            res = {"scene": str(path) if path is not None else "(built-in default)",
                   "golden": str(gdir / names[path])}
            out.append([res, None])
            try:
                sc = check(str(path) if path is not None else None, overrides, assets)
                stand_in = _stand_ins(sc)
                if stand_in:
                    res.update(status="skipped", reason=f"uses the packaged stand-in {stand_in} "
                               f"(generated, not the course's file the golden was made with; "
                               f"put the course's file on RASTER_ASSETS or --assets)")
                    continue
                gw, gh = golden_size(sc.render.width, sc.render.height, width)
                res["_render"], res["_samples"] = (gw, gh), sc.render.samples
                if d.enabled:
                    from rasterizer.scene.bundle import bundle_scene
                    b, local = bundle_scene(sc, assets)
                    todo.append((len(out) - 1, path, dist.resized(b, gw, gh), local))
                    continue
                sc = loaded(sc)
                sc.render = dataclasses.replace(sc.render, width=gw, height=gh)
                maybe_compile_note()
                out[-1][1] = rasterizer.Renderer(sc).render(encode8=True).image8
            except SceneError as e:
                msg = " ".join(str(e).split())
                res.update(status="skipped" if is_missing_asset(e) else "failed", reason=msg)
            except RenderError as e:
                res.update(status="failed", reason=" ".join(str(e).split()))
            finally:
                bar.advance(task)
    if todo:
        for i, r in dist.render_images(d, [(b, out[k][0]["scene"], local)
                                           for k, _, b, local in todo], what):
            k = todo[i][0]
            if r.get("ok"):
                out[k][1] = dist.decode_png(r["data"])
            else:
                out[k][0].update(status="failed", reason=r["error"])
    for res, img in out:
        if img is None:
            res.pop("_render", None)
            res.pop("_samples", None)
    return [tuple(x) for x in out]
