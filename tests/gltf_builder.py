"""A tiny glTF 2.0 writer for the tests: meshes, nodes, materials, textures, samplers, cameras
and KHR_lights_punctual lights into one .gltf (+ .bin) or .glb, with exactly the JSON a test
asks for (broken files included)."""
import io
import json
import struct

import numpy as np
from PIL import Image


class Gltf:
    def __init__(self):
        self.doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}],
                    "nodes": [], "meshes": [], "accessors": [], "bufferViews": [],
                    "buffers": []}
        self.bin = bytearray()

    def _view(self, data: bytes) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.bin),
                                        "byteLength": len(data)})
        self.bin += data
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, a, ctype=5126, **extra) -> int:
        a = np.asarray(a)
        dt = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[ctype]
        a2 = a.reshape(len(a), -1).astype(dt)
        kind = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}[a2.shape[1]]
        acc = {"bufferView": self._view(a2.tobytes()), "componentType": ctype,
               "count": len(a2), "type": kind, **extra}
        if ctype == 5126 and kind == "VEC3":
            acc["min"], acc["max"] = a2.min(0).tolist(), a2.max(0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def mesh(self, primitives) -> int:
        """primitives: [dict(positions=, faces=, normals=, uv0=, uv1=, colors=, tangents=,
        material=)]."""
        prims = []
        for p in primitives:
            attrs = {"POSITION": self.accessor(p["positions"])}
            for key, name in (("normals", "NORMAL"), ("uv0", "TEXCOORD_0"), ("uv1", "TEXCOORD_1"),
                              ("colors", "COLOR_0"), ("tangents", "TANGENT")):
                if p.get(key) is not None:
                    attrs[name] = self.accessor(p[key])
            prim = {"attributes": attrs,
                    "indices": self.accessor(np.asarray(p["faces"]).reshape(-1), 5125)}
            if p.get("material") is not None:
                prim["material"] = p["material"]
            prims.append(prim)
        self.doc["meshes"].append({"primitives": prims})
        return len(self.doc["meshes"]) - 1

    def node(self, root=True, **node) -> int:
        self.doc["nodes"].append(node)
        i = len(self.doc["nodes"]) - 1
        if root:
            self.doc["scenes"][0]["nodes"].append(i)
        return i

    def image(self, rgb_array) -> int:
        buf = io.BytesIO()
        Image.fromarray(np.asarray(rgb_array, np.uint8)).save(buf, format="PNG")
        v = self._view(buf.getvalue())
        self.doc.setdefault("images", []).append({"bufferView": v, "mimeType": "image/png"})
        return len(self.doc["images"]) - 1

    def texture(self, image, sampler=None) -> int:
        t = {"source": image}
        if sampler is not None:
            self.doc.setdefault("samplers", []).append(sampler)
            t["sampler"] = len(self.doc["samplers"]) - 1
        self.doc.setdefault("textures", []).append(t)
        return len(self.doc["textures"]) - 1

    def material(self, **m) -> int:
        self.doc.setdefault("materials", []).append(m)
        return len(self.doc["materials"]) - 1

    def light(self, **light) -> int:
        lights = self.doc.setdefault("extensions", {}).setdefault(
            "KHR_lights_punctual", {}).setdefault("lights", [])
        lights.append(light)
        return len(lights) - 1

    def camera(self, **cam) -> int:
        self.doc.setdefault("cameras", []).append(cam)
        return len(self.doc["cameras"]) - 1

    def write_glb(self, path):
        js = json.dumps(self.doc).encode()
        js += b" " * (-len(js) % 4)
        binary = bytes(self.bin) + b"\0" * (-len(self.bin) % 4)
        self.doc["buffers"] = [{"byteLength": len(self.bin)}]
        js = json.dumps(self.doc).encode()
        js += b" " * (-len(js) % 4)
        body = struct.pack("<II", len(js), 0x4E4F534A) + js + \
            struct.pack("<II", len(binary), 0x004E4942) + binary
        path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
        return path

    def write_gltf(self, path, bin_name=None):
        bin_name = bin_name or path.with_suffix(".bin").name
        self.doc["buffers"] = [{"uri": bin_name, "byteLength": len(self.bin)}]
        (path.parent / bin_name).write_bytes(bytes(self.bin))
        path.write_text(json.dumps(self.doc))
        return path


QUAD = dict(positions=[[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
            faces=[[0, 1, 2], [0, 2, 3]], normals=[[0, 0, 1]] * 4,
            uv0=[[0, 1], [1, 1], [1, 0], [0, 0]])          # glTF UVs: v = 0 at the image's top


def ortho_camera(g, name="front", z=5.0):
    """An orthographic camera at (0, 0, z) looking down -Z, 2 x 2 units: the quad fills it."""
    c = g.camera(type="orthographic", name=name,
                 orthographic={"xmag": 1.0, "ymag": 1.0, "znear": 0.1, "zfar": 20.0})
    g.node(camera=c, translation=[0, 0, z], name=name)
    return c
