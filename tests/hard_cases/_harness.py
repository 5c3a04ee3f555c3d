"""The machinery behind the named hard cases: case records, one runner per kind, shared checks.

Two kinds of case:

* ``ArrayCase`` - clip-space vertices + faces fed straight to ``rasterizer.frame.pipeline.visibility``
  (the fast path). Every array case is checked against the NumPy oracle
  (``rasterizer.oracle.raster``): ``tri_id`` and ``zkey`` bit for bit, ``b0``/``b1`` to 1e-5, plus the
  invariants (finite buffers, barycentrics in [0, 1] with b2 = 1 - b0 - b1 >= -1e-6, empty samples
  cleared) and the case's own expectations (exact covered-sample count, "every sample covered
  exactly once", the winning id, stats counters).
* ``SceneCase`` - a scene dict rendered through ``rasterizer.load_scene`` + ``Renderer`` (all AOVs
  the scene supports), or the exact error the loader/renderer must raise.

Adding a case = appending one record to the CASES list of a group file (and one line to README.md;
``test_readme.py`` fails when the README misses a case).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from rasterizer.frame import pipeline
from rasterizer.oracle import raster
from rasterizer.tiles.visibility import ZKEY_EMPTY
from rasterizer.core.sample_patterns import sample_offsets
from raster_helpers import win_to_clip as win  # noqa: F401  (shared with the other tests)

# ----------------------------------------------------------------------------- geometry helpers




def soup(n):
    """faces [[0,1,2],[3,4,5],...] for n independent triangles."""
    return np.arange(3 * n, dtype=np.int32).reshape(n, 3)


def sample_xy(width, height, spp):
    """(H, W, S) float64 sample positions in pixels."""
    off = sample_offsets(spp)
    x = np.arange(width)[None, :, None] + off[None, None, :, 0] / 256.0
    y = np.arange(height)[:, None, None] + off[None, None, :, 1] / 256.0
    return np.broadcast_arrays(x, y)


# ----------------------------------------------------------------------------- array cases


@dataclass
class ArrayCase:
    name: str
    asserts: str                              # one line for README.md: what this case pins down
    clip: np.ndarray
    faces: np.ndarray
    width: int = 32
    height: int = 32
    spp: int = 1
    cull: str = "none"
    projection: str = "perspective"
    covered: int | None = None                # exact number of samples with a winner
    once: str | np.ndarray | None = None      # "all": every sample covered exactly once (coverage
                                              # count == 1); or an (H,W,S) bool mask of such samples
    winner: int | None = None                 # every covered sample's tri_id (1-based)
    stats: dict = field(default_factory=dict)  # exact stats values
    stats_min: dict = field(default_factory=dict)  # stats lower bounds (e.g. triangles_clipped: 1)
    tile_sizes: tuple = (32,)                 # all must give bitwise identical buffers
    compare_reference: bool = True
    extra: Callable | None = None             # extra(vis, stats, case) for anything bespoke
    xfail: str | None = None                  # known library bug: reason (strict xfail)

    def __str__(self):
        return self.name


def params(cases):
    """pytest parameters for a CASES list: id = case name, strict xfail for known bugs."""
    import pytest
    return [pytest.param(c, id=c.name,
                         marks=[pytest.mark.xfail(strict=True, reason=c.xfail)] if c.xfail else [])
            for c in cases]


def fast(case, tile_size=32):
    stats = {}
    v = pipeline.visibility(case.clip, case.faces, case.width, case.height, case.spp, case.cull,
                            case.projection, tile_size=tile_size, stats=stats)
    # the pipeline may hand out views of reusable buffers: copy
    return (v.tri_id.copy(), v.zkey.copy(), v.b0.copy(), v.b1.copy()), stats


def check_buffers(tri_id, zkey, b0, b1, spp=None):
    """Invariants every visibility buffer must satisfy."""
    for name, a in (("zkey", zkey), ("b0", b0), ("b1", b1)):
        assert not np.isnan(a).any(), f"NaN in {name}"
    assert np.isfinite(b0).all() and np.isfinite(b1).all()
    hit = tri_id > 0
    assert (tri_id >= 0).all()
    # zkey may be -inf for w ~ 1e-45 (−1/w overflows float32), never NaN/+inf
    assert not np.isposinf(zkey[hit]).any()
    assert (zkey[~hit] == ZKEY_EMPTY).all(), "empty samples must keep the empty depth key"
    assert (b0[~hit] == 0).all() and (b1[~hit] == 0).all(), "empty samples must have b0 = b1 = 0"
    b0h = b0[hit].astype(np.float64)
    b1h = b1[hit].astype(np.float64)
    assert ((b0h >= 0) & (b0h <= 1)).all(), "b0 outside [0, 1]"
    assert ((b1h >= 0) & (b1h <= 1)).all(), "b1 outside [0, 1]"
    b2 = 1.0 - b0h - b1h
    assert (b2 >= -1e-6).all(), f"b2 = 1 - b0 - b1 < -1e-6 (min {b2.min() if b2.size else 0})"


def run_array_case(case: ArrayCase):
    outs = {}
    for ts in case.tile_sizes:
        outs[ts] = fast(case, ts)
    (tri_id, zkey, b0, b1), stats = outs[case.tile_sizes[0]]
    for ts, ((t2, z2, c0, c1), _s) in outs.items():
        assert np.array_equal(tri_id, t2), f"tri_id differs for tile size {ts}"
        assert np.array_equal(zkey.view(np.uint32), z2.view(np.uint32)), f"zkey differs, tile {ts}"
        assert np.array_equal(b0.view(np.uint32), c0.view(np.uint32)), f"b0 differs, tile {ts}"
        assert np.array_equal(b1.view(np.uint32), c1.view(np.uint32)), f"b1 differs, tile {ts}"
    check_buffers(tri_id, zkey, b0, b1)
    assert tri_id.shape == (case.height, case.width, len(sample_offsets(case.spp)))
    assert stats["samples_covered"] == int((tri_id > 0).sum())

    if case.compare_reference:
        with np.errstate(all="ignore"):
            ref = raster.visibility(case.clip, case.faces, case.width, case.height, case.spp,
                                       case.cull, case.projection)
        diff = int((ref.tri_id != tri_id).sum())
        assert diff == 0, f"tri_id differs from the reference at {diff} samples"
        assert np.array_equal(ref.zkey.view(np.uint32), zkey.view(np.uint32)), "zkey != reference"
        np.testing.assert_allclose(b0, ref.b0, atol=1e-5, rtol=0)
        np.testing.assert_allclose(b1, ref.b1, atol=1e-5, rtol=0)

    if case.covered is not None:
        assert int((tri_id > 0).sum()) == case.covered, \
            f"covered {int((tri_id > 0).sum())} samples, expected {case.covered}"
    if case.once is not None:
        with np.errstate(all="ignore"):
            cov = raster.coverage(case.clip, case.faces, case.width, case.height, case.spp,
                                     case.cull)
        mask = np.ones(cov.shape, bool) if isinstance(case.once, str) else case.once
        assert (cov[mask] == 1).all(), (f"{int((cov[mask] == 0).sum())} cracks, "
                                        f"{int((cov[mask] > 1).sum())} double hits")
        assert (cov <= 1).all(), f"{int((cov > 1).sum())} double hits"
        assert ((tri_id > 0) == (cov > 0)).all()
    if case.winner is not None:
        assert (tri_id > 0).any(), "nothing drawn"
        got = np.unique(tri_id[tri_id > 0])
        assert got.tolist() == [case.winner], f"winners {got.tolist()}, expected {case.winner}"
    for k, v in case.stats.items():
        assert stats[k] == v, f"stats[{k!r}] = {stats[k]}, expected {v}"
    for k, v in case.stats_min.items():
        assert stats[k] >= v, f"stats[{k!r}] = {stats[k]}, expected >= {v}"
    if case.extra is not None:
        case.extra((tri_id, zkey, b0, b1), stats, case)
    return (tri_id, zkey, b0, b1), stats


# ----------------------------------------------------------------------------- scene cases


def base_scene(**sections) -> dict:
    """A tiny lit scene: a 2x2 quad facing +Z at the origin, camera at z = 4, 16x16 pixels."""
    d = {
        "render": {"width": 16, "height": 16, "samples": 1},
        "camera": {"eye": [0, 0, 4], "target": [0, 0, 0], "fov": 45, "near": 0.1, "far": 50},
        "lights": {"ambient": 0.2, "points": [{"position": [1, 2, 3], "intensity": 10}]},
        "materials": {"m": {"shader": "blinn_phong", "color": [0.8, 0.3, 0.2], "ka": 0.1,
                            "ks": 0.5, "shininess": 30}},
        "objects": [{"primitive": {"type": "plane", "size": 2},
                     "transform": {"rotate": [90, 0, 0]}, "material": "m"}],
    }
    for k, v in sections.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    return d


@dataclass
class SceneCase:
    name: str
    asserts: str
    scene: dict | Callable                    # dict, or callable(tmp_path) -> dict / path
    aovs: tuple = ("depth", "triangle_id", "position")
    error: type | None = None                 # expected exception type (SceneError/RenderError)
    message: tuple = ()                       # substrings the error message must contain
    covered_min: int | None = None            # at least this many samples covered
    covered: int | None = None                # exactly this many
    check: Callable | None = None             # check(frame, scene) for anything bespoke
    camera: Callable | None = None            # camera(scene) -> camera passed to render()
    xfail: str | None = None                  # known library bug: reason (strict xfail)
    full_checks: bool = True                  # False: only colour finiteness (huge images)

    def __str__(self):
        return self.name


def check_frame(frame, full=True):
    assert np.isfinite(frame.color).all(), "non-finite colour"
    if not full:
        return
    assert np.isfinite(frame.depth).all(), "non-finite depth"
    for k, a in frame.aovs.items():
        assert np.isfinite(a).all(), f"non-finite AOV {k}"
    v = frame.visibility
    check_buffers(v.tri_id, v.zkey, v.b0, v.b1)
    assert (frame.color >= 0).all(), "negative radiance"


def run_scene_case(case: SceneCase, tmp_path):
    import pytest

    import rasterizer
    src = case.scene(tmp_path) if callable(case.scene) else case.scene
    if case.error is not None:
        with pytest.raises(case.error) as ei:
            sc = rasterizer.load_scene(src)
            rasterizer.Renderer(sc, aovs=case.aovs).render(
                camera=case.camera(sc) if case.camera else None, visibility=True)
        msg = str(ei.value)
        for m in case.message:
            assert m in msg, f"{m!r} not in error message {msg!r}"
        assert "\n" not in msg, "error messages are one line"
        return None, None
    sc = rasterizer.load_scene(src)
    R = rasterizer.Renderer(sc, aovs=case.aovs)
    frame = R.render(camera=case.camera(sc) if case.camera else None, visibility=True)
    check_frame(frame, case.full_checks)
    n = frame.stats["samples_covered"]
    if case.covered is not None:
        assert n == case.covered, f"covered {n}, expected {case.covered}"
    if case.covered_min is not None:
        assert n >= case.covered_min, f"covered {n}, expected >= {case.covered_min}"
    if case.check is not None:
        case.check(frame, sc)
    return frame, sc


def all_case_names(modules) -> list[str]:
    names = []
    for m in modules:
        names += [c.name for c in getattr(m, "CASES", [])]
    return names


def isclose(a, b, tol=1e-6):
    return math.isclose(float(a), float(b), rel_tol=tol, abs_tol=tol)


def check_thread_independence(case: ArrayCase, threads=(1, 2)):
    """Bitwise identical buffers for every thread count (numba.set_num_threads)."""
    import numba
    before = numba.get_num_threads()
    outs = []
    try:
        for n in threads:
            numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
            (t, z, b0, b1), _ = fast(case, case.tile_sizes[0])
            outs.append((t, z.view(np.uint32), b0.view(np.uint32), b1.view(np.uint32)))
    finally:
        numba.set_num_threads(before)
    for o in outs[1:]:
        for a, b in zip(outs[0], o):
            assert np.array_equal(a, b), "buffers depend on the thread count"
