"""render, render-batch, turntable, warmup."""
from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
import time
from pathlib import Path

import click

from . import dist
from .common import (IMAGE_OUTPUTS, CliFailure, FiniteFloat, check_writable_file,
                     collect_overrides, echo_json, find_scenes, is_missing_asset, is_tty, load,
                     maybe_compile_note, note, output_set, parse_aovs, progress, scene_label,
                     scene_options, shipped_scenes_dir, size_options, stdout_console, write_one)


# ----------------------------------------------------------------------------- helpers

def _validate_out(ctx, param, value):
    if value is not None and Path(value).suffix.lower() not in IMAGE_OUTPUTS:
        raise click.BadParameter(f"{value}: unsupported extension "
                                 f"'{Path(value).suffix or 'none'}'; use one of "
                                 f"{', '.join(IMAGE_OUTPUTS)}", ctx=ctx, param=param)
    return value


def aov_paths(out: Path, aov: str) -> tuple[Path, Path]:
    return out.with_name(f"{out.stem}.{aov}.png"), out.with_name(f"{out.stem}.{aov}.npy")


def _ms(s) -> str:
    return f"{s * 1000:.1f} ms"


def summary_line(scene, frame, out) -> str:
    r, st = scene.render, frame.stats
    t = st.get("timings", {})
    return (f"{r.width}x{r.height}  {r.samples} spp  {st.get('triangles_in', 0):,} triangles  "
            f"{st.get('samples_covered', 0):,} samples covered  frame {_ms(t.get('frame', 0.0))}  "
            f"JIT compile {st.get('jit_compile_s', 0.0):.2f} s / cache load "
            f"{st.get('jit_cache_load_s', 0.0):.2f} s  -> {out}")


def check_exr_support(out: Path):
    """Fail before rendering when no installed imageio plugin can write EXR."""
    import tempfile
    import warnings

    import numpy as np
    from rasterizer.frame import output
    from rasterizer.core.errors import RenderError
    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("ignore")          # imageio's plugin probing warns on the way
        try:
            output.write_image(Path(d) / "probe.exr", np.zeros((1, 1, 3), np.float32))
        except RenderError:
            raise RenderError(f"{out}: cannot write EXR here: no imageio plugin with EXR support is "
                              "installed (e.g. imageio's freeimage backend); write .npy for exact "
                              "float output") from None


def write_frame(staging, scene, frame, out: Path, aovs=()) -> dict:
    """Stage the colour image and the AOV files of one frame in an OutputSet;
    -> {aov: {png, npy}}."""
    from rasterizer.frame import output
    r = scene.render
    rgb8 = getattr(frame, "image8", None)
    # an 8-bit file from the frame's 8-bit image: its linear image is not read (nor made)
    color = None if rgb8 is not None and output.is_8bit(out) else frame.color
    staging.write(out, lambda t: output.save_image(t, color, r.color_space, r.exposure, rgb8))
    aov_out = {}
    for name in aovs:
        png, npy = aov_paths(out, name)
        arr = frame.aovs[name]
        staging.write(png, lambda t: output.save_png8(t, output.visualise_aov(name, arr)))
        staging.write(npy, lambda t: output.save_array(t, arr))
        aov_out[name] = {"png": str(png), "npy": str(npy)}
    return aov_out


def _explain_before(R) -> list[str]:
    eff = R.effects
    d = eff.as_dict()
    lines = ["effect set:",
             f"  projection {d['projection']}, cull {d['cull']}, samples {d['samples']}, "
             f"interpolation {d['interpolation']}, lights {d['lights']}",
             f"  attributes: {', '.join(d['attributes']) or '(none)'}; textures: "
             f"{'yes' if d['textures'] else 'no'}; mipmaps: {'yes' if d['mipmaps'] else 'no'}; "
             f"resolve: {'yes' if d['resolve'] else 'no'}; AOVs: {', '.join(d['aovs']) or '(none)'}"]
    for m in d["materials"]:
        extra = []
        if m["texture"]:
            extra.append(f"texture {m['texture']}/{m['wrap']}" + (" +mipmaps" if m["mipmaps"] else ""))
        if m["specular"]:
            extra.append("specular")
        if m["lights"]:
            extra.append(f"{m['lights']} lights")
        lines.append(f"  material {m['name']}: shader {m['shader']}, colour {m['color_source']}, "
                     f"attributes [{', '.join(m['attributes'])}]" + (", " + ", ".join(extra) if extra else ""))
    lines.append("stages that will run:")
    lines += [f"  {i + 1}. {s}" for i, s in enumerate(eff.stages())]
    return lines


def _explain_after(frame) -> list[str]:
    st = frame.stats
    lines = ["stages run: " + ", ".join(st.get("stages_run", []))]
    lines.append(f"kernel variants used ({len(st.get('kernels', []))}):")
    lines += [f"  {k}" for k in st.get("kernels", [])]
    return lines


# ----------------------------------------------------------------------------- render

@click.command(short_help="Render a scene to an image (plus optional AOVs).")
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
@click.option("-o", "--output", "out", default=None, callback=_validate_out, metavar="OUT",
              type=click.Path(dir_okay=False),
              help="Output file (.png .jpg .exr .npy .tif); default: the scene's render.output.")
@size_options
@scene_options
@click.option("--aov", "aov", multiple=True, callback=parse_aovs, metavar="LIST",
              help="Extra outputs, comma-separated: depth,normal,triangle_id,uv,position. Each writes "
                   "<out stem>.<aov>.png (visualised) and <out stem>.<aov>.npy (exact values).")
@click.option("--threads", type=click.IntRange(1), default=None, help="Number of render threads.")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success (errors still go to stderr).")
@click.option("--json", "as_json", is_flag=True, help="Print statistics and output paths as JSON.")
@click.option("--explain", is_flag=True,
              help="Print the effect set, the stages that will run and the kernel variants used.")
def render(scene, out, width, height, samples, overrides, assets, aov, threads, quiet, as_json,
           explain):
    """Render SCENE (a YAML file; default: the built-in scene) to OUT.

    \b
    Examples:
      raster render                                  # built-in scene -> render.png
      raster render scenes/lights.yaml -o lights.png --samples 16
      raster render scenes/normals.yaml --set camera.fov=30 --aov depth,normal
    """
    import rasterizer
    from rasterizer.core import jit
    from rasterizer.frame import output

    jit.init_target_without_blas()
    ov = collect_overrides(overrides, width, height, samples)
    sc = load(scene, ov, assets)
    out = Path(out if out is not None else sc.render.output)
    output.check_output_path(out)
    if out.suffix.lower() == ".exr":
        check_exr_support(out)
    prog = maybe_compile_note(quiet, [(scene, ov, assets)])
    R = rasterizer.Renderer(sc, aovs=aov)
    if prog is not None:
        from rasterizer.frame import precompile
        prog.set_total(precompile.expected_kernels(R))
    if explain and not as_json:
        click.echo("\n".join(_explain_before(R)))
    eight = output.is_8bit(out)
    frame = R.render(threads=threads, encode8=eight, linear=not eight)
    if prog is not None:
        prog.finish()
    with output_set() as st:
        aov_out = write_frame(st, sc, frame, out, aov)
    if as_json:
        echo_json({"scene": str(sc.path) if sc.path else None, "output": str(out),
                   "aov_outputs": aov_out, "width": sc.render.width, "height": sc.render.height,
                   "samples": sc.render.samples, "stats": frame.stats})
        return
    if explain:
        click.echo("\n".join(_explain_after(frame)))
    if not quiet:
        click.echo(summary_line(sc, frame, out))
        for name, p in aov_out.items():
            click.echo(f"  aov {name}: {p['png']}, {p['npy']}")


# ----------------------------------------------------------------------------- render-batch

def _batch_names(scenes) -> list[str]:
    stems = [Path(s).stem for s in scenes]
    out = []
    for s, stem in zip(scenes, stems):
        if stems.count(stem) > 1:
            p = Path(s).with_suffix("")
            parts = p.parts[1:] if p.anchor else p.parts     # never an absolute output name
            stem = "__".join(parts).lstrip("._") or stem
        out.append(stem)
    seen: dict = {}
    for i, n in enumerate(out):   # still clashing (same path twice): number them
        if n in seen:
            out[i] = f"{n}-{i}"
        seen[n] = i
    return out


@click.command("render-batch", short_help="Render several scenes into a folder.")
@click.argument("scenes", nargs=-1, required=True, type=click.Path())
@click.option("--out-dir", required=True, type=click.Path(file_okay=False),
              help="Folder for the images (<scene name>.png); created if missing.")
@size_options
@scene_options
@click.option("--threads", type=click.IntRange(1), default=None, help="Number of render threads.")
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON.")
@dist.cluster_options
@dist.shard_option
@dist.resume_option
def render_batch(scenes, out_dir, width, height, samples, overrides, assets, threads, as_json,
                 workers, scheduler, scheduler_file, shard, resume):
    """Render every SCENE (a file, or a folder: every *.yaml below it) into --out-dir,
    continuing past failures.

    Outputs are named <scene stem>.png; scenes that share a stem are named by their path with
    '/' replaced by '__' (a/x.yaml -> a__x.png). Prints a summary table at the end; exit status
    1 if any scene failed. Confined by default (--no-confine to lift it): scenes may read only
    files inside their folder and the asset folders.
    """
    click.get_current_context().meta.setdefault("raster_confine_default", True)
    d = dist.Dist(workers, scheduler, scheduler_file)
    scenes = dist.expand_scenes(scenes)
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CliFailure(f"{out_dir}: cannot create the output folder: {e.strerror or e}")
    ov = collect_overrides(overrides, width, height, samples)
    jobs = [(path, name, out_dir / f"{name}.png") for path, name in zip(scenes, _batch_names(scenes))]
    jobs = dist.take_shard(jobs, shard, key=lambda j: j[1])
    if not d.enabled:
        maybe_compile_note(specs=[(p, ov, assets) for p, _, _ in jobs])
    results, info = dist.render_batch(jobs, ov, assets, threads, d, resume, out_dir,
                                      _render_one)
    failed = [r for r in results if not r["ok"]]
    if as_json:
        echo_json({"results": results, "ok": len(results) - len(failed), "failed": len(failed),
                   **info})
    else:
        _batch_table(results)
        if d.enabled:
            w = info.get("workers", {})
            note(f"{len(w)} worker(s): " + ", ".join(
                f"{a} {v['frames']} scene(s) in {v['tasks']} task(s)"
                + ("" if v["connected"] else " (lost)") for a, v in w.items()))
    return 1 if failed else 0


def _render_one(sc, out, threads) -> dict:
    """One scene of a batch, in this process: render and write its image."""
    import rasterizer
    from rasterizer.frame import output
    eight = output.is_8bit(out)
    frame = rasterizer.Renderer(sc).render(threads=threads, encode8=True, linear=not eight)
    write_one(out, lambda t: output.save_image(t, None if eight else frame.color,
                                               sc.render.color_space, sc.render.exposure,
                                               frame.image8))
    st = frame.stats
    return {"ok": True, "stats": {"width": sc.render.width, "height": sc.render.height,
                                  "samples": sc.render.samples,
                                  "triangles": st.get("triangles_in", 0),
                                  "frame_ms": st.get("timings", {}).get("frame", 0.0) * 1000}}


def _batch_table(results):
    rows = []
    for r in results:
        if r.get("skipped"):
            rows.append(("skipped", r["scene"], f"{r['width']}x{r['height']}", str(r["samples"]),
                         f"{r['triangles']:,}", "", r["output"] + " (up to date)"))
        elif r["ok"]:
            rows.append(("ok", r["scene"], f"{r['width']}x{r['height']}", str(r["samples"]),
                         f"{r['triangles']:,}", f"{r['frame_ms']:.1f}", r["output"]))
        else:
            rows.append(("FAILED", r["scene"], "", "", "", "", r["error"]))
    head = ("status", "scene", "size", "spp", "triangles", "frame ms", "output / error")
    n_fail = sum(1 for r in results if not r["ok"])
    n_skip = sum(1 for r in results if r.get("skipped"))
    foot = f"{len(results) - n_fail - n_skip} rendered, {n_fail} failed" + (
        f", {n_skip} up to date" if n_skip else "")
    if is_tty(sys.stdout):
        from rich.table import Table
        t = Table(*head, title="render-batch", caption=foot)
        for row in rows:
            t.add_row(*row, style="red" if row[0] == "FAILED" else None)
        stdout_console().print(t)
        return
    widths = [max([len(h)] + [len(row[i]) for row in rows]) for i, h in enumerate(head[:-1])]
    def line(cells):
        return "  ".join(c.ljust(w) for c, w in zip(cells[:-1], widths)) + "  " + cells[-1]
    click.echo(line(head))
    for row in rows:
        click.echo(line(row))
    click.echo(foot)


# ----------------------------------------------------------------------------- turntable

@click.command(short_help="Render a camera orbit to a GIF or MP4.")
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
@click.option("--frames", default=36, show_default=True, type=click.IntRange(1, 10000),
              help="Number of frames.")
@click.option("-o", "--output", "out", required=True, type=click.Path(dir_okay=False),
              help="spin.gif or spin.mp4 (MP4 needs the imageio-ffmpeg package).")
@click.option("--fps", type=FiniteFloat(0.1, 240), default=24.0, show_default=True,
              help="Frames per second.")
@click.option("--degrees", type=FiniteFloat(), default=360.0, show_default=True,
              help="Total rotation over all frames.")
@size_options
@scene_options
@click.option("--threads", type=click.IntRange(1), default=None, help="Number of render threads.")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary.")
@dist.cluster_options
def turntable(scene, frames, out, fps, degrees, width, height, samples, overrides, assets, threads,
              quiet, as_json, workers, scheduler, scheduler_file):
    """Orbit the camera about the vertical axis (camera up) through its target.

    One renderer (buffers, compiled kernels) is reused for all frames (with --workers or
    --scheduler: one per worker, frames rendered in chunks and quantised for the GIF on the
    workers); the file is written only when every frame is done.
    """
    import numpy as np
    import rasterizer
    from rasterizer.core import transforms
    from rasterizer.frame import output

    d = dist.Dist(workers, scheduler, scheduler_file)
    out = check_writable_file(out, (".gif", ".mp4"))
    ext = out.suffix.lower()
    if ext == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise CliFailure(f"{out}: writing MP4 needs the imageio-ffmpeg package "
                         "(pip install imageio-ffmpeg); or write a .gif")
    ov = collect_overrides(overrides, width, height, samples)
    sc = load(scene, ov, assets)
    cam = sc.camera
    t0 = time.perf_counter()
    frame_s = 0.0
    info = {}
    pngs = None
    if d.enabled:
        pngs, frame_s, info = dist.turntable(d, sc, assets, frames, degrees, ext == ".gif",
                                             scene_label(scene))
    else:
        maybe_compile_note(quiet, [(scene, ov, assets)])
        R = rasterizer.Renderer(sc)
        images = []
        with progress() as bar:
            task = bar.add_task("turntable", total=frames)
            for i in range(frames):
                ang = math.radians(degrees) * i / frames
                c = dataclasses.replace(
                    cam, eye=transforms.orbit_eye(cam.eye, cam.target, cam.up, ang))
                f = R.render(camera=c, threads=threads, encode8=True, reuse=True, linear=False)
                frame_s += f.stats.get("timings", {}).get("frame", 0.0)
                images.append(f.image8.copy())
                bar.advance(task)
        stack = np.stack(images)
    def save(tmp):
        if ext == ".gif" and pngs is not None:
            output.save_gif_frames(tmp, pngs, fps)
        elif ext == ".gif":
            import imageio.v3 as iio
            iio.imwrite(tmp, stack, extension=".gif", plugin="pillow",
                        duration=max(1, round(1000 / fps)), loop=0)
        else:
            import imageio.v2 as iio2
            frames_rgb = stack if pngs is None else dist.decode_frames(pngs)
            iio2.mimwrite(tmp, list(frames_rgb), format="FFMPEG", fps=fps)
    write_one(out, save)
    total = time.perf_counter() - t0
    if as_json:
        echo_json({"output": str(out), "frames": frames, "width": sc.render.width,
                   "height": sc.render.height, "fps": fps, "seconds": total,
                   "frame_ms_mean": frame_s / frames * 1000, **info})
    elif not quiet:
        click.echo(f"{frames} frames {sc.render.width}x{sc.render.height} at {fps:g} fps, "
                   f"{frame_s / frames * 1000:.1f} ms/frame, {total:.2f} s total -> {out}")


# ----------------------------------------------------------------------------- warmup

@click.command(short_help="Precompile the kernel variants scenes need.")
@click.argument("scenes", nargs=-1, type=click.Path(dir_okay=False))
@scene_options
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary.")
def warmup(scenes, overrides, assets, as_json):
    """Render each SCENE once at 32x32 (keeping its samples) so every kernel variant it needs is
    compiled into the on-disk cache. Default: all shipped scenes (scenes/) plus the built-in scene.
    """
    import rasterizer
    from rasterizer.core import env as _env, jit
    from rasterizer.core.errors import RenderError, SceneError

    if scenes:
        todo = list(scenes)
    else:
        d = shipped_scenes_dir()
        todo = [None] + ([str(p) for p in find_scenes(d)] if d else [])
        where = (f"{len(todo) - 1} scene(s) under {d}" + ("" if d == Path.cwd() / "scenes" else
                 " (the checkout's scenes/: there is no scenes/ folder here)")) if d else \
            "no scenes/ folder here or in the checkout"
        note(f"warming up the built-in scene and {where}; name scenes to warm up others")
    ov = list(overrides) + ["render.width=32", "render.height=32"]
    done, skipped, failed = [], [], []
    before = set(jit.seen())
    maybe_compile_note(specs=[(s, ov, assets) for s in todo])
    with progress(transient=True) as bar:
        task = bar.add_task("warming up", total=len(todo))
        for s in todo:
            label = scene_label(s)
            try:
                sc = load(s, ov, assets)
                rasterizer.Renderer(sc).render(encode8=True)
                done.append(label)
            except SceneError as e:
                if is_missing_asset(e):
                    skipped.append(label)
                    note(f"skipped {label}: {' '.join(str(e).split())}")
                else:
                    failed.append(label)
                    note(f"failed {label}: {' '.join(str(e).split())}")
            except RenderError as e:
                failed.append(label)
                note(f"failed {label}: {' '.join(str(e).split())}")
            bar.advance(task)
    seen = jit.seen()
    waits = [k for k in seen if k not in before and k[0] == "precompile.helper"]
    new = [k for k in seen if k not in before and k[0] != "precompile.helper"]
    comp, load_s = jit.jit_times(new)
    wait_s = sum(seen[k]["seconds"] for k in waits)
    compiled = sum(1 for k in new if seen[k]["source"] == "compiled")
    info = {"cache_dir": _env.CACHE_DIR, "scenes": done, "skipped": skipped, "failed": failed,
            "variants": len(new), "compiled": compiled, "loaded_from_cache": len(new) - compiled,
            "compile_s": comp, "cache_load_s": load_s, "helper_process": bool(waits),
            "helper_wait_s": wait_s}
    if as_json:
        echo_json(info)
    else:
        click.echo(f"warmed up {len(done)} scene(s)"
                   + (f", skipped {len(skipped)}" if skipped else "")
                   + (f", {len(failed)} failed" if failed else ""))
        click.echo(f"kernel variants: {len(new)} ({compiled} compiled in {comp:.2f} s, "
                   f"{len(new) - compiled} loaded from cache in {load_s:.2f} s)"
                   + (f"; the helper process compiled the shading kernels (waited "
                      f"{wait_s:.2f} s for it)" if waits else ""))
        click.echo(f"cache dir: {_env.CACHE_DIR}")
    return 1 if failed else 0
