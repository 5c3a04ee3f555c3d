"""Every ```python block of README.md runs, in document order and one namespace (like a
notebook: later blocks use what earlier ones made), in a temporary folder: the Python API docs
cannot rot. Blocks use the Spot assets through the renderer's own asset search."""
import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def python_blocks():
    text = (REPO / "README.md").read_text()
    return [(text[:m.start()].count("\n") + 2, m.group(1)) for m in BLOCK.finditer(text)]


def test_readme_has_python_blocks():
    assert len(python_blocks()) >= 4


def test_readme_python_blocks_run(tmp_path, monkeypatch, assets_dir):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("RASTER_ASSETS", str(assets_dir))
    ns: dict = {"__name__": "readme"}
    for line, code in python_blocks():
        # line numbers in tracebacks are README's own
        exec(compile("\n" * (line - 1) + code, str(REPO / "README.md"), "exec"), ns)
    assert (tmp_path / "triangles.yaml").is_file() and (tmp_path / "spot-orbit.gif").is_file()
    assert os.path.getsize(tmp_path / "spot-orbit.gif") > 1000


YAML_BLOCK = re.compile(r"^```yaml\n(.*?)^```", re.S | re.M)


def test_readme_yaml_scenes_render():
    """Every ```yaml block of README.md that is a scene (has `objects`) loads and renders (small);
    a block whose lights cast shadows shows them: shadowed samples are darker than without."""
    import copy

    import numpy as np
    import yaml

    import rasterizer as rz
    text = (REPO / "README.md").read_text()
    scenes = [d for d in (yaml.safe_load(m.group(1)) for m in YAML_BLOCK.finditer(text))
              if isinstance(d, dict) and "objects" in d]
    assert scenes, "no scene example in README.md"
    for d in scenes:
        sc = rz.load_scene(d, overrides=["render.width=96", "render.height=54"])
        lit = rz.render(sc).color
        assert np.isfinite(lit).all() and lit.max() > 0
        if sc.lights.shadowed():
            plain = copy.deepcopy(sc)
            for light in plain.lights.all():
                light.shadow = None
            flat = rz.render(plain).color
            darker = (lit.sum(axis=2) < flat.sum(axis=2) - 1e-3).mean()
            assert darker > 0.02, f"shadows cover only {darker:.1%} of the image"
            assert (lit <= flat + 1e-6).all()
