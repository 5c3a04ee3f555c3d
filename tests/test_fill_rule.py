"""Fill-rule watertightness: meshes that tile a rectangle cover each sample inside it exactly once.

The outline is an axis-aligned rectangle in fixed point, so "inside" is known analytically:
X0 <= SX < X1 and Y0 <= SY < Y1 (top and left borders included, bottom and right excluded).
Interior vertices are jittered, border vertices slide along their border; every triangle gets a
random winding and a random rotation of its vertex order; vertices get random power-of-two w
(exact perspective divide). Hits per sample are counted by rasterizing each triangle alone, on
the reference (its coverage helper and its visibility) and on the fast path.
"""
import numpy as np
import pytest

from rasterizer.frame import pipeline as P
from rasterizer.oracle import raster as R
from rasterizer.core.sample_patterns import sample_offsets
from raster_helpers import fixed_to_clip, sample_positions

W = H = 64
X0, X1 = 4 * 256 + 128, 60 * 256 + 128      # borders through sample centres (spp = 1)
Y0, Y1 = 3 * 256 + 96, 61 * 256 + 32         # ... and through spp = 4 sample rows


def inside_mask(spp):
    SX, SY = sample_positions(W, H, sample_offsets(spp))
    return (SX >= X0) & (SX < X1) & (SY >= Y0) & (SY < Y1)


def _randomise_triangles(rng, faces):
    faces = faces.copy()
    flip = rng.random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, [0, 2, 1]]
    for k in (1, 2):
        rot = rng.random(len(faces)) < 1 / 3
        faces[rot] = np.roll(faces[rot], k, axis=1)
    return faces


def _to_clip(rng, X, Y):
    w = 2.0 ** rng.integers(-2, 3, size=len(X))
    # orthographic key z/w is then the constant 0.25 exactly; perspective key -1/w varies
    return fixed_to_clip(X, Y, W, H, z=0.25, w=w)


def jittered_grid(seed, nx=7, ny=6):
    rng = np.random.default_rng(seed)
    gx = np.linspace(X0, X1, nx + 1)
    gy = np.linspace(Y0, Y1, ny + 1)
    cx, cy = (X1 - X0) / nx, (Y1 - Y0) / ny
    X, Y = np.meshgrid(gx, gy)                                  # (ny+1, nx+1)
    jx = rng.uniform(-0.22, 0.22, X.shape) * cx
    jy = rng.uniform(-0.22, 0.22, Y.shape) * cy
    jx[:, [0, -1]] = 0                                          # left/right borders: slide in y
    jy[[0, -1], :] = 0                                          # top/bottom borders: slide in x
    X = np.rint(X + jx).astype(np.int64)
    Y = np.rint(Y + jy).astype(np.int64)
    X[:, 0], X[:, -1], Y[0, :], Y[-1, :] = X0, X1, Y0, Y1
    # snap some vertices onto sample centres so edges run exactly through samples
    on_centre = rng.random(X.shape) < 0.3
    on_centre[:, [0, -1]] = on_centre[[0, -1], :] = False
    X[on_centre] = (X[on_centre] // 256) * 256 + 128
    Y[on_centre] = (Y[on_centre] // 256) * 256 + 128
    idx = np.arange(X.size).reshape(X.shape)
    faces = []
    for j in range(ny):
        for i in range(nx):
            a, b, c, d = idx[j, i], idx[j, i + 1], idx[j + 1, i + 1], idx[j + 1, i]
            if rng.random() < 0.5:
                faces += [[a, b, c], [a, c, d]]
            else:
                faces += [[a, b, d], [b, c, d]]
    faces = np.array(faces, np.int64)
    _assert_no_foldover(X.ravel(), Y.ravel(), faces)
    return _to_clip(rng, X.ravel(), Y.ravel()), _randomise_triangles(rng, faces).astype(np.int32)


def fan(seed, n=1000):
    rng = np.random.default_rng(seed)
    w, h = X1 - X0, Y1 - Y0
    perimeter = 2 * (w + h)
    t = np.sort(rng.choice(np.arange(1, perimeter), size=n - 4, replace=False))
    t = np.unique(np.concatenate([[0, w, w + h, 2 * w + h], t]))
    X = np.where(t < w, X0 + t, np.where(t < w + h, X1, np.where(t < 2 * w + h, X1 - (t - w - h), X0)))
    Y = np.where(t < w, Y0, np.where(t < w + h, Y0 + (t - w), np.where(t < 2 * w + h, Y1, Y1 - (t - 2 * w - h))))
    # the shared centre vertex sits exactly on a sample centre
    cx = (X0 + int(rng.integers(10, 40)) * 256)
    cy = (Y0 - 96 + 128 + int(rng.integers(10, 40)) * 256)
    X = np.concatenate([[cx], X]).astype(np.int64)
    Y = np.concatenate([[cy], Y]).astype(np.int64)
    m = len(t)
    k = np.arange(m)
    faces = np.stack([np.zeros(m, np.int64), 1 + k, 1 + (k + 1) % m], axis=1)
    _assert_no_foldover(X, Y, faces)
    return _to_clip(rng, X, Y), _randomise_triangles(rng, faces).astype(np.int32)


def _assert_no_foldover(X, Y, faces):
    a, b, c = faces.T
    area = (X[b] - X[a]) * (Y[c] - Y[a]) - (Y[b] - Y[a]) * (X[c] - X[a])
    assert (area > 0).all(), "test mesh must be a proper tiling (consistent orientation)"


def hits_per_sample(rasterize, clip, faces, spp):
    """Count, per sample, how many triangles cover it when each is rasterized alone."""
    hits = np.zeros((H, W, spp), np.int32)
    for f in range(len(faces)):
        vis = rasterize(clip, faces[f:f + 1], W, H, spp=spp, projection="orthographic")
        hits += vis.tri_id > 0
    return hits


MESHES = {
    "grid0": lambda: jittered_grid(0),
    "grid1": lambda: jittered_grid(1, nx=5, ny=9),
    "fan": lambda: fan(7),
}


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("mesh", sorted(MESHES))
def test_reference_covers_each_inside_sample_once(mesh, spp):
    clip, faces = MESHES[mesh]()
    inside = inside_mask(spp)
    cover = R.coverage(clip, faces, W, H, spp=spp)
    assert cover.max() <= 1
    assert np.array_equal(cover, inside.astype(np.int32))
    assert R.covered_sample_count(clip, faces, W, H, spp=spp).sum() == inside.sum()
    if mesh != "fan":       # also through visibility(), triangle by triangle
        assert np.array_equal(hits_per_sample(R.visibility, clip, faces, spp), inside)


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("mesh", sorted(MESHES))
def test_fast_path_covers_each_inside_sample_once(mesh, spp):
    clip, faces = MESHES[mesh]()
    inside = inside_mask(spp)
    hits = hits_per_sample(P.visibility, clip, faces, spp)
    assert hits.max() <= 1, f"{int((hits > 1).sum())} samples covered twice"
    assert np.array_equal(hits, inside.astype(np.int32)), \
        f"{int((inside & (hits == 0)).sum())} holes, {int((~inside & (hits > 0)).sum())} outside"


@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("mesh", sorted(MESHES))
def test_fast_path_whole_mesh_single_owner(mesh, spp):
    # all at once at one constant depth: the lowest covering index wins; submitted in reverse the
    # highest one wins; both agree on every sample iff exactly one triangle covers it
    clip, faces = MESHES[mesh]()
    inside = inside_mask(spp)
    fwd = P.visibility(clip, faces, W, H, spp=spp, projection="orthographic").tri_id.copy()
    rev = P.visibility(clip, faces[::-1], W, H, spp=spp, projection="orthographic").tri_id.copy()
    rev_orig = np.where(rev > 0, len(faces) - rev + 1, 0)
    assert np.array_equal(fwd > 0, inside)
    assert np.array_equal(fwd, rev_orig)
    ref = R.visibility(clip, faces, W, H, spp=spp, projection="orthographic")
    assert np.array_equal(fwd, ref.tri_id)


def test_block_class_accepts_and_rejects_exactly():
    """raster._block_class (trivial accept / reject of a block at one sample per pixel) against
    the edge tests sample by sample: 1 only when every sample is inside all three edges, -1
    only when none is inside some edge."""
    from numba import njit
    from rasterizer.tiles.raster import _block_class as kernel
    block_class = njit(lambda *a: kernel(*a))      # an internal kernel has no Python entry
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(3000):
        n, h = (int(v) for v in rng.integers(1, 9, 2))
        d = rng.integers(-3000, 3000, 3) * int(rng.choice([1, 256]))
        v = rng.integers(-3000, 3000, 3) * int(rng.choice([1, 256]))
        d[rng.random(3) < 0.1] = 0
        v[rng.random(3) < 0.1] = 0
        r = rng.integers(-20000, 60000, 3)
        i, k = np.meshgrid(np.arange(n), np.arange(h))
        w = r[:, None, None] + i[None] * d[:, None, None] + k[None] * v[:, None, None]
        got = block_class(*(int(x) for x in r), *(int(x) for x in d), *(int(x) for x in v), n, h)
        seen.add(got)
        if got == 1:
            assert (w >= 0).all()
        elif got == -1:
            assert not (w >= 0).all(axis=0).any()
        else:
            assert not (w >= 0).all() and all((w[e] >= 0).any() for e in range(3))
    assert seen == {-1, 0, 1}


@pytest.mark.parametrize("spp", [1, 4])
def test_large_overlapping_triangles_match_the_reference_bit_for_bit(spp):
    """Triangles spanning several tiles (whole 8x8 blocks and tiles inside them: the trivially
    accepted blocks' depth-only runs) at varying depth, overlapping: winners and depth keys as
    the reference's, sample for sample."""
    rng = np.random.default_rng(11)
    n = 12
    clip = np.zeros((3 * n, 4), np.float32)
    clip[:, :2] = rng.uniform(-1.6, 1.6, (3 * n, 2))
    clip[:, 3] = rng.uniform(0.5, 3.0, 3 * n)
    clip[:, 2] = rng.uniform(0.0, 0.9, 3 * n) * clip[:, 3]
    clip[:, :2] *= clip[:, 3:4]
    faces = np.arange(3 * n, dtype=np.int64).reshape(n, 3)
    got = P.visibility(clip, faces, 300, 200, spp=spp)
    ref = R.visibility(clip, faces, 300, 200, spp=spp)
    assert (got.tri_id > 0).mean() > 0.5
    assert np.array_equal(got.tri_id, ref.tri_id)
    assert np.array_equal(got.zkey.view(np.int32), ref.zkey.view(np.int32))
