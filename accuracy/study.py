"""The accuracy study: plan the sweep, render the reference (cached), time and score every distinct
configuration once, write accuracy.md, accuracy.json, pareto.png and the heat maps (atomically)."""
from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path

from rasterizer.core.atomic import write_file
from rasterizer.frame.output import to_jsonable

from .analytic import analytic_studies
from .knobs import (KNOBS, REFERENCE_SETTINGS, SCHEMA, apply_knob, config_key, plan_sweep,
                    reference_scene, settings_of)
from .shadows import EXACT_LABEL, SHADOW_KNOBS, wrong_share
from .measure import display, image_metrics, measure, measure_all, silhouette_mask
from .reference import default_cache_dir, load_cached, reference_key, render_reference, save_cached
from .report import heat_panel, markdown_document, pareto_front, plot_pareto, safe_name


def display_path(p) -> str:
    """A scene path as a reader wants it in a title: relative to the current folder when inside
    it, else the last two parts (never an absolute path of this machine)."""
    p = Path(p)
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return Path(*p.parts[-2:]).as_posix() if len(p.parts) > 1 else p.name


def write_text(path: Path, text: str):
    write_file(path, lambda t: Path(t).write_text(text, encoding="utf-8"))


def load(scene, overrides, assets):
    from rasterizer.scene import Scene, load_scene
    if isinstance(scene, Scene):
        if overrides:
            raise ValueError("overrides apply to a scene path or dict, not to a loaded Scene")
        return scene
    return load_scene(scene, overrides=list(overrides), assets=list(assets))

def study(scene, knobs=None, out_dir=None, overrides=(), assets=(), frames=5, progress=None, *,
          analytic=False, cache_dir=None, use_cache=True, heat_maps=True, threads=None,
          remote=None, rounds=1) -> dict:
    """Sweep the accuracy knobs of `scene` (path, dict or loaded Scene) and write the outputs.

    knobs: names from KNOBS (None = all that apply to the scene); out_dir: default
    ./accuracy-<scene stem>; frames: timed frames per setting (after one warm-up frame);
    progress(done, total, label): optional callback; analytic: also run `analytic_studies`;
    cache_dir: where reference images are cached (default: the user cache dir), use_cache=False
    recomputes (and rewrites) it; threads: render threads (None = numba's default);
    remote(base, reference, configs, frames): optional, renders elsewhere (e.g. on a Dask
    cluster) the reference (when `reference`, else None) and every configuration (a list of
    [(knob, value)] changes applied to the base scene) -> (reference dict or None, [measure()
    results]), called once before the sweep.
    rounds: > 1 times every configuration in that many interleaved rounds of `frames` frames
    (all Renderers alive at once; accuracy.measure.measure_all).
    Returns the JSON document written to accuracy.json.
    """
    t_start = time.perf_counter()
    if knobs is None or len(knobs) == 0:
        knobs = list(KNOBS)
    knobs = list(dict.fromkeys(knobs))
    bad = [k for k in knobs if k not in KNOBS]
    if bad:
        raise ValueError(f"unknown knob {bad[0]!r}; allowed: {', '.join(KNOBS)}")
    frames = int(frames)
    if frames < 1:
        raise ValueError("frames must be >= 1")
    base = load(scene, overrides, assets)
    if isinstance(scene, (str, os.PathLike)):
        stem, label = Path(scene).stem, display_path(scene)
    else:
        stem = base.path.stem if base.path is not None else "scene"
        label = display_path(base.path) if base.path is not None else "(scene dict)"
    out = Path(out_dir) if out_dir is not None else Path.cwd() / f"accuracy-{stem}"
    out.mkdir(parents=True, exist_ok=True)

    plan, skipped = plan_sweep(base, knobs)
    variants, order, plan_cfg, cfg_changes = {}, [], [], {}
    for knob, lab, changes in plan:
        sc = copy.deepcopy(base)
        for k, v in changes:
            apply_knob(sc, k, v)
        cfg = config_key(sc)
        plan_cfg.append(cfg)
        if cfg not in variants:
            variants[cfg] = (sc, f"{knob}={lab}" if knob != "baseline" else "baseline")
            cfg_changes[cfg] = list(changes)
            order.append(cfg)
    shadow_rows = any(k in SHADOW_KNOBS for k, _, _ in plan)
    need_main = any(k not in SHADOW_KNOBS and k != "baseline" for k, _, _ in plan)
    total = len(order) + int(need_main) + int(shadow_rows) + (1 if analytic else 0)
    done = [0]

    def tick(what):
        if progress is not None:
            progress(done[0], total, what)

    def kind_of(knob):
        """Which reference a row is measured against: the converged one, or (shadow knobs, and
        the baseline of a study of shadow knobs only) the scene with exact visibility."""
        return "exact_visibility" if knob in SHADOW_KNOBS or not need_main else "converged"

    def cached_reference(ref_sc, key, what):
        cpath = cdir / f"reference-{key[:24]}.npz"
        ref = load_cached(cpath) if use_cache else None
        hit = ref is not None
        if ref is None and remote_ref.get(what) is not None:
            ref = remote_ref[what]
        if ref is None:
            ref = render_reference(ref_sc)
        if not hit:
            try:
                save_cached(cpath, ref)
            except OSError:
                pass
        return ref, hit, cpath

    # --- references (cached)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = reference_key(base, overrides)
    vkey = reference_key(base, overrides, exact_visibility=True)
    refs, remote_ref, remote_measured = {}, {}, None
    ref_sc = reference_scene(base)
    if remote is not None:
        cpath = cdir / f"reference-{key[:24]}.npz"
        want = need_main and (not use_cache or load_cached(cpath) is None)
        remote_ref["converged"], remote_measured = remote(
            base, want, [cfg_changes[c] for c in order], frames)
        remote_measured = dict(zip(order, remote_measured))
    if need_main:
        tick("reference")
        ref, hit, cpath = cached_reference(ref_sc, key, "converged")
        refs["converged"] = {"ref": ref, "hit": hit, "path": cpath,
                             "seconds": ref.get("seconds")}
        done[0] += 1
    if shadow_rows or not need_main:
        tick("exact visibility reference")
        ref, hit, cpath = cached_reference(copy.deepcopy(base), vkey, "exact_visibility")
        refs["exact_visibility"] = {"ref": ref, "hit": hit, "path": cpath,
                                    "seconds": ref.get("seconds")}
        done[0] += 1
    ref_settings_eff = settings_of(ref_sc)
    ref_spp = ref_sc.render.samples
    del ref_sc
    r0 = base.render
    for R_ in refs.values():
        R_["disp"] = display(R_["ref"]["color"], r0.exposure)
        R_["mask"] = silhouette_mask(R_["ref"]["triangle_id"], R_["ref"]["object_id"],
                                     R_["ref"]["depth"])
    vstates = refs.get("exact_visibility", {}).get("ref")
    kinds = {}                           # config -> reference kinds its rows are measured against
    for (knob, _, changes), cfg in zip(plan, plan_cfg):
        kinds.setdefault(cfg, set()).add(kind_of(knob))

    # --- sweep (each distinct configuration once; its scene copy is dropped afterwards)
    measured = {}
    batch = {}
    if remote_measured is None and rounds > 1:
        tick(f"{len(order)} configurations, {rounds} interleaved rounds")
        scs = [(variants[c][0], vstates if "exact_visibility" in kinds[c] else None)
               for c in order]
        batch = dict(zip(order, measure_all(scs, frames, rounds, threads)))
        del scs
    for i, cfg in enumerate(order):
        sc, what = variants.pop(cfg)
        tick(what)
        st = vstates if "exact_visibility" in kinds[cfg] else None
        if remote_measured is not None:
            m = remote_measured[cfg]
        elif cfg in batch:
            m = batch.pop(cfg)
        else:
            m = measure(sc, frames, threads, states=st)
        disp = display(m.pop("color"), r0.exposure)
        m["metrics"], m["heat"] = {}, {}
        for kind in kinds[cfg]:
            R_ = refs[kind]
            m["metrics"][kind] = image_metrics(disp, R_["disp"], mask=R_["mask"])
            if heat_maps:
                m["heat"][kind] = heat_panel(R_["disp"], disp, r0.color_space)
        m["settings"] = settings_of(sc)
        del sc
        m["config_id"] = i
        measured[cfg] = m
        done[0] += 1
    base_cfg = config_key(base)
    t_base = measured[base_cfg]["time_ms"]
    rows = []
    for (knob, lab, changes), cfg in zip(plan, plan_cfg):
        m = measured[cfg]
        kind = kind_of(knob)
        mt = m["metrics"][kind]
        name = ("heat_baseline.png" if knob == "baseline"
                else f"heat_{safe_name(knob)}_{safe_name(lab)}.png")
        row = {"knob": knob, "setting": lab,
               "label": "baseline" if knob == "baseline" else f"{knob}={lab}",
               "changes": {k: v for k, v in changes}, "settings": m["settings"],
               "is_baseline": cfg == base_cfg, "config_id": m["config_id"],
               "reference": kind,
               "time_ms": m["time_ms"], "times_ms": m["times_ms"], "prepare_ms": m["prepare_ms"],
               "relative_time": m["time_ms"] / t_base if t_base else None,
               "rmse": mt["rmse"], "psnr": mt["psnr"], "max_abs": mt["max_abs"],
               "share_over": mt["share_over"], "edge_rmse": mt.get("edge_rmse"),
               "triangles": m["triangles"], "heat_map": name if heat_maps else None}
        for k in ("maps_reused_ms", "shadow_maps_ms"):
            if k in m:
                row[k] = m[k]
        if kind == "exact_visibility":
            row["lit_wrong"] = m.get("lit_wrong")
        if knob == "tessellation":
            row["changes"] = {"subdivisions": changes[0][1][0], "budget_px": changes[0][1][1]}
        rows.append(row)
        if heat_maps:
            from rasterizer.frame.output import write_png8
            write_png8(out / name, m["heat"][kind])
    if shadow_rows:
        # the reference itself: exact visibility (the ray cast and float64 shading, one run)
        V = refs["exact_visibility"]
        mt = image_metrics(V["disp"], V["disp"], mask=V["mask"])
        secs = V["seconds"]
        t = secs * 1e3 if secs is not None else None
        rows.append({"knob": "shadows", "setting": EXACT_LABEL, "label": "shadows=exact",
                     "changes": {}, "settings": settings_of(base), "is_baseline": False,
                     "config_id": len(order), "reference": "exact_visibility",
                     "time_ms": t, "times_ms": [t] if t is not None else [],
                     "prepare_ms": None,
                     "relative_time": t / t_base if t is not None and t_base else None,
                     "rmse": mt["rmse"], "psnr": mt["psnr"], "max_abs": mt["max_abs"],
                     "share_over": mt["share_over"], "edge_rmse": mt.get("edge_rmse"),
                     "lit_wrong": wrong_share(V["ref"], V["ref"]["exact_lit"]),
                     "triangles": measured[base_cfg]["triangles"], "heat_map": None})

    ana = None
    if analytic:
        tick("analytic references")
        ana = analytic_studies()
        done[0] += 1
    tick("writing outputs")

    threads = next(iter(measured.values()))["threads"] if measured else None
    ref_settings = dict(REFERENCE_SETTINGS)
    ref_settings["samples"] = ref_spp
    ref_settings["effective"] = ref_settings_eff
    doc = {
        "schema": SCHEMA,
        "scene": label,
        "size": [r0.width, r0.height],
        "overrides": list(overrides),
        "frames": frames,
        "warmup_frames": 1,
        "rounds": rounds,
        "threads": threads,
        "timing": "median of frame.stats['timings']['frame'] over the timed frames (JIT, "
                  "Renderer construction and tessellation excluded: see prepare_ms)",
        "metrics": "linear colour * 2^exposure clamped to [0, 1] vs the reference; share_over: "
                   "pixels whose max channel error > 1/255; edge_rmse: pixels within 1 px of a "
                   "reference silhouette",
        "knobs": [k for k in knobs if k not in skipped],
        "skipped": skipped,
        "baseline": {"settings": settings_of(base), "time_ms": t_base},
        "reference": {"settings": ref_settings,
                      "cache": {"key": key if need_main else None,
                                "path": str(refs["converged"]["path"]) if need_main else None,
                                "hit": refs["converged"]["hit"] if need_main else None},
                      "render_s": refs["converged"]["seconds"] if need_main else None,
                      "edge_pixels": int(next(iter(refs.values()))["mask"].sum()),
                      "pixels": int(next(iter(refs.values()))["mask"].size),
                      "measured": need_main},
        "exact_visibility": None if "exact_visibility" not in refs else {
            "what": "the scene as written (its samples and visibility buffer), float64 shading, "
                    "shadowed lights' terms times the exact ray cast (accuracy.visibility) "
                    "instead of shadow maps",
            "cache": {"key": vkey, "path": str(refs["exact_visibility"]["path"]),
                      "hit": refs["exact_visibility"]["hit"]},
            "render_s": refs["exact_visibility"]["seconds"],
            "lit_wrong": "share of light-reached samples (n·l > 0 with the geometric normal on "
                         "the camera's side, inside a spot's cone; pooled over the shadowed "
                         "lights) whose map state (lit share of the PCF taps >= 0.5, the "
                         "kernel's lookup in float64) differs from the ray cast's",
            "samples": int(len(refs["exact_visibility"]["ref"].get("sample_index", []))),
            "timing": "time_ms: frames rendering their shadow maps again; maps_reused_ms: "
                      "frames reusing them; the exact row: one reference render"},
        "rows": rows,
        "pareto": [],
        "analytic": ana,
        "outputs": {},
    }
    uniq = {}
    for r in rows:
        uniq.setdefault((r["config_id"], r["reference"]), r)
    for kind in ("converged", "exact_visibility"):
        ids = [i for i in uniq if i[1] == kind and uniq[i]["time_ms"] is not None]
        front = pareto_front([(uniq[i]["time_ms"], uniq[i]["rmse"]) for i in ids])
        doc["pareto" if kind == "converged" or not need_main else "pareto_shadows"] = [
            uniq[ids[i]]["label"] for i in front]

    md_path, js_path, png_path = out / "accuracy.md", out / "accuracy.json", out / "pareto.png"
    what = (f"reference: {ref_spp} spp, float64" if need_main else
            "reference: exact ray-cast visibility, float64")
    note = plot_pareto(png_path, rows, f"{label} {r0.width}x{r0.height}: time vs error ({what})")
    doc["outputs"] = {"dir": str(out), "markdown": str(md_path), "json": str(js_path),
                      "plot": None if note else str(png_path), "plot_note": note,
                      "heat_maps": [r["heat_map"] for r in rows] if heat_maps else []}
    doc["seconds"] = time.perf_counter() - t_start
    write_text(md_path, markdown_document(doc))
    write_text(js_path, json.dumps(to_jsonable(doc), indent=2, allow_nan=False) + "\n")
    done[0] = total
    tick("done")
    return doc
