"""Every ```python block of README.md and docs/*.md runs: each document's blocks in document
order and one namespace (like a notebook: later blocks use what earlier ones made), in a
temporary folder of their own: the Python API docs cannot rot. Blocks use the Spot assets through
the renderer's own asset search."""
import os
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md"] + sorted((REPO / "docs").glob("*.md"))
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)
# what a document's examples say they write: (file, smallest size in bytes)
WRITES = {"README.md": [("ball.png", 1000)],
          "docs/python.md": [("triangles.yaml", 100), ("spot-orbit.gif", 1000)]}


def _name(doc: Path) -> str:
    return doc.relative_to(REPO).as_posix()


def python_blocks(doc: Path = DOCS[0]):
    """[(line, code)] of one document's ```python blocks (README.md by default)."""
    text = doc.read_text()
    return [(text[:m.start()].count("\n") + 2, m.group(1)) for m in BLOCK.finditer(text)]


def test_readme_has_python_blocks():
    counts = {_name(d): len(python_blocks(d)) for d in DOCS}
    assert counts["README.md"] >= 1 and counts["docs/python.md"] >= 4
    assert all(counts[name] for name in WRITES)


@pytest.mark.parametrize("doc", [d for d in DOCS if python_blocks(d)], ids=_name)
def test_readme_python_blocks_run(doc, tmp_path, monkeypatch, assets_dir):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("RASTER_ASSETS", str(assets_dir))
    ns: dict = {"__name__": "readme"}
    for line, code in python_blocks(doc):
        # line numbers in tracebacks are the document's own
        exec(compile("\n" * (line - 1) + code, str(doc), "exec"), ns)
    for name, size in WRITES.get(_name(doc), []):
        assert (tmp_path / name).is_file(), f"{_name(doc)}: {name} was not written"
        assert os.path.getsize(tmp_path / name) > size


YAML_BLOCK = re.compile(r"^```yaml\n(.*?)^```", re.S | re.M)


def test_readme_yaml_scenes_render():
    """Every ```yaml block of README.md and docs/*.md that is a scene (has `objects`) loads and
    renders (small); a block whose lights cast shadows shows them: shadowed samples are darker
    than without."""
    import copy

    import numpy as np
    import yaml

    import rasterizer as rz
    scenes = {}
    for doc in DOCS:
        for m in YAML_BLOCK.finditer(doc.read_text()):
            d = yaml.safe_load(m.group(1))
            if isinstance(d, dict) and "objects" in d:
                scenes[f"{_name(doc)}:{doc.read_text()[:m.start()].count(chr(10)) + 2}"] = d
    assert any(k.startswith("README.md:") for k in scenes), "no scene example in README.md"
    for where, d in scenes.items():
        sc = rz.load_scene(d, overrides=["render.width=96", "render.height=54"])
        lit = rz.render(sc).color
        assert np.isfinite(lit).all() and lit.max() > 0, where
        if sc.lights.shadowed():
            plain = copy.deepcopy(sc)
            for light in plain.lights.all():
                light.shadow = None
            flat = rz.render(plain).color
            darker = (lit.sum(axis=2) < flat.sum(axis=2) - 1e-3).mean()
            assert darker > 0.02, f"{where}: shadows cover only {darker:.1%} of the image"
            assert (lit <= flat + 1e-6).all(), where
