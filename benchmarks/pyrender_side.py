"""pyrender's side of benchmarks/side_by_side.py; runs in pyrender's own venv (not this
project's environment): reads one JSON job on stdin - a glTF file, a camera pose and lens, the
lights, the ambient, the image size - renders it with pyrender.Scene.from_trimesh_scene (the
file's materials, pyrender's metallic-roughness shader) on Mesa llvmpipe through EGL, and writes
the colour PNG and the depth .npy the job names. Imports only pyrender, trimesh and numpy."""
import json
import os
import sys

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np          # noqa: E402
import pyrender             # noqa: E402
import trimesh              # noqa: E402
from PIL import Image       # noqa: E402


def main():
    job = json.load(sys.stdin)
    tm = trimesh.load(job["file"])
    if isinstance(tm, trimesh.Trimesh):
        tm = trimesh.Scene(tm)
    scene = pyrender.Scene.from_trimesh_scene(tm, bg_color=[0, 0, 0, 1],
                                              ambient_light=job["ambient"])
    c = job["camera"]
    if c["type"] == "perspective":
        cam = pyrender.PerspectiveCamera(yfov=c["yfov"], aspectRatio=c["aspect"],
                                         znear=c["znear"], zfar=c["zfar"])
    else:
        cam = pyrender.OrthographicCamera(xmag=c["xmag"], ymag=c["ymag"], znear=c["znear"],
                                          zfar=c["zfar"])
    scene.add(cam, pose=np.array(c["pose"]))
    for L in job["lights"]:
        color, i = np.array(L["color"], float), float(L["intensity"])
        if L["type"] == "directional":
            light = pyrender.DirectionalLight(color=color, intensity=i)
        elif L["type"] == "point":
            light = pyrender.PointLight(color=color, intensity=i)
        else:
            light = pyrender.SpotLight(color=color, intensity=i, innerConeAngle=L["inner"],
                                       outerConeAngle=L["outer"])
        scene.add(light, pose=np.array(L["pose"]))
    r = pyrender.OffscreenRenderer(job["width"], job["height"])
    color, depth = r.render(scene)         # pyrender culls per material.doubleSided
    r.delete()
    Image.fromarray(color[:, :, :3]).save(job["color"])
    np.save(job["depth"], depth)


if __name__ == "__main__":
    main()
