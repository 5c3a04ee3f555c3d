"""One declaration per scene key: the scene reference (docs/scenes.md), validation, --set, the
summary and save_scene all come from the declarations, so they cannot disagree."""
import re
import shutil
from pathlib import Path

import pytest

from rasterizer.core.errors import SceneError
from rasterizer.core.keys import keys_of
from rasterizer.scene import Camera, Material, RenderSettings, load_scene, scene_summary
from rasterizer.scene import docs
from rasterizer.scene.save import scene_data

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenes.md"


def _block(text):
    return text[text.index(docs.BEGIN) + len(docs.BEGIN):text.index(docs.END)]


def test_doc_reference_is_generated_from_the_model():
    assert docs.DOC == DOC
    assert _block(DOC.read_text(encoding="utf-8")) == "\n" + docs.markdown(), \
        "docs/scenes.md scene reference is out of date: run python -m rasterizer.scene.docs"


def test_reference_command_checks_and_rewrites(tmp_path):
    copy = tmp_path / "scenes.md"
    shutil.copy(DOC, copy)
    assert docs.main([str(copy), "--check"]) == 0
    text = copy.read_text(encoding="utf-8")
    copy.write_text(text.replace("| `width` | an integer 1..16384 |", "| `width` | an integer 1..99 |"),
                    encoding="utf-8")
    assert docs.main([str(copy), "--check"]) == 1
    assert docs.main([str(copy)]) == 0
    assert copy.read_text(encoding="utf-8") == text


@pytest.mark.parametrize("cls, section", [(RenderSettings, "render"), (Camera, "camera")])
def test_every_declared_key_reaches_every_consumer(cls, section):
    """Each key of the section is documented, accepted by the loader and --set, reported by the
    summary, written by save_scene, and listed when an unknown key is refused."""
    keys = keys_of(cls)
    block = _block(DOC.read_text(encoding="utf-8"))
    table = block.split(f"### {section}\n", 1)[1].split("###", 1)[0]
    assert re.findall(r"^\| `(\w+)` \|", table, re.M) == list(keys)
    s = load_scene({"objects": []})
    assert list(scene_summary(s)[section]) == list(keys)
    assert list(scene_data(s, ".")[0][section]) == list(keys)
    with pytest.raises(SceneError) as info:
        load_scene({section: {"nosuchkey": 1}, "objects": []})
    assert info.value.message.endswith("allowed: " + ", ".join(keys))
    for k, key in keys.items():                        # the declared default loads via --set too
        value = key.kind.plain(getattr(cls(), k))
        text = "null" if value is None else str(value).replace("'", "")
        s = load_scene({"objects": []}, overrides=[f"{section}.{k}={text}"])
        assert key.kind.plain(getattr(getattr(s, section), k)) == value


def test_material_keys_and_the_unassigned_material():
    assert list(keys_of(Material)) == ["shader", "color", "ka", "ks", "shininess", "normal_map",
                                       "bump", "displacement", "tangent_frame", "alpha_mode",
                                       "opacity", "alpha_cutoff", "cast_shadows", "double_sided",
                                       "metallic",
                                       "roughness", "emissive"]
    s = load_scene({"materials": {"m": {}}, "objects": [{"primitive": {"type": "cube"}},
                                                        {"primitive": {"type": "cube"}, "material": "m"}]})
    assert s.objects[0].material.shader == "normal" and s.objects[1].material.shader == "blinn_phong"
    assert keys_of(Material)["shader"].default == "blinn_phong"
