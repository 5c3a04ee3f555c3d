"""Inputs users actually have reach the renderer normalised: read-only, non-contiguous and oddly
typed arrays (a PIL image's, np.frombuffer's, slices), every PIL image mode a texture file or a
trimesh material hands over (palette, grey, grey + alpha, 16-bit, RGBA), and OBJ files with
relative (negative) indices. No numba error may reach the user: these render."""
import numpy as np
import pytest
from PIL import Image

import rasterizer as rz
from rasterizer.assets.mesh_files import load_mesh
from rasterizer.assets.textures import srgb_to_linear


def _readonly(a):
    a = np.array(a)
    a.setflags(write=False)
    return a


def _quad_scene(texture, size=8):
    """A unit quad filling an orthographic view, unlit (color shader) with `texture`."""
    s = rz.Scene(width=size, height=size)
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    s.add(rz.Mesh(v, f, uvs=uv), material=rz.Material(shader="color", color=texture))
    s.camera = rz.Camera.orthographic(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0), height=2,
                                      near=0.1, far=10)
    return s


def test_readonly_and_strided_arrays_render():
    """Read-only, Fortran-ordered, strided and int64/float64 inputs: the same image as plain
    writable float32 / int32 arrays."""
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]], np.int64)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)
    img = np.zeros((4, 4, 3), np.uint8)
    img[:2] = (255, 0, 0)
    img[2:] = (0, 0, 255)

    def render(mesh, tex):
        s = rz.Scene(width=8, height=8)
        s.add(mesh, material=rz.Material(shader="color", color=rz.Texture(tex, filter="nearest")))
        s.camera = rz.Camera.orthographic(eye=(0, 0, 5), target=(0, 0, 0), up=(0, 1, 0),
                                          height=2, near=0.1, far=10)
        return rz.render(s).to_uint8()

    plain = render(rz.Mesh(v.astype(np.float32), f.astype(np.int32), uvs=uv.astype(np.float32)),
                   img)
    wide = np.zeros((4, 8, 3), np.uint8)
    wide[:, ::2] = img
    odd = render(rz.Mesh(_readonly(np.asfortranarray(v)), _readonly(f), uvs=_readonly(uv)),
                 _readonly(wide)[:, ::2])
    assert np.array_equal(plain, odd)
    assert (plain[0, 4] == (255, 0, 0)).all() and (plain[7, 4] == (0, 0, 255)).all()
    buf = np.frombuffer(img.tobytes(), np.uint8).reshape(4, 4, 3)     # read-only buffer
    assert not buf.flags.writeable
    assert np.array_equal(render(rz.Mesh(v, f, uvs=uv), buf), plain)


@pytest.mark.parametrize("mode", ["P", "PT", "L", "LA", "I;16", "RGBA", "RGB"])
def test_pil_image_modes(mode):
    """A PIL image of each mode as a texture: the texel is the colour the image shows (palette
    through its palette, grey broadcast, 16-bit scaled by 65535), decoded from sRGB."""
    rgb = (200, 40, 90)
    if mode in ("P", "PT"):
        im = Image.new("RGB", (4, 4), rgb).quantize(4)
        if mode == "PT":
            im.info["transparency"] = 3
        want = srgb_to_linear(np.array(rgb) / 255.0)
    elif mode in ("L", "LA"):
        im = Image.new(mode, (4, 4), 120 if mode == "L" else (120, 255))
        want = srgb_to_linear(np.full(3, 120 / 255.0))
    elif mode == "I;16":
        im = Image.fromarray(np.full((4, 4), 40000, np.uint16))
        assert im.mode == "I;16"
        want = srgb_to_linear(np.full(3, 40000 / 65535.0))
    else:
        im = Image.new(mode, (4, 4), rgb + ((255,) if mode == "RGBA" else ()))
        want = srgb_to_linear(np.array(rgb) / 255.0)
    tex = rz.Texture(im)
    assert tex.array.flags.writeable and tex.array.shape[2] in (1, 3, 4)
    got = tex.image()[1, 1, :3]
    if got.shape[0] == 1:
        got = np.repeat(got, 3)
    assert np.allclose(got, want, atol=1e-6)
    frame = rz.render(_quad_scene(tex))
    px = frame.to_uint8()[4, 4]
    want8 = np.round(np.array(rgb if mode not in ("L", "LA", "I;16") else
                              [120] * 3 if mode != "I;16" else [40000 / 257] * 3))
    assert np.abs(px.astype(int) - want8).max() <= 1


@pytest.mark.parametrize("name, make, want", [
    # CMYK (0, 0, 0, 0) is white paper: not RGBA (0, 0, 0, 0), which imageio gives
    ("cmyk.jpg", lambda: Image.new("CMYK", (4, 4), (0, 0, 0, 0)), (255, 255, 255, 255)),
    ("cmyk_red.jpg", lambda: Image.new("CMYK", (4, 4), (0, 255, 255, 0)), (255, 0, 0, 255)),
    ("palette.png", lambda: Image.new("RGB", (4, 4), (200, 40, 90)).quantize(4), (200, 40, 90, 255)),
    ("bilevel.png", lambda: Image.new("1", (4, 4), 1), (255, 255, 255, 255)),
    ("grey_alpha.png", lambda: Image.new("LA", (4, 4), (120, 60)), (120, 120, 120, 60)),
    ("frames.gif", None, (200, 40, 90, 255)),
])
def test_image_files_of_every_mode(tmp_path, name, make, want):
    """Texture files as a user's tools write them: the texel is the colour the file shows (JPEG
    within its compression error); an animated GIF gives its first frame."""
    path = tmp_path / name
    if make is None:
        first = Image.new("RGB", (4, 4), (200, 40, 90)).quantize(4)
        first.save(path, save_all=True, append_images=[Image.new("RGB", (4, 4), (0, 255, 0))])
        assert Image.open(path).n_frames == 2
    else:
        make().save(path)
    t = rz.Texture(str(path))
    got = t.image()[1, 1]
    got = np.concatenate([np.repeat(got, 3) if got.shape[0] == 1 else got[:3],
                          got[3:] if got.shape[0] == 4 else [1.0]])
    wantf = np.concatenate([srgb_to_linear(np.array(want[:3]) / 255.0), [want[3] / 255.0]])
    tol = 0.02 if name.endswith(".jpg") else 1e-6
    assert np.allclose(got, wantf, atol=tol), (got, wantf)


def test_grey_alpha_array_and_bad_arrays():
    """(H, W, 2) grey + alpha arrays become RGBA; a 32-bit image with values beyond 16 bits and
    object arrays are refused with one line naming the argument."""
    t = rz.Texture(np.full((2, 2, 2), (10, 200), np.uint8))
    assert t.array.shape == (2, 2, 4) and (t.array[0, 0] == (10, 10, 10, 200)).all()
    with pytest.raises(rz.SceneError, match=r"Texture\(image\).*0\.\.65535"):
        rz.Texture(Image.fromarray(np.full((2, 2), 70000, np.int32)))
    with pytest.raises(rz.SceneError, match=r"Texture\(image\): expected .* dtype object"):
        rz.Texture(np.array([[object()]]))


def test_trimesh_palette_texture_is_decoded(tmp_path):
    """Scene.add(trimesh) with a palette-mode texture (what CesiumMilkTruck.glb carries): the
    texture holds the palette colours, not the indices."""
    trimesh = pytest.importorskip("trimesh")
    im = Image.new("RGB", (4, 4), (30, 160, 220)).quantize(2)
    assert im.mode == "P"
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    tm = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False,
                         visual=trimesh.visual.TextureVisuals(uv=uv, image=im))
    s = rz.Scene(width=8, height=8)
    obj = s.add(tm)
    assert obj.material.texture is not None
    assert (obj.material.texture.array[0, 0] == (30, 160, 220)).all()


def test_obj_negative_indices(tmp_path):
    """Relative indices (-1 = the last vertex so far) load as the same mesh as the absolute
    ones; one reaching before the first vertex is an error naming the line."""
    head = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n"
    (tmp_path / "neg.obj").write_text(head + "f -4/-4/-1 -3/-3/-1 -2/-2/-1\n"
                                      "f -4/-4/-1 -2/-2/-1 -1/-1/-1 # comment\n")
    (tmp_path / "pos.obj").write_text(head + "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
    neg, pos = load_mesh(tmp_path / "neg.obj"), load_mesh(tmp_path / "pos.obj")
    assert neg.triangle_count == 2
    for a in ("positions", "faces", "normals", "uvs"):
        assert np.array_equal(getattr(neg, a), getattr(pos, a)), a
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf -1 -2 -4\n")
    with pytest.raises(rz.SceneError, match=r"bad\.obj.*line 4: relative index -4 reaches before "
                                            r"the first v \(3 defined so far\)"):
        load_mesh(tmp_path / "bad.obj")


def test_texture_files_over_the_size_limit_are_refused_from_the_header(tmp_path):
    """A texture file with a side over limits.MAX_SIZE (a few-KB PNG can declare 20000 x 20000
    pixels, 1.2 GB decoded) is refused before it is decoded, in a scene file and in Python;
    a side of exactly MAX_SIZE is accepted."""
    from rasterizer.core.limits import MAX_SIZE
    big, ok = tmp_path / "big.png", tmp_path / "ok.png"
    Image.new("L", (MAX_SIZE + 1, 1)).save(big)
    Image.new("L", (1, MAX_SIZE)).save(ok)
    with pytest.raises(rz.SceneError, match=rf'big\.png" is {MAX_SIZE + 1} x 1 pixels; a texture '
                                            rf'side may be at most {MAX_SIZE}'):
        rz.Texture(str(big))
    assert rz.Texture(str(ok)).image().shape[:2] == (MAX_SIZE, 1)
    scene = tmp_path / "s.yaml"
    scene.write_text("textures: {t: {file: big.png}}\nmaterials: {m: {color: t}}\n"
                     "objects: [{primitive: {type: plane}, material: m}]\n")
    with pytest.raises(rz.SceneError, match=r"s\.yaml:1: textures\.t\.file: texture .*big\.png\" "
                                            r"is 16385 x 1 pixels"):
        rz.load_scene(str(scene))
