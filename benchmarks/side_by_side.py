"""Side by side with pyrender: the same glTF files, camera and lights rendered by `raster` and
by pyrender (benchmarks/pyrender_side.py in pyrender's own venv), compared per model: mask IoU
(covered at the first MSAA sample in both), PSNR of the 8-bit pictures (whole image) and the mean
absolute difference inside the common mask; and the same file given to the Python API as
`Scene.add(trimesh.load(file))` (same camera and lights): its PSNR against pyrender and its
largest difference from the file's own frame.

    python -m benchmarks.side_by_side --peer-python VENV/bin/python --models DIR [--size 480]

DIR holds the Khronos sample models (Duck.glb, BoxTextured.glb, CesiumMilkTruck.glb,
AlphaBlendModeTest.glb: trimesh's repository ships them in models/); the metallic-roughness
spheres (a 5 x 5 grid, metallic 0..1 down, roughness 0..1 across, one directional and one point
light) are written here with trimesh. Each model is rendered with its own camera (or the
framing camera) and its own lights (or the default rig), as `raster render model.glb` does; the
peer gets the same camera pose and lens and the same lights. Prints a Markdown table.
"""
import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

MODELS = ("Duck.glb", "BoxTextured.glb", "CesiumMilkTruck.glb", "AlphaBlendModeTest.glb")


def spheres(path, n=5, subdivisions=3):
    """The metallic-roughness spheres: n x n icospheres, base colour (0.9, 0.5, 0.2), metallic
    0 .. 1 by row (top to bottom), roughness 0 .. 1 by column, written as glTF with trimesh.
    (scenes/pbr_spheres.glb is spheres(path, 4, 2).)"""
    import trimesh
    scene = trimesh.Scene()
    for i in range(n):
        for j in range(n):
            m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.45)
            m.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
                baseColorFactor=[230, 128, 51, 255], metallicFactor=i / (n - 1),
                roughnessFactor=j / (n - 1)))
            scene.add_geometry(m, node_name=f"s{i}{j}",
                               transform=trimesh.transformations.translation_matrix(
                                   [(j - (n - 1) / 2) * 1.1, ((n - 1) / 2 - i) * 1.1, 0]))
    scene.export(str(path))
    return path


def _pose(eye, forward, up):
    z = -np.asarray(forward, float)
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([1.0, 0, 0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    p = np.eye(4)
    p[:3, 0], p[:3, 1], p[:3, 2], p[:3, 3] = x, y, z, eye
    return p


def job_of(scene, width, height):
    """The peer's job: camera pose and lens, lights and ambient of a loaded scene."""
    c = scene.camera
    fwd = np.asarray(c.target, float) - np.asarray(c.eye, float)
    cam = {"type": c.type, "pose": _pose(c.eye, fwd, c.up).tolist(), "znear": c.near,
           "zfar": c.far}
    aspect = c.aspect or width / height
    if c.type == "perspective":
        cam.update(yfov=math.radians(c.fov), aspect=aspect)
    else:
        cam.update(ymag=c.height / 2, xmag=c.height / 2 * aspect)
    lights = []
    for L in scene.lights.all():
        kind = L.gltf_type                # the peer's lights are glTF's (KHR_lights_punctual)
        if kind is None:
            continue
        if kind == "directional":
            e = np.asarray(L.irradiance, float)
            pose = _pose([0, 0, 0], L.direction, [0, 1, 0] if abs(L.direction[1]) < 0.99 *
                         np.linalg.norm(L.direction) else [1, 0, 0])
            lights.append({"type": "directional", "pose": pose.tolist()})
        else:
            e = np.asarray(L.intensity, float)
            d = getattr(L, "direction", np.array([0, 0, -1.0]))
            pose = _pose(L.position, d, [0, 1, 0] if abs(d[1]) < 0.99 * np.linalg.norm(d)
                         else [1, 0, 0])
            lights.append({"type": kind, "pose": pose.tolist()})
            if kind == "spot":
                lights[-1].update(inner=math.radians(L.inner_angle),
                                  outer=math.radians(L.outer_angle))
        i = float(e.max()) or 1.0
        lights[-1].update(color=(e / i).tolist(), intensity=i)
    return {"camera": cam, "lights": lights, "ambient": scene.lights.ambient.tolist(),
            "width": width, "height": height}


def compare(ours8, our_depth, peer8, peer_depth):
    a, b = our_depth > 0, peer_depth > 0
    union = (a | b).sum()
    iou = (a & b).sum() / union if union else 1.0
    mse = np.mean((ours8.astype(float) - peer8.astype(float)) ** 2)
    psnr = 10 * math.log10(255.0 ** 2 / mse) if mse > 0 else math.inf
    both = a & b
    mad = np.abs(ours8.astype(float) - peer8.astype(float))[both].mean() if both.any() else 0
    return iou, psnr, mad


def run(models_dir, peer_python, size, out_dir):
    import rasterizer as rz
    from PIL import Image
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [Path(models_dir) / m for m in MODELS] + [spheres(out_dir / "MetalRoughSpheres.glb")]
    rows = []
    for f in files:
        if not f.is_file():
            rows.append((f.name, None))
            continue
        ov = ["render.samples=4"]          # pyrender's OffscreenRenderer: 4x MSAA
        extra = []
        if f.stem == "MetalRoughSpheres":
            extra = [
                f"render.width={size}", f"render.height={size * 3 // 4}",
                "lights.directional=[{direction: [-1, -1, -2], irradiance: 3}]",
                "lights.points=[{position: [0, 4, 6], intensity: 40}]", "lights.ambient=0.05"]
        sc = rz.load_scene(str(f), overrides=ov + extra)
        W, H = sc.render.width, sc.render.height
        frame = rz.Renderer(sc).render(visibility=True)
        ours8 = frame.to_uint8()
        Image.fromarray(ours8).save(out_dir / f"{f.stem}.raster.png")
        api8 = _api_frame(sc, f)
        job = dict(job_of(sc, W, H), file=str(f), color=str(out_dir / f"{f.stem}.pyrender.png"),
                   depth=str(out_dir / f"{f.stem}.pyrender.npy"))
        subprocess.run([peer_python, str(Path(__file__).with_name("pyrender_side.py"))],
                       input=json.dumps(job), text=True, check=True)
        peer8 = np.asarray(Image.open(job["color"]).convert("RGB"))
        # pyrender's depth is its 4x MSAA buffer's sample 0, at (0.375, 0.125) of the pixel in
        # GL's y-up window, (0.375, 0.875) in ours: our coverage at that point, a 1 spp frame
        # with the principal point moved by (+0.125, +0.375) px (camera.shift, NDC units)
        import dataclasses
        msc = rz.load_scene(str(f), overrides=[o for o in ov if "samples" not in o] + extra)
        cam = dataclasses.replace(sc.camera, shift=np.array([0.25 / W, 0.75 / H]))
        mask = rz.Renderer(msc).render(camera=cam, visibility=True).visibility.tri_id[:, :, 0] > 0
        api = (compare(api8, mask, peer8, np.load(job["depth"]))[1],
               int(np.abs(api8.astype(int) - ours8.astype(int)).max()))
        rows.append((f.name, compare(ours8, mask, peer8, np.load(job["depth"])) + ((W, H), api)))
    return rows


def _api_frame(sc, f):
    """The 8-bit frame of Scene.add(trimesh.load(f)) under sc's render keys, camera and lights."""
    import rasterizer as rz
    import trimesh
    api = rz.Scene(render=sc.render, camera=sc.camera, lights=sc.lights)
    api.add(trimesh.load(str(f)))
    return rz.Renderer(api).render().to_uint8()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--peer-python", required=True)
    ap.add_argument("--models", required=True)
    ap.add_argument("--size", type=int, default=480,
                    help="width of the spheres' image (height 3/4 of it); the models render at "
                         "their `raster render` size")
    ap.add_argument("--out-dir", default=None, help="where the pictures go (default: a temp dir)")
    a = ap.parse_args(argv)
    out = Path(a.out_dir or tempfile.mkdtemp(prefix="side-by-side-"))
    rows = run(a.models, a.peer_python, a.size, out)
    print(f"pictures: {out}\n")
    print("| model | size | mask IoU | PSNR (8-bit, whole image) | mean abs diff in the common mask "
          "| `Scene.add(trimesh.load(...))`: PSNR vs pyrender, max diff vs the file |")
    print("|---|---|---:|---:|---:|---:|")
    for name, r in rows:
        if r is None:
            print(f"| {name} | — | not found | | | |")
            continue
        iou, psnr, mad, (w, h), (api_psnr, api_max) = r
        print(f"| {name} | {w}×{h} | {iou:.4f} | {psnr:.1f} dB | {mad:.1f} / 255 "
              f"| {api_psnr:.1f} dB, {api_max} / 255 |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
