"""The resource budget: an estimate of the memory a scene will need, checked before anything
large is allocated (before primitives are built, textures decoded, buffers made).

Counted: frame buffers (width·height·samples), shadow maps (each shadowed light's maps and one
visibility buffer per map resolution), every object's triangles and vertices after
tessellation (primitive parameters, displacement subdivisions), and the texels of every texture an
object samples, with its mip chain (image headers, procedural sizes, the noise lattices). The
per-unit costs are limits.BUDGET_*; the estimate is deliberately simple and errs high. The limit is
render.memory_limit when set, else limits.MEMORY_SHARE of the smallest of: the available memory
(MemAvailable in /proc/meminfo, else sysconf, else limits.FALLBACK_MEMORY), the headroom left under
RLIMIT_AS and RLIMIT_DATA (ulimit -v / -d), and under the cgroup memory limit (v2 memory.max, v1
memory.limit_in_bytes); the message names which one it was. Over it: one SceneError naming the key
of the largest item, the estimate and the limit.

Touches: reads /proc/meminfo and image headers (textures.image_header).
"""
from __future__ import annotations

import os

from rasterizer.core.env import cgroup_chain, cgroup_entries
from rasterizer.core.errors import RenderError
from rasterizer.core.files import BadFile, size_text
from rasterizer.core.limits import (MIP_FILTERS, BUDGET_MIP_TEXEL_BYTES, BUDGET_SAMPLE_BYTES,
                                    BUDGET_SHADOW_TEXEL_BYTES, BUDGET_SHADOW_VIS_BYTES,
                                    BUDGET_TEXEL_BYTES, BUDGET_TRIANGLE_BYTES, BUDGET_VERTEX_BYTES,
                                    FALLBACK_MEMORY, MEMORY_SHARE)
from rasterizer.assets.textures import PROCEDURAL_DEFAULTS, image_header
from rasterizer.scene.lights import LIGHT_TYPES

__all__ = ["memory_available", "memory_source", "out_of_memory", "default_limit", "Budget", "scene_budget"]

_CHANNELS = {"checker": 3, "grid": 3, "noise": 3, "bricks_normal": 3, "waves": 1, "leaf": 4}


def _meminfo() -> int | None:
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f.read(65536).decode("ascii", "replace").splitlines():
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


def _status_kib(field: str) -> int | None:
    """A field of /proc/self/status in bytes (VmSize: the address space in use, VmData: the
    data segment RLIMIT_DATA counts)."""
    try:
        with open("/proc/self/status", "rb") as f:
            for line in f.read(65536).decode("ascii", "replace").splitlines():
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _rlimit_headroom():
    """[(bytes left, source)] under RLIMIT_AS (ulimit -v) and RLIMIT_DATA (ulimit -d)."""
    out = []
    try:
        import resource
    except ImportError:
        return out
    for name, field, what in (("RLIMIT_AS", "VmSize", "the address-space limit (ulimit -v)"),
                              ("RLIMIT_DATA", "VmData", "the data-size limit (ulimit -d)")):
        lim = getattr(resource, name, None)
        if lim is None:
            continue
        try:
            soft = resource.getrlimit(lim)[0]
        except (OSError, ValueError):
            continue
        if soft == resource.RLIM_INFINITY or soft < 0:
            continue
        used = _status_kib(field) or 0
        out.append((max(0, soft - used), what))
    return out


def _cgroup_headroom(proc_cgroup="/proc/self/cgroup", root="/sys/fs/cgroup"):
    """[(bytes left, source)] under this process's cgroup memory limits (v2 memory.max minus
    memory.current; v1 memory.limit_in_bytes minus memory.usage_in_bytes), the cgroup and its
    parents."""
    out = []
    for ctrl, path in cgroup_entries(proc_cgroup):
        if ctrl == "":
            base, files = root, ("memory.max", "memory.current")
        elif "memory" in ctrl.split(","):
            base, files = os.path.join(root, "memory"), ("memory.limit_in_bytes",
                                                         "memory.usage_in_bytes")
        else:
            continue
        for folder in cgroup_chain(base, path):
            try:
                with open(os.path.join(folder, files[0])) as f:
                    limit = f.read(64).strip()
                if limit != "max" and int(limit) < (1 << 60):
                    try:
                        with open(os.path.join(folder, files[1])) as f:
                            used = int(f.read(64).strip())
                    except (OSError, ValueError):
                        used = 0
                    out.append((max(0, int(limit) - used), "the cgroup memory limit"))
            except (OSError, ValueError):
                pass
    return out


def memory_source() -> tuple[int, str]:
    """(bytes, what) of the memory new allocations can have: the smallest of the available
    memory (MemAvailable, else sysconf, else limits.FALLBACK_MEMORY), the headroom under
    RLIMIT_AS and RLIMIT_DATA, and under the cgroup memory limit."""
    free = _meminfo()
    best = (free, "the available memory") if free is not None else \
        (FALLBACK_MEMORY, "an assumed memory size (the available memory cannot be read)")
    for cand in _rlimit_headroom() + _cgroup_headroom():
        if cand[0] < best[0]:
            best = cand
    return best


def memory_available() -> int:
    """Bytes of memory available to new allocations (memory_source)."""
    return memory_source()[0]


def out_of_memory(what: str = "") -> RenderError:
    """The one-line error for a MemoryError that got past the memory budget (this module): what ran out, the default budget's source and how to lower the need."""
    try:
        free, source = memory_source()
        limit = f"; the default memory budget is half of {source}"
    except Exception:  # noqa: BLE001 - the message must not fail
        limit = ""
    where = f" while {what}" if what else ""
    return RenderError(f"out of memory{where}: the process could not allocate what the work "
                       f"needs{limit}; lower the resolution, samples, shadow or texture sizes, "
                       "or set a smaller render.memory_limit / --memory-limit so the budget "
                       "refuses it before rendering")


def default_limit() -> int:
    return int(MEMORY_SHARE * memory_available())


def _tex_size(params) -> tuple[int, int]:
    s = params.get("size", 512)
    return (int(s[0]), int(s[1])) if isinstance(s, (list, tuple)) else (int(s), int(s))


def texture_bytes(tex) -> tuple[int, str]:
    """(estimated bytes, description) of one texture, its mip chain and the work to build it."""
    # mip-mapped filters: the mip chain's build peak (float64 levels and their temporaries) per
    # texel and channel
    mips = BUDGET_MIP_TEXEL_BYTES / BUDGET_TEXEL_BYTES if tex.filter in MIP_FILTERS else 1.0
    if tex.type == "image":
        if tex.array is not None:
            h, w, c = tex.array.shape[0], tex.array.shape[1], tex.array.shape[2] if tex.array.ndim == 3 else 1
        else:
            try:
                hdr = image_header(tex.path) if tex.path is not None else None
            except BadFile:
                hdr = None
            if hdr is None:         # unknown format: assume 4 bytes of pixels per byte of file
                try:
                    n = os.stat(tex.path).st_size * 4
                except (OSError, TypeError):
                    n = 0
                return int(n * BUDGET_TEXEL_BYTES * mips), f"texture {tex.name!r}"
            h, w, c = hdr
        texels = h * w * c
        return int(texels * BUDGET_TEXEL_BYTES * mips), f"texture {tex.name!r} ({w}x{h}x{c} texels)"
    w, h = _tex_size(tex.params)
    c = _CHANNELS.get(tex.type, 4)
    n = int(w * h * c * BUDGET_TEXEL_BYTES * mips)
    what = f"texture {tex.name!r} ({w}x{h}x{c} texels)"
    if tex.type == "noise":
        p = {**PROCEDURAL_DEFAULTS["noise"], **tex.params}
        peak = 0
        for o in range(int(p["octaves"])):
            lat = max(1, int(round(float(p["scale"]) * 2 ** o)))
            peak = max(peak, (lat * lat + 2 * h * lat) * 8)     # the lattice, two gathered rows
        n += peak + 6 * w * h * 8
        what = (f"noise texture {tex.name!r} ({w}x{h}, {p['octaves']} octaves: lattices up to "
                f"{max(1, int(round(float(p['scale']) * 2 ** (int(p['octaves']) - 1))))}² values)")
    return n, what


def _base_bytes(tex) -> int:
    w, h = _tex_size(tex.params)
    return w * h * _CHANNELS.get(tex.type, 4) * BUDGET_TEXEL_BYTES


def tessellated(vertices: int, triangles: int, material) -> tuple[int, int, int]:
    """(vertices, triangles, levels) after the material's geometry displacement (each level splits
    every triangle in four and adds about 1.5 vertices per triangle)."""
    d = getattr(material, "displacement", None)
    if d is None or d.mode != "geometry":
        return vertices, triangles, 0
    v, f = vertices, triangles
    for _ in range(int(d.subdivisions)):
        v, f = v + (3 * f) // 2, 4 * f
    return v, f, int(d.subdivisions)


class Budget:
    """Items (key path, bytes, description) summed and compared with the limit."""

    def __init__(self):
        self.items: list = []
        self._textures: set = set()

    def add(self, path, nbytes: int, what: str):
        self.items.append((tuple(path), int(nbytes), what))

    def frame(self, path, render):
        w, h, s = render.width, render.height, render.samples
        n = w * h * s * BUDGET_SAMPLE_BYTES + (w * h * 3 * 4 if s > 1 else 0)
        self.add(path, n, f"frame buffers ({w}x{h} at {s} spp)")

    def mesh(self, path, vertices: int, triangles: int, material, what: str):
        v, f, levels = tessellated(vertices, triangles, material)
        n = v * BUDGET_VERTEX_BYTES + f * BUDGET_TRIANGLE_BYTES
        if levels:
            what = f"{what}: {f:,} triangles after {levels} displacement subdivisions"
        else:
            what = f"{what}: {f:,} triangles"
        self.add(path, n, what)

    def texture(self, tex, path):
        """One texture (counted once per scene), keyed at its definition: the file of an image,
        the octaves of a noise texture whose lattices dominate, else the size."""
        if id(tex) in self._textures:
            return
        self._textures.add(id(tex))
        n, what = texture_bytes(tex)
        if tex.type == "image":
            sub = ("file",) if tex.path is not None else ()
        elif tex.type == "noise" and "octaves" in what and n > 2 * _base_bytes(tex):
            sub = ("octaves",)
        else:
            sub = ("size",)
        self.add(tuple(path) + sub, n, what)

    def shadows(self, lights):
        """Each shadowed light's maps (its type's map_count(): six for a point light, n² or 2n²
        for an area light's soft shadow) and one visibility buffer per distinct map resolution
        (rasterizer.frame.shadows renders every map of that size into it), keyed at the light's
        shadow.resolution."""
        seen = set()
        for c in LIGHT_TYPES:
            name = c.list_key
            for i, light in enumerate(getattr(lights, name)):
                s = light.shadow
                if s is None:
                    continue
                maps = light.map_count()
                res = int(s.resolution)
                n = maps * res * res * BUDGET_SHADOW_TEXEL_BYTES
                if res not in seen:
                    seen.add(res)
                    n += res * res * BUDGET_SHADOW_VIS_BYTES
                self.add(("lights", name, i, "shadow", "resolution"), n,
                         f"the shadow maps of lights.{name}[{i}] ({maps}x{res}² texels)")

    def total(self) -> int:
        return sum(n for _, n, _ in self.items)

    def check(self, limit: int | None, fail):
        """fail(path, message) when the total is over `limit` (None: default_limit())."""
        given = limit is not None
        source = "render.memory_limit"
        if limit is None:
            free, where = memory_source()
            limit = int(MEMORY_SHARE * free)
            source = f"{MEMORY_SHARE:.0%} of {where}"
        total = self.total()
        if total <= limit or not self.items:
            return
        path, n, what = max(self.items, key=lambda it: it[1])
        fail(path, f"the scene needs an estimated {size_text(total)} of memory, most of it for "
                   f"{what} ({size_text(n)}); the limit is {size_text(limit)} ({source}); "
                   f"raise it with render.memory_limit or --memory-limit")


def scene_budget(scene) -> Budget:
    """The budget of a built scene (a Scene made or changed in Python): frame buffers, shadow
    maps, each object's mesh after tessellation, the textures its material samples."""
    b = Budget()
    b.frame(("render", "samples"), scene.render)
    b.shadows(scene.lights)
    for i, o in enumerate(scene.objects):
        b.mesh(("objects", i), o.mesh.vertex_count, o.mesh.triangle_count, o.material,
               f'object "{o.name}"')
        for tex in o.material.textures():
            b.texture(tex, ("objects", i, "material"))
    return b
