"""raster accuracy: what accuracy costs in time (sweep the accuracy knobs against a reference)."""
from __future__ import annotations

import click

from . import dist
from .common import (collect_overrides, comma_choices, echo_json, load, maybe_compile_note, note,
                     progress, scene_options)

KNOB_NAMES = ("samples", "shading", "filter", "interpolation", "coverage", "precision",
              "tessellation", "tangent_frame", "shadow_resolution", "shadow_pcf",
              "shadow_bias", "transparency")     # = accuracy.KNOBS (kept import-free)


parse_knobs = comma_choices(KNOB_NAMES, "knob", "allowed:")


@click.command(short_help="What accuracy costs in time: sweep accuracy knobs vs a reference.")
@click.argument("scene", type=click.Path(dir_okay=False))
@click.option("--knob", "knobs", multiple=True, callback=parse_knobs, metavar="NAME",
              help="Knob(s) to sweep (repeatable or comma-separated): " + ", ".join(KNOB_NAMES)
                   + ". Default: every knob that applies to the scene.")
@click.option("--out-dir", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Output folder (default ./accuracy-<scene stem>): accuracy.md, accuracy.json, "
                   "pareto.png, heat_<knob>_<setting>.png.")
@click.option("--out", "old_out_dir", type=click.Path(file_okay=False), default=None, hidden=True)
@scene_options
@click.option("--width", type=click.IntRange(1, 16384), default=None,
              help="Image width (same as --set render.width=N).")
@click.option("--height", type=click.IntRange(1, 16384), default=None,
              help="Image height (same as --set render.height=N).")
@click.option("--frames", type=click.IntRange(1), default=5, show_default=True,
              help="Timed frames per setting (after one untimed warm-up frame).")
@click.option("--rounds", type=click.IntRange(1), default=1, show_default=True,
              help="Time every setting in this many interleaved rounds of --frames frames (all "
                   "settings' renderers alive at once; steadier medians on a shared machine).")
@click.option("--analytic", is_flag=True,
              help="Also run the analytic references (coverage area, checkerboard integral, UV "
                   "projection, displaced-sphere silhouette) and print their tables.")
@click.option("--threads", type=click.IntRange(1), default=None,
              help="Render threads for the timed frames (default: all cores).")
@click.option("--cache-dir", type=click.Path(file_okay=False), default=None,
              help="Where reference images are cached (default: the user cache dir).")
@click.option("--no-cache", is_flag=True, help="Recompute the reference image (and re-cache it).")
@click.option("--json", "as_json", is_flag=True, help="Print the result document as JSON.")
@dist.cluster_options
def accuracy(scene, knobs, out_dir, old_out_dir, overrides, assets, width, height, frames,
             rounds, analytic, threads, cache_dir, no_cache, as_json, workers, scheduler,
             scheduler_file):
    """Sweep each accuracy knob of SCENE one setting at a time from the scene as written, time
    every setting (median frame time, JIT excluded) and measure its error against a reference
    with every knob at its most accurate setting (64 spp, bilinear, perspective-correct, fixed8,
    float64 shading, highest tessellation, per-pixel tangent frames, exact ray-cast shadows).
    The shadow knobs (map resolution, PCF, bias; scenes with a shadowed light) are measured
    against the scene as written with exact ray-cast visibility instead of shadow maps: image
    error plus the share of light-reached samples whose lit/shadowed state is wrong.

    Prints the Markdown table; writes accuracy.md, accuracy.json, pareto.png (needs matplotlib)
    and one heat map per setting ([reference | setting | |error| x 8]) into --out-dir.

    With --workers or --scheduler the reference and each setting are rendered as tasks on the
    cluster; times are then single-threaded frame times on the workers.
    """
    out_dir = out_dir or old_out_dir            # --out: the name before 0.2
    import accuracy as acc
    d = dist.Dist(workers, scheduler, scheduler_file)
    ov = collect_overrides(overrides, width, height)
    base = load(scene, ov, assets)            # --confine / --memory-limit apply here
    if not d.enabled:
        maybe_compile_note(quiet=as_json)
    with progress() as bar:
        task = bar.add_task("accuracy", total=None)

        def cb(done, total, what):
            bar.update(task, completed=done, total=total, description=f"accuracy: {what}")
        doc = acc.study(base, knobs=list(knobs) or None, out_dir=out_dir,
                        assets=assets, frames=frames, progress=cb, analytic=analytic,
                        cache_dir=cache_dir, use_cache=not no_cache,
                        threads=threads, rounds=rounds,
                        remote=dist.accuracy_remote(d, assets, scene) if d.enabled else None)
    if as_json:
        echo_json(doc)
    else:
        click.echo(acc.markdown_table(doc["rows"]))
        if doc.get("analytic"):
            click.echo("")
            click.echo(acc.analytic_markdown(doc["analytic"]))
    for k, why in doc["skipped"].items():
        note(f"skipped knob {k}: {why}")
    if doc["outputs"].get("plot_note"):
        note(doc["outputs"]["plot_note"])
    only_exact = doc.get("exact_transparency") and not doc["reference"].get("measured", True) \
        and not doc.get("exact_visibility")
    note(f"wrote {doc['outputs']['dir']}/ (accuracy.md, accuracy.json"
         + (", pareto.png" if doc["outputs"].get("plot") else "")
         + f", {len(doc['outputs']['heat_maps'])} heat maps); reference "
         + ("rendered (exact transparency)" if only_exact else
            "from cache" if _hit(doc) else "rendered and cached"))
    return 0


def _hit(doc) -> bool:
    """Whether every reference the study measured against came from the cache."""
    hits = [doc["reference"]["cache"]["hit"]] if doc["reference"].get("measured", True) else []
    if doc.get("exact_visibility"):
        hits.append(doc["exact_visibility"]["cache"]["hit"])
    return all(hits)
