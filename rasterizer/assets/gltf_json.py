"""The glTF 2.0 container, below the scene-level reader (assets/gltf.py): the JSON or GLB
document, typed access to its values (a value of the wrong JSON type is a SceneError naming its
JSON path), and buffers, buffer views and accessors (sparse, normalized, strided) as NumPy arrays.
Buffers a .gltf names go through files.read_checked and the scene's path policy. Pure NumPy."""
from __future__ import annotations

import base64
import json
import math
import struct
from pathlib import Path

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, read_checked
from rasterizer.core.limits import MAX_MESH_BYTES

__all__ = ["Reader", "COMPONENTS", "finite", "flag", "is_int", "show"]

COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
              5126: np.float32}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def finite(v, n=None):
    """v as a float (n None) or an (n,) float64 array when it is a finite JSON number or a list
    of n of them, else None. An integer too large for a float (JSON allows 400 digits) is not
    finite."""
    if n is None:
        if not (is_int(v) or isinstance(v, float)):
            return None
        try:
            x = float(v)
        except OverflowError:
            return None
        return x if math.isfinite(x) else None
    if not isinstance(v, list) or len(v) != n:
        return None
    xs = [finite(x) for x in v]
    return None if None in xs else np.array(xs, np.float64)


def show(v) -> str:
    """A JSON value for a one-line message (long ones cut)."""
    text = repr(v).replace("\n", " ")
    return text if len(text) <= 60 else text[:57] + "..."




class Reader:
    def __init__(self, path: Path, data: bytes, check_path):
        self.path, self.check_path = path, check_path
        self.fname = str(path)
        self.bin = None
        if data[:4] == b"glTF":
            self.doc = self._glb(data)
        else:
            try:
                self.doc = json.loads(data)
            except (ValueError, UnicodeDecodeError) as exc:
                self.fail(f"cannot read mesh: not glTF JSON ({exc})")
        if not isinstance(self.doc, dict):
            self.fail("not glTF: the JSON is not an object")
        asset = self.doc.get("asset")
        ver = str(asset.get("version", "2.0")) if isinstance(asset, dict) else "2.0"
        if not ver.startswith("2"):
            self.fail(f"asset.version {ver!r}: only glTF 2.0 is read")
        self.buffers = [None] * len(self._list("buffers"))

    def fail(self, message):
        raise SceneError(message, file=self.fname)

    def _glb(self, data):
        if len(data) < 20:
            self.fail(f"cannot read mesh: a GLB file is at least 20 bytes, this one has {len(data)}")
        _, version, length = struct.unpack_from("<III", data, 0)
        if version != 2:
            self.fail(f"GLB version {version}: only glTF 2.0 is read")
        if length > len(data):
            self.fail(f"cannot read mesh: the GLB header says {length} bytes, the file has "
                      f"{len(data)}")
        off, doc = 12, None
        while off + 8 <= length:
            clen, ctype = struct.unpack_from("<II", data, off)
            chunk = data[off + 8: off + 8 + clen]
            if len(chunk) != clen:
                self.fail(f"GLB chunk at byte {off} declares {clen} bytes past the end of the file")
            if ctype == 0x4E4F534A:
                try:
                    doc = json.loads(chunk)
                except (ValueError, UnicodeDecodeError) as exc:
                    self.fail(f"GLB JSON chunk is not JSON: {exc}")
            elif ctype == 0x004E4942 and self.bin is None:
                self.bin = chunk
            off += 8 + clen + (-clen % 4)
        if doc is None:
            self.fail("GLB file has no JSON chunk")
        return doc

    def _list(self, key):
        return self.seq(self.doc.get(key, []), key)

    # Typed access to the JSON: a value of the wrong JSON type is a SceneError naming its path.
    def obj(self, v, where, default=None):
        """v as a JSON object (default when v is None and a default is given)."""
        if v is None and default is not None:
            return default
        if not isinstance(v, dict):
            self.fail(f"{where}: expected an object, got {show(v)}")
        return v

    def seq(self, v, where):
        if not isinstance(v, list):
            self.fail(f"{where}: expected a list, got {show(v)}")
        return v

    def indices(self, v, where):
        """A list of node indices (ints >= 0)."""
        if not isinstance(v, list) or not all(is_int(i) and i >= 0 for i in v):
            self.fail(f"{where}: expected a list of node indices, got {show(v)}")
        return v

    def integer(self, v, where, lo=0):
        if not is_int(v) or v < lo:
            self.fail(f"{where}: {show(v)}: expected an integer >= {lo}")
        return v

    def number(self, v, where, lo=-math.inf, hi=math.inf, what=None):
        """A finite JSON number in [lo, hi]; `what` says the range in the message."""
        x = finite(v)
        if x is not None and lo <= x <= hi:
            return x
        self.fail(f"{where}: {show(v)}: expected {what or f'a finite number in [{lo}, {hi}]'}")

    def numbers(self, v, n, where):
        """n finite JSON numbers as float64."""
        a = finite(v, n)
        if a is not None:
            return a
        self.fail(f"{where}: {show(v)}: expected {n} finite numbers")

    def item(self, key, index, where):
        items = self._list(key)
        if not is_int(index) or not 0 <= index < len(items):
            self.fail(f"{where}: {key} index {index!r} out of range (the file has {len(items)} "
                      f"{key})")
        it = items[index]
        if not isinstance(it, dict):
            self.fail(f"{key}[{index}]: expected an object")
        return it

    def _uri_bytes(self, uri, where, limit, what):
        if uri.startswith("data:"):
            head, _, body = uri.partition(",")
            try:
                return base64.b64decode(body, validate=False) if head.endswith(";base64") \
                    else body.encode()
            except ValueError as exc:
                self.fail(f"{where}: bad data URI ({exc})")
        from rasterizer.assets.mesh_files import locate_side_file
        p = locate_side_file(self.path, uri)
        try:
            if self.check_path is not None:
                self.check_path(p, f'file "{uri}" named by the mesh')
            return read_checked(p, limit, what)
        except BadFile as e:
            self.fail(f'{where}: file "{uri}" ({p}) {e.message}')

    def buffer(self, index, where):
        if is_int(index) and 0 <= index < len(self.buffers) and self.buffers[index] is not None:
            return self.buffers[index]
        b = self.item("buffers", index, where)
        uri = b.get("uri")
        if uri is not None and not isinstance(uri, str):
            self.fail(f"buffers[{index}].uri: {show(uri)}: expected a string")
        if uri is None:
            if index != 0 or self.bin is None:
                self.fail(f"buffers[{index}]: no uri and no GLB binary chunk")
            data = self.bin
        else:
            data = self._uri_bytes(uri, f"buffers[{index}]", MAX_MESH_BYTES, "mesh side")
        n = self.integer(b.get("byteLength"), f"buffers[{index}].byteLength")
        if n > len(data):
            self.fail(f"buffers[{index}]: byteLength {n!r} but {len(data)} bytes were read")
        self.buffers[index] = data
        return data

    def view(self, index, where):
        bv = self.item("bufferViews", index, where)
        where = f"bufferViews[{index}]"
        data = self.buffer(bv.get("buffer", -1), where)
        off = self.integer(bv.get("byteOffset", 0), f"{where}.byteOffset")
        n = self.integer(bv.get("byteLength"), f"{where}.byteLength")
        stride = bv.get("byteStride")
        if stride is not None:
            stride = self.integer(stride, f"{where}.byteStride", lo=1)
        if off + n > len(data):
            self.fail(f"{where}: byteOffset {off!r} + byteLength {n!r} exceeds its buffer "
                      f"({len(data)} bytes)")
        return data[off:off + n], stride

    def accessor(self, index, where):
        acc = self.item("accessors", index, where)
        where = f"accessors[{index}]"
        ctype, atype, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if not is_int(ctype) or ctype not in COMPONENTS or not isinstance(atype, str) \
                or atype not in _WIDTH or not is_int(count) or count < 0:
            self.fail(f"{where}: componentType {ctype!r}, type {atype!r}, count {count!r}: "
                      f"expected one of {sorted(COMPONENTS)}, one of {', '.join(_WIDTH)} and a "
                      f"count >= 0")
        dt = np.dtype(COMPONENTS[ctype]).newbyteorder("<")
        width = _WIDTH[atype]
        if "bufferView" in acc:
            data, stride = self.view(acc["bufferView"], where)
            off = self.integer(acc.get("byteOffset", 0), f"{where}.byteOffset")
            elem = dt.itemsize * width
            stride = stride or elem
            if stride < elem:
                self.fail(f"{where}: byteOffset {off!r} / byteStride {stride!r} invalid")
            need = off + (count - 1) * stride + elem if count else 0
            if need > len(data):
                self.fail(f"{where}: {count} x {atype} {dt.name} from byte {off} (stride {stride}) "
                          f"needs {need} bytes, its bufferView has {len(data)}")
            raw = np.frombuffer(data, np.uint8, count=max(need - off, 0), offset=off) \
                if count else np.zeros(0, np.uint8)
            if count:
                rows = np.lib.stride_tricks.as_strided(raw, (count, elem), (stride, 1))
                out = np.ascontiguousarray(rows).view(dt).reshape(count, width)
            else:
                out = np.zeros((0, width), dt)
            out = out.copy()
        else:
            out = np.zeros((count, width), dt)
        sp = acc.get("sparse")
        if sp is not None:
            sp = self.obj(sp, f"{where}.sparse")
            n = self.integer(sp.get("count", 0), f"{where}.sparse.count")
            ii = self.obj(sp.get("indices"), f"{where}.sparse.indices")
            vv = self.obj(sp.get("values"), f"{where}.sparse.values")
            ict = ii.get("componentType")
            idt = COMPONENTS.get(ict) if ict in (5121, 5123, 5125) and is_int(ict) else None
            if idt is None:
                self.fail(f"{where}.sparse.indices.componentType: {show(ict)}: expected 5121, "
                          f"5123 or 5125")
            idata, _ = self.view(ii.get("bufferView", -1), f"{where}.sparse.indices")
            vdata, _ = self.view(vv.get("bufferView", -1), f"{where}.sparse.values")
            ioff = self.integer(ii.get("byteOffset", 0), f"{where}.sparse.indices.byteOffset")
            voff = self.integer(vv.get("byteOffset", 0), f"{where}.sparse.values.byteOffset")
            try:
                idx = np.frombuffer(idata, idt, n, ioff).astype(np.int64)
                val = np.frombuffer(vdata, dt, n * width, voff).reshape(n, width)
            except ValueError:
                self.fail(f"{where}.sparse: {n} values do not fit their bufferViews")
            if n and (idx.min() < 0 or idx.max() >= count):
                self.fail(f"{where}.sparse: index {int(idx.max())} out of range (count {count})")
            out[idx] = val
        if acc.get("normalized") and dt.kind in "iu":
            scale = float(np.iinfo(dt).max)
            out = np.maximum(out.astype(np.float64) / scale, -1.0)
        return out



def flag(r, v, where) -> bool:
    if not isinstance(v, bool):
        r.fail(f"{where}: {show(v)}: expected true or false")
    return v
