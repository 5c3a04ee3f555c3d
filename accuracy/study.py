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
    knobs, frames = _checked(knobs, frames)
    run = _Run(load(scene, overrides, assets), overrides, frames, progress, use_cache, heat_maps,
               threads, rounds)
    run.stem, run.label = _names(scene, run.base)
    out = Path(out_dir) if out_dir is not None else Path.cwd() / f"accuracy-{run.stem}"
    out.mkdir(parents=True, exist_ok=True)
    run.plan_variants(knobs)
    run.total = len(run.order) + int(run.need_main) + int(run.shadow_rows) + int(bool(analytic))
    run.references(Path(cache_dir) if cache_dir is not None else default_cache_dir(), remote)
    run.sweep()
    rows = run.rows(out)
    if run.shadow_rows:
        rows.append(run.exact_row())
    ana = None
    if analytic:
        run.tick("analytic references")
        ana = analytic_studies()
        run.done += 1
    run.tick("writing outputs")
    doc = run.document(knobs, rows, ana)
    _write_outputs(doc, out, rows, run, heat_maps, t_start)
    run.done = run.total
    run.tick("done")
    return doc


def _checked(knobs, frames):
    if knobs is None or len(knobs) == 0:
        knobs = list(KNOBS)
    knobs = list(dict.fromkeys(knobs))
    bad = [k for k in knobs if k not in KNOBS]
    if bad:
        raise ValueError(f"unknown knob {bad[0]!r}; allowed: {', '.join(KNOBS)}")
    frames = int(frames)
    if frames < 1:
        raise ValueError("frames must be >= 1")
    return knobs, frames


def _names(scene, base):
    """(file stem, title label) of the studied scene."""
    if isinstance(scene, (str, os.PathLike)):
        return Path(scene).stem, display_path(scene)
    if base.path is not None:
        return base.path.stem, display_path(base.path)
    return "scene", "(scene dict)"


class _Run:
    """One study's state between its steps: the plan, the references, the measured configs."""

    def __init__(self, base, overrides, frames, progress, use_cache, heat_maps, threads, rounds):
        self.base, self.overrides, self.frames = base, overrides, frames
        self.progress, self.use_cache, self.heat_maps = progress, use_cache, heat_maps
        self.threads, self.rounds = threads, rounds
        self.done = self.total = 0
        self.refs, self.remote_ref, self.remote_measured = {}, {}, None

    def tick(self, what):
        if self.progress is not None:
            self.progress(self.done, self.total, what)

    def kind_of(self, knob):
        """Which reference a row is measured against: the converged one, or (shadow knobs, and
        the baseline of a study of shadow knobs only) the scene with exact visibility."""
        return "exact_visibility" if knob in SHADOW_KNOBS or not self.need_main else "converged"

    def plan_variants(self, knobs):
        """Each distinct configuration of the sweep once (several knob rows may share one)."""
        self.plan, self.skipped = plan_sweep(self.base, knobs)
        self.variants, self.order, self.plan_cfg, self.cfg_changes = {}, [], [], {}
        for knob, lab, changes in self.plan:
            sc = copy.deepcopy(self.base)
            for k, v in changes:
                apply_knob(sc, k, v)
            cfg = config_key(sc)
            self.plan_cfg.append(cfg)
            if cfg not in self.variants:
                self.variants[cfg] = (sc, f"{knob}={lab}" if knob != "baseline" else "baseline")
                self.cfg_changes[cfg] = list(changes)
                self.order.append(cfg)
        self.shadow_rows = any(k in SHADOW_KNOBS for k, _, _ in self.plan)
        self.need_main = any(k not in SHADOW_KNOBS and k != "baseline" for k, _, _ in self.plan)

    def _cached_reference(self, ref_sc, key, what):
        cpath = self.cdir / f"reference-{key[:24]}.npz"
        ref = load_cached(cpath) if self.use_cache else None
        hit = ref is not None
        if ref is None and self.remote_ref.get(what) is not None:
            ref = self.remote_ref[what]
        if ref is None:
            ref = render_reference(ref_sc)
        if not hit:
            try:
                save_cached(cpath, ref)
            except OSError:
                pass
        return {"ref": ref, "hit": hit, "path": cpath, "seconds": ref.get("seconds")}

    def references(self, cdir, remote):
        """The converged reference and/or the exact-visibility one (cached on disk), their
        display images and silhouette masks; the remote renders, when a cluster is given."""
        base, self.cdir = self.base, cdir
        self.key = reference_key(base, self.overrides)
        self.vkey = reference_key(base, self.overrides, exact_visibility=True)
        ref_sc = reference_scene(base)
        if remote is not None:
            cpath = cdir / f"reference-{self.key[:24]}.npz"
            want = self.need_main and (not self.use_cache or load_cached(cpath) is None)
            self.remote_ref["converged"], measured = remote(
                base, want, [self.cfg_changes[c] for c in self.order], self.frames)
            self.remote_measured = dict(zip(self.order, measured))
        if self.need_main:
            self.tick("reference")
            self.refs["converged"] = self._cached_reference(ref_sc, self.key, "converged")
            self.done += 1
        if self.shadow_rows or not self.need_main:
            self.tick("exact visibility reference")
            self.refs["exact_visibility"] = self._cached_reference(copy.deepcopy(base), self.vkey,
                                                                   "exact_visibility")
            self.done += 1
        self.ref_settings_eff = settings_of(ref_sc)
        self.ref_spp = ref_sc.render.samples
        r0 = base.render
        for R_ in self.refs.values():
            R_["disp"] = display(R_["ref"]["color"], r0.exposure)
            R_["mask"] = silhouette_mask(R_["ref"]["triangle_id"], R_["ref"]["object_id"],
                                         R_["ref"]["depth"])
        self.vstates = self.refs.get("exact_visibility", {}).get("ref")
        self.kinds = {}                  # config -> reference kinds its rows are measured against
        for (knob, _, _), cfg in zip(self.plan, self.plan_cfg):
            self.kinds.setdefault(cfg, set()).add(self.kind_of(knob))

    def sweep(self):
        """Time and score each distinct configuration once (its scene copy dropped afterwards)."""
        order, kinds, r0 = self.order, self.kinds, self.base.render
        self.measured, batch = {}, {}
        if self.remote_measured is None and self.rounds > 1:
            self.tick(f"{len(order)} configurations, {self.rounds} interleaved rounds")
            scs = [(self.variants[c][0], self.vstates if "exact_visibility" in kinds[c] else None)
                   for c in order]
            batch = dict(zip(order, measure_all(scs, self.frames, self.rounds, self.threads)))
            del scs
        for i, cfg in enumerate(order):
            sc, what = self.variants.pop(cfg)
            self.tick(what)
            st = self.vstates if "exact_visibility" in kinds[cfg] else None
            if self.remote_measured is not None:
                m = self.remote_measured[cfg]
            elif cfg in batch:
                m = batch.pop(cfg)
            else:
                m = measure(sc, self.frames, self.threads, states=st)
            disp = display(m.pop("color"), r0.exposure)
            m["metrics"], m["heat"] = {}, {}
            for kind in kinds[cfg]:
                R_ = self.refs[kind]
                m["metrics"][kind] = image_metrics(disp, R_["disp"], mask=R_["mask"])
                if self.heat_maps:
                    m["heat"][kind] = heat_panel(R_["disp"], disp, r0.color_space)
            m["settings"] = settings_of(sc)
            del sc
            m["config_id"] = i
            self.measured[cfg] = m
            self.done += 1
        self.base_cfg = config_key(self.base)
        self.t_base = self.measured[self.base_cfg]["time_ms"]

    def rows(self, out):
        """One row per planned knob setting (with its heat map written to `out`)."""
        rows, t_base = [], self.t_base
        for (knob, lab, changes), cfg in zip(self.plan, self.plan_cfg):
            m = self.measured[cfg]
            kind = self.kind_of(knob)
            mt = m["metrics"][kind]
            name = ("heat_baseline.png" if knob == "baseline"
                    else f"heat_{safe_name(knob)}_{safe_name(lab)}.png")
            row = {"knob": knob, "setting": lab,
                   "label": "baseline" if knob == "baseline" else f"{knob}={lab}",
                   "changes": {k: v for k, v in changes}, "settings": m["settings"],
                   "is_baseline": cfg == self.base_cfg, "config_id": m["config_id"],
                   "reference": kind, "time_ms": m["time_ms"], "times_ms": m["times_ms"],
                   "prepare_ms": m["prepare_ms"],
                   "relative_time": m["time_ms"] / t_base if t_base else None,
                   **_scores(mt), "triangles": m["triangles"],
                   "heat_map": name if self.heat_maps else None}
            for k in ("maps_reused_ms", "shadow_maps_ms"):
                if k in m:
                    row[k] = m[k]
            if kind == "exact_visibility":
                row["lit_wrong"] = m.get("lit_wrong")
            if knob == "tessellation":
                row["changes"] = {"subdivisions": changes[0][1][0], "budget_px": changes[0][1][1]}
            rows.append(row)
            if self.heat_maps:
                from rasterizer.frame.output import write_png8
                write_png8(out / name, m["heat"][kind])
        return rows

    def exact_row(self):
        """The exact-visibility reference itself as a row (the ray cast and float64 shading)."""
        V, t_base = self.refs["exact_visibility"], self.t_base
        mt = image_metrics(V["disp"], V["disp"], mask=V["mask"])
        t = V["seconds"] * 1e3 if V["seconds"] is not None else None
        return {"knob": "shadows", "setting": EXACT_LABEL, "label": "shadows=exact",
                "changes": {}, "settings": settings_of(self.base), "is_baseline": False,
                "config_id": len(self.order), "reference": "exact_visibility",
                "time_ms": t, "times_ms": [t] if t is not None else [], "prepare_ms": None,
                "relative_time": t / t_base if t is not None and t_base else None,
                **_scores(mt), "lit_wrong": wrong_share(V["ref"], V["ref"]["exact_lit"]),
                "triangles": self.measured[self.base_cfg]["triangles"], "heat_map": None}

    def document(self, knobs, rows, ana):
        """The accuracy.json document (its outputs and seconds are added when written)."""
        refs, need_main, r0 = self.refs, self.need_main, self.base.render
        threads = next(iter(self.measured.values()))["threads"] if self.measured else None
        ref_settings = dict(REFERENCE_SETTINGS)
        ref_settings["samples"] = self.ref_spp
        ref_settings["effective"] = self.ref_settings_eff
        conv = refs.get("converged")
        any_ref = next(iter(refs.values()))
        doc = {
            "schema": SCHEMA, "scene": self.label, "size": [r0.width, r0.height],
            "overrides": list(self.overrides), "frames": self.frames, "warmup_frames": 1,
            "rounds": self.rounds, "threads": threads,
            "timing": "median of frame.stats['timings']['frame'] over the timed frames (JIT, "
                      "Renderer construction and tessellation excluded: see prepare_ms)",
            "metrics": "linear colour * 2^exposure clamped to [0, 1] vs the reference; "
                       "share_over: pixels whose max channel error > 1/255; edge_rmse: pixels "
                       "within 1 px of a reference silhouette",
            "knobs": [k for k in knobs if k not in self.skipped], "skipped": self.skipped,
            "baseline": {"settings": settings_of(self.base), "time_ms": self.t_base},
            "reference": {"settings": ref_settings,
                          "cache": {"key": self.key if need_main else None,
                                    "path": str(conv["path"]) if need_main else None,
                                    "hit": conv["hit"] if need_main else None},
                          "render_s": conv["seconds"] if need_main else None,
                          "edge_pixels": int(any_ref["mask"].sum()),
                          "pixels": int(any_ref["mask"].size), "measured": need_main},
            "exact_visibility": self._exact_doc(),
            "rows": rows, "pareto": [], "analytic": ana, "outputs": {},
        }
        uniq = {}
        for r in rows:
            uniq.setdefault((r["config_id"], r["reference"]), r)
        for kind in ("converged", "exact_visibility"):
            ids = [i for i in uniq if i[1] == kind and uniq[i]["time_ms"] is not None]
            front = pareto_front([(uniq[i]["time_ms"], uniq[i]["rmse"]) for i in ids])
            doc["pareto" if kind == "converged" or not need_main else "pareto_shadows"] = [
                uniq[ids[i]]["label"] for i in front]
        return doc

    def _exact_doc(self):
        V = self.refs.get("exact_visibility")
        if V is None:
            return None
        return {
            "what": "the scene as written (its samples and visibility buffer), float64 shading, "
                    "shadowed lights' terms times the exact ray cast (accuracy.visibility) "
                    "instead of shadow maps",
            "cache": {"key": self.vkey, "path": str(V["path"]), "hit": V["hit"]},
            "render_s": V["seconds"],
            "lit_wrong": "share of light-reached samples (n·l > 0 with the geometric normal on "
                         "the camera's side, inside a spot's cone; pooled over the shadowed "
                         "lights) whose map state (lit share of the PCF taps >= 0.5, the "
                         "kernel's lookup in float64) differs from the ray cast's",
            "samples": int(len(V["ref"].get("sample_index", []))),
            "timing": "time_ms: frames rendering their shadow maps again; maps_reused_ms: "
                      "frames reusing them; the exact row: one reference render"}


def _scores(mt):
    return {"rmse": mt["rmse"], "psnr": mt["psnr"], "max_abs": mt["max_abs"],
            "share_over": mt["share_over"], "edge_rmse": mt.get("edge_rmse")}


def _write_outputs(doc, out, rows, run, heat_maps, t_start):
    """accuracy.md, accuracy.json and pareto.png (each written atomically)."""
    r0 = run.base.render
    md_path, js_path, png_path = out / "accuracy.md", out / "accuracy.json", out / "pareto.png"
    what = (f"reference: {run.ref_spp} spp, float64" if run.need_main else
            "reference: exact ray-cast visibility, float64")
    note = plot_pareto(png_path, rows,
                       f"{run.label} {r0.width}x{r0.height}: time vs error ({what})")
    doc["outputs"] = {"dir": str(out), "markdown": str(md_path), "json": str(js_path),
                      "plot": None if note else str(png_path), "plot_note": note,
                      "heat_maps": [r["heat_map"] for r in rows] if heat_maps else []}
    doc["seconds"] = time.perf_counter() - t_start
    write_text(md_path, markdown_document(doc))
    write_text(js_path, json.dumps(to_jsonable(doc), indent=2, allow_nan=False) + "\n")
