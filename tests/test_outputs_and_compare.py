"""`raster compare` never passes a broken image and compares 8-bit images in integer levels; every
command's output files appear together or not at all (rasterizer.core.atomic)."""
import json
import os

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from rasterizer.core import metrics
from rasterizer.core.atomic import OutputSet
from rasterizer.core.errors import RenderError

SCENE = """
render: {width: 24, height: 16}
objects:
  - primitive: {type: cube}
"""


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def one_line(res, code, *needles):
    assert res.exit_code == code, (res.exit_code, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("raster: error: "), res.stderr
    assert "Traceback" not in res.stderr + res.stdout
    for n in needles:
        assert n in lines[0], (n, lines[0])


# ----------------------------------------------------------------------------- compare

def test_every_adjacent_8bit_pair_is_one_level_apart():
    """32 vs 33 used to fail (33/255 - 32/255 > 1/255 in floats) while 100 vs 101 passed."""
    a = np.arange(255, dtype=np.uint8).reshape(15, 17, 1).repeat(3, axis=2)
    m = metrics.compare(a, a + 1)
    assert m["pixels_over"] == 0 and m["levels"] == 1.0
    assert m["max_abs"] == pytest.approx(1 / 255)
    assert metrics.compare(a, a + 2)["pixels_over"] == a.shape[0] * a.shape[1]
    a16 = (np.arange(255, dtype=np.uint16) * 257).reshape(15, 17, 1)
    assert metrics.compare(a16, a16 + 1, threshold=1 / 65535)["pixels_over"] == 0
    assert metrics.compare(a16, a16 + 2, threshold=1 / 65535)["pixels_over"] == 255


def test_compare_cli_8bit_boundary(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    a = np.full((8, 8, 3), 32, np.uint8)
    iio.imwrite("a.png", a)
    iio.imwrite("b.png", a + 1)
    iio.imwrite("c.png", a + 2)
    ok = run("compare", "a.png", "b.png")
    assert ok.exit_code == 0 and "(1 level)" in ok.stdout and " ok" in ok.stdout
    bad = run("compare", "a.png", "c.png")
    assert bad.exit_code == 1 and "64 pixel(s) over the threshold" in bad.stdout
    assert "8-bit" in run("compare", "--help").stdout       # the threshold's meaning is documented


def test_nan_and_inf_pixels_fail(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    np.save("z.npy", np.zeros((4, 5, 3)))
    np.save("n.npy", np.full((4, 5, 3), np.nan))
    one = np.zeros((4, 5, 3))
    one[1, 2, 0] = np.inf
    np.save("i.npy", one)
    res = run("compare", "n.npy", "z.npy", "--max-rmse", 1)
    assert res.exit_code == 1 and "20 pixel(s) NaN or infinite" in res.stdout
    res = run("compare", "i.npy", "z.npy", "--json", "--diff", "d.png")
    d = json.loads(res.stdout)
    assert res.exit_code == 1 and d["nonfinite"] == 1 and d["ok"] is False and not d["identical"]
    heat = iio.imread("d.png")
    assert tuple(heat[1, 2]) == (255, 0, 0)                 # marked, not hidden
    assert run("compare", "z.npy", "z.npy").exit_code == 0


@pytest.mark.parametrize("option", ["--max-rmse", "--min-psnr", "--threshold"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_limits_are_usage_errors(tmp_path, monkeypatch, option, value):
    monkeypatch.chdir(tmp_path)
    np.save("z.npy", np.zeros((2, 2, 3)))
    one_line(run("compare", "z.npy", "z.npy", option, value), 2, option, "finite")


@pytest.mark.parametrize("array, needle", [
    (np.zeros((0, 0, 3)), "empty image"),
    (np.zeros((3, 3, 3), complex), "complex"),
    (np.zeros((2, 2, 2, 2)), "expected a single (H, W) or (H, W, C) image"),
])
def test_uncomparable_arrays(tmp_path, monkeypatch, array, needle):
    monkeypatch.chdir(tmp_path)
    np.save("x.npy", array)
    np.save("z.npy", np.zeros((3, 3, 3)))
    one_line(run("compare", "x.npy", "z.npy", "--diff", "d.png"), 2, "x.npy", needle)
    assert not os.path.exists("d.png")


def test_heat_map_has_a_labelled_colour_scale():
    a = np.zeros((10, 12, 3), np.uint8)
    b = a.copy()
    b[3, 4] = 51                                   # 0.2 of full scale
    pic = metrics.heat_map(metrics.as_pixels(a), metrics.as_pixels(b))
    assert pic.shape[1] >= 300 and pic.shape[0] > 10 + 20      # bar + two text lines
    assert np.array_equal(pic[3, 4], np.uint8(metrics.error_colors(1.0) * 255 + 0.5))
    text = pic[10 + 18:, :]                        # the label lines are drawn (non-background)
    assert (text.max(axis=2) > 150).sum() > 100


# ----------------------------------------------------------------------------- all or nothing

def _listing(d):
    return sorted(os.listdir(d))


def test_aov_target_is_a_directory_nothing_is_replaced(tmp_path, monkeypatch):
    """#17: out.depth.png is a folder -> exit 1 naming it, out.png untouched, no temporaries."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.yaml").write_text(SCENE)
    (tmp_path / "out.png").write_bytes(b"old image")
    (tmp_path / "out.depth.png").mkdir()
    before = _listing(tmp_path)
    res = run("render", "s.yaml", "-o", "out.png", "--aov", "depth")
    one_line(res, 1, "out.depth.png")
    assert ".out" not in res.stderr                 # the real output, not a temporary file
    assert (tmp_path / "out.png").read_bytes() == b"old image"
    assert _listing(tmp_path) == before


def test_failed_rename_midway_restores_the_old_files(tmp_path, monkeypatch):
    """A rename that fails after others succeeded puts every old file back."""
    a, b, c = tmp_path / "a.txt", tmp_path / "b.txt", tmp_path / "c.txt"
    a.write_text("old a")
    c.write_text("old c")
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst) == str(c) and str(src).endswith(".txt") and ".old." not in str(src):
            raise OSError(28, "No space left on device")
        return real(src, dst)
    before = _listing(tmp_path)
    out = OutputSet()
    for p, text in ((a, "new a"), (b, "new b"), (c, "new c")):
        out.write(p, lambda t, text=text: open(t, "w").write(text))
    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(RenderError, match="c.txt: cannot write: No space left"):
        out.commit()
    monkeypatch.setattr(os, "replace", real)
    assert a.read_text() == "old a" and c.read_text() == "old c" and not b.exists()
    assert _listing(tmp_path) == before


def test_interrupt_while_writing_removes_temporaries(tmp_path):
    before = _listing(tmp_path)
    with pytest.raises(KeyboardInterrupt):
        with OutputSet() as out:
            out.write(tmp_path / "x.png", lambda t: open(t, "wb").write(b"partial"))
            raise KeyboardInterrupt
    assert _listing(tmp_path) == before


def test_committed_files_get_the_usual_mode(tmp_path):
    old = tmp_path / "keep.txt"
    old.write_text("x")
    os.chmod(old, 0o640)
    with OutputSet() as out:
        out.write(old, lambda t: open(t, "w").write("y"))
        out.write(tmp_path / "new.txt", lambda t: open(t, "w").write("z"))
    assert old.read_text() == "y" and (old.stat().st_mode & 0o777) == 0o640
    mask = os.umask(0)
    os.umask(mask)
    assert ((tmp_path / "new.txt").stat().st_mode & 0o777) == 0o666 & ~mask
