"""raster info: what a scene contains and what rendering it will involve."""
from __future__ import annotations

import click

from .common import echo_json, load, scene_label, scene_options


def _v(x) -> str:
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_v(e) for e in x) + "]"
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


def _material_line(m: dict) -> str:
    """One material of the summary: shader, colour, parameters and its maps, alpha and sides."""
    col = _v(m["color"]) if "color" in m else (m.get("texture") or m["color_source"])
    detail = ""
    if "normal_map" in m:
        n = m["normal_map"]
        detail += f", normal map {n['texture']} ({n['space']}, strength {_v(n['strength'])})"
    if "bump" in m:
        b = m["bump"]
        detail += (f", bump {b['texture']} (height_scale {_v(b['height_scale'])})"
                   if b.get("height_scale") is not None else
                   f", bump {b['texture']} (kh {_v(b['kh'])}, kn {_v(b['kn'])})")
    if "displacement" in m:
        d = m["displacement"]
        detail += (f", displacement {d['texture']} ({d['mode']}, scale {_v(d['scale'])}, "
                   f"{d['subdivisions']} levels"
                   + (f", <= {_v(d['budget_px'])} px" if d.get("budget_px") else "") + ")")
    if "alpha_mode" in m:
        detail += (f", alpha {m['alpha_mode']} (opacity {_v(m['opacity'])}"
                   + (f", cutoff {_v(m['alpha_cutoff'])}" if "alpha_cutoff" in m else
                      ", casts shadows" if m["cast_shadows"] else ", casts no shadow") + ")")
    if m.get("double_sided") is False:
        detail += ", back faces culled (double_sided: false)"
    if m["shader"] != "pbr":
        return (f"{m['name']}: {m['shader']}, color {col}, ka {_v(m['ka'])}, ks {_v(m['ks'])}, "
                f"shininess {_v(m['shininess'])}{detail}")
    detail += "".join(f", {k.replace('_', ' ')} {m[k]}" for k in
                      ("metallic_roughness", "occlusion", "emissive_texture") if k in m)
    g = m.get("from_file")
    if g:
        detail += (f", glTF alphaMode {g['alpha_mode']} (cutoff {_v(g['alpha_cutoff'])}, "
                   f"alpha {_v(g['alpha'])}), "
                   f"{'double' if g['double_sided'] else 'single'}-sided")
    return (f"{m['name']}: pbr, base color {col}, metallic {_v(m['metallic'])}, "
            f"roughness {_v(m['roughness'])}, emissive {_v(m['emissive'])}{detail}")


def info_lines(summary: dict, effects: dict) -> list[str]:
    s, r, c, L = summary, summary["render"], summary["camera"], summary["lights"]
    tot = s["totals"]
    out = [f"scene: {scene_label(s['file'])}",
           f"render: {r['width']}x{r['height']}, {r['samples']} spp, background {_v(r['background'])}, "
           f"output {r['output']}, {r['color_space']}, exposure {_v(r['exposure'])}, cull {r['cull']}, "
           f"interpolation {r['interpolation']}"]
    if c["type"] == "orthographic":
        lens = f"height {_v(c['height'])}"
    else:
        lens = f"fov {_v(c['fov'])}"
    out.append(f"camera: {c['type']}, eye {_v(c['eye'])}, target {_v(c['target'])}, up {_v(c['up'])}, "
               f"{lens}, near {_v(c['near'])}, far {_v(c['far'])}")
    from rasterizer.scene.lights import LIGHT_TYPES, PRIMARY   # not at --help time
    more = "".join(f", {len(L[c.list_key])} {c.what} light(s)" for c in LIGHT_TYPES
                   if c is not PRIMARY and L.get(c.list_key))
    if L.get("shadowed"):
        more += f"; {L['shadowed']} with shadows"
    out.append(f"lights: ambient {_v(L['ambient'])}, {L['count']} point light(s){more}"
               + (" - the default rig: no light in the scene or its glTF files"
                  if s.get("default_light_rig") else ""))
    for c in LIGHT_TYPES:                 # each type's line and its shadow maps
        for p in L.get(c.list_key, []):
            sh = p.get("shadow")
            out.append(f"  {c.info_line(p, _v)}{'' if sh is None else c.info_shadow(sh, _v)}")
    out += [f"default {n}" for n in s.get("defaults", ())]
    out.append(f"objects: {tot['objects']} ({tot['triangles']:,} triangles, {tot['vertices']:,} vertices, "
               f"{tot['meshes']} distinct mesh source(s))")
    for o in s["objects"]:
        tex = f", texture {o['texture']}" if o["texture"] else ""
        out.append(f"  {o['name']}: {o['source']}, {o['triangles']:,} triangles, {o['vertices']:,} "
                   f"vertices, attributes [{', '.join(o['attributes'])}], material {o['material']} "
                   f"({o['shader']}{tex}"
                   + (", from the file: the object names no material" if
                      o.get("material_from_file") else "") + ")")
    out.append(f"materials: {len(s['materials'])}")
    out += [f"  {_material_line(m)}" for m in s["materials"]]
    out.append(f"textures: {len(s['textures'])}")
    for t in s["textures"]:
        what = t.get("file") if t["type"] == "image" else ", ".join(
            f"{k} {_v(v)}" for k, v in t.get("params", {}).items())
        aniso = f" (max_anisotropy {t['max_anisotropy']})" if "max_anisotropy" in t else ""
        out.append(f"  {t['name']}: {t['type']} ({what}), filter {t['filter']}{aniso}, "
                   f"wrap {t['wrap']}")
    e = effects
    tex = ", ".join(f"{k.replace('_', ' ')} ({'/'.join(v)})" for k, v in e["texture_uses"].items())
    out.append(f"effects: projection {e['projection']}, cull {e['cull']}, samples {e['samples']}, "
               f"interpolation {e['interpolation']}, lights {e['lights']}, attributes "
               f"[{', '.join(e['attributes'])}], textures {tex or 'none'}, "
               f"mipmaps {'yes' if e['mipmaps'] else 'no'}, resolve {'yes' if e['resolve'] else 'no'}"
               + (f", transparency {e['transparency']}" if e.get("transparency_pass") else ""))
    out.append("stages:")
    out += [f"  {i + 1}. {st}" for i, st in enumerate(e["stages"])]
    return out


@click.command(short_help="Describe a scene: meshes, lights, materials, effects.")
@click.argument("scene", required=False, type=click.Path(dir_okay=False))
@scene_options
@click.option("--json", "as_json", is_flag=True, help="Print the description as JSON.")
def info(scene, overrides, assets, as_json):
    """Describe SCENE (default: the built-in scene) after applying --set overrides: meshes
    (triangle/vertex counts, attributes), lights, materials, textures, camera, render settings,
    and the effect set / stages a render will run."""
    from rasterizer.prepare import effects
    from rasterizer.scene import scene_summary

    from rasterizer.scene.defaults import resolve
    sc = load(scene, overrides, assets)
    summary = scene_summary(sc)
    eff = effects.derive(resolve(sc)[0]).as_dict()      # with the default rig when it applies
    if as_json:
        echo_json({**summary, "effects": eff})
    else:
        click.echo("\n".join(info_lines(summary, eff)))
