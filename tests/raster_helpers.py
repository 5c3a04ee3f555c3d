"""Small helpers shared by the rasterizer tests (window <-> clip conversions, scene builders)."""
import numpy as np


def win_to_clip(points, width, height, z=0.0, w=1.0):
    """Window-space (x, y) points (pixels, y down) -> (n,4) float32 clip-space vertices.

    ``z`` is NDC depth and ``w`` the clip w (scalars or per-point arrays); x, y, z are multiplied
    by w so that the perspective divide gives back the window position.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = len(p)
    w = np.broadcast_to(np.asarray(w, dtype=np.float64), (n,))
    z = np.broadcast_to(np.asarray(z, dtype=np.float64), (n,))
    x_ndc = p[:, 0] / width * 2 - 1
    y_ndc = 1 - p[:, 1] / height * 2
    return np.stack([x_ndc * w, y_ndc * w, z * w, w], axis=1).astype(np.float32)


def fixed_to_clip(X, Y, width, height, z=0.0, w=1.0):
    """Fixed-point window coords (1/256 px ints) -> clip vertices that snap back exactly.

    Exact when width/height are powers of two and w is a power of two (all steps are then exact
    binary scalings representable in float32 for the image sizes used in the tests).
    """
    pts = np.stack([np.asarray(X, dtype=np.float64) / 256, np.asarray(Y, dtype=np.float64) / 256], axis=1)
    return win_to_clip(pts, width, height, z=z, w=w)


def sample_positions(width, height, offsets):
    """(H, W, S) int64 fixed-point sample coordinates SX, SY."""
    off = np.asarray(offsets, dtype=np.int64)
    ii = np.arange(width, dtype=np.int64)
    jj = np.arange(height, dtype=np.int64)
    SX = ii[None, :, None] * 256 + off[None, None, :, 0]
    SY = jj[:, None, None] * 256 + off[None, None, :, 1]
    return np.broadcast_arrays(SX, SY)


def gltf_one_buffer(tm, buffer_name="buf.bin"):
    """A trimesh as glTF whose buffers are joined into one external buffer named buffer_name:
    -> (the .gltf text, the buffer's bytes)."""
    import json
    files = tm.export(file_type="gltf")
    doc = json.loads(files["model.gltf"])
    data = b"".join(files[b["uri"]] for b in doc["buffers"])
    offsets = np.cumsum([0] + [b["byteLength"] for b in doc["buffers"]])
    for v in doc["bufferViews"]:
        v["byteOffset"] = int(v.get("byteOffset", 0) + offsets[v["buffer"]])
        v["buffer"] = 0
    doc["buffers"] = [{"uri": buffer_name, "byteLength": len(data)}]
    return json.dumps(doc), data


def soft_scene(shadow, precision="float32", two_sided=False, mat=None, radiance=1.0):
    """A 1 × 1 light 1.5 above a floor, a 1 × 1 occluder at height 0.5 between them (mat: both
    objects' material, default Blinn-Phong)."""
    a = {"position": [0, 1.5, 0], "normal": [0, -1, 0], "size": [1, 1], "two_sided": two_sided,
         "radiance": radiance}
    if shadow:
        a["shadow"] = shadow
    mat = mat or {"shader": "blinn_phong", "ks": 0.3, "shininess": 20}
    import rasterizer as rz
    return rz.load_scene({
        "render": {"width": 48, "height": 32, "color_space": "linear", "precision": precision},
        "camera": {"eye": [0, 3, 3], "target": [0, 0, 0]}, "lights": {"ambient": 0, "areas": [a]},
        "objects": [{"primitive": {"type": "plane", "size": 4}, "material": mat},
                    {"primitive": {"type": "plane", "size": 1}, "material": mat,
                     "transform": {"translate": [0, 0.5, 0]}}]})


def area_points(n, seed=0, spread=2.0, grazing=False):
    """(positions on the floor y = 0, tilted unit normals, unit views) for area-light tests;
    grazing: views 73-89° from the normal, towards -z."""
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(-spread, spread, n), np.zeros(n),
                    rng.uniform(-spread, spread, n)], 1)
    nrm = rng.normal(size=(n, 3)) * 0.3 + [0, 1, 0]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    v = rng.normal(size=(n, 3)) * 0.5 + [0, 1, 1]
    if grazing:
        t = [0, 0, 1] - nrm[:, 2:3] * nrm
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        v = t + rng.uniform(0.02, 0.3, (n, 1)) * nrm
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return pos, nrm, v
