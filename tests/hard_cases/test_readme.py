"""README.md in this folder lists every named case (and nothing that no longer exists)."""
import re
from pathlib import Path

from . import (test_attributes, test_camera, test_clipping, test_degenerate, test_depth,
               test_images, test_lighting)

MODULES = [test_degenerate, test_clipping, test_depth, test_attributes, test_lighting, test_camera,
           test_images]
README = Path(__file__).with_name("README.md")


def test_readme_lists_every_case():
    text = README.read_text(encoding="utf-8")
    text = text.split("<!-- cases -->", 1)[1].split("<!-- /cases -->", 1)[0]
    listed = set(re.findall(r"^\| `([^`]+)` \|", text, flags=re.M))
    names = [c.name for m in MODULES for c in m.CASES]
    assert len(names) == len(set(names)), "case names must be unique"
    assert len(names) >= 40
    missing = sorted(set(names) - listed)
    stale = sorted(listed - set(names))
    assert not missing, f"cases missing from README.md: {missing}"
    assert not stale, f"README.md lists cases that do not exist: {stale}"
