"""`raster info` says what a render will really do (#18): height and normal maps count as
textures, materials list their surface detail, and the stages come in the order they run."""
import json

from click.testing import CliRunner

from cli.main import cli

BUMP = """
textures:
  h: {type: waves, size: 64, scale: 4}
materials:
  m: {shader: blinn_phong, bump: {texture: h, kn: 2}}
lights: {points: [{position: [2, 2, 4], intensity: 20}]}
objects:
  - primitive: {type: uv_sphere}
    material: m
"""


def _info(tmp_path, text, *extra):
    (tmp_path / "s.yaml").write_text(text)
    res = CliRunner().invoke(cli, ["info", str(tmp_path / "s.yaml"), *extra])
    assert res.exit_code == 0, res.output
    return res.stdout


def test_bump_scene_reports_its_height_map(tmp_path):
    out = _info(tmp_path, BUMP)
    assert "textures height (bilinear)" in out and "textures none" not in out
    assert "bump h (kh 0.2, kn 2)" in out
    d = json.loads(_info(tmp_path, BUMP, "--json"))
    assert d["effects"]["textures"] is True and d["effects"]["texture_uses"] == {"height": ["bilinear"]}


def test_stages_in_running_order(tmp_path):
    stages = json.loads(CliRunner().invoke(cli, ["info", "--json"]).stdout)["effects"]["stages"]
    names = [s.split("[")[0].split(" ")[0] for s in stages]
    # the built-in scene's key light casts shadows: its maps are rendered before the frame
    assert names == ["shadow_map", "vertex", "clip+setup", "bin", "raster", "compact",
                     "interpolate", "uv_derivatives", "texture", "shadow_lookup", "shade",
                     "resolve"]
    bump = json.loads(_info(tmp_path, BUMP, "--json"))["effects"]["stages"]
    order = [s.split("[")[0] for s in bump]
    assert order.index("bump") < order.index("shade") and "texture" not in order
