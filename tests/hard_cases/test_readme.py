"""README.md in this folder lists every named case (and nothing that no longer exists).

Regenerate the case tables after adding cases (from the tests/ folder, with the repo importable):
    cd tests && PYTHONPATH=.. python -m hard_cases.test_readme
"""
import re
from pathlib import Path

from . import (test_attributes, test_camera, test_clipping, test_degenerate, test_depth,
               test_images, test_lighting, test_precision, test_shadows, test_threads)

MODULES = [test_degenerate, test_clipping, test_precision, test_depth, test_attributes,
           test_lighting, test_camera, test_images, test_threads, test_shadows]
README = Path(__file__).with_name("README.md")
BEGIN, END = "<!-- cases -->", "<!-- /cases -->"


def case_tables() -> str:
    out = []
    for m in MODULES:
        doc = " ".join(m.__doc__.strip().split("\n\n")[0].split())
        out += [f"### `{m.__name__.rsplit('.', 1)[-1]}.py` ({len(m.CASES)} cases)", "", doc, "",
                "| case | asserts |", "|---|---|"]
        for c in m.CASES:
            xf = f" **(xfail: {c.xfail})**" if c.xfail else ""
            out.append(f"| `{c.name}` | {c.asserts}{xf} |")
        out.append("")
    return "\n".join(out)


def test_readme_lists_every_case():
    text = README.read_text(encoding="utf-8")
    text = text.split(BEGIN, 1)[1].split(END, 1)[0]
    listed = set(re.findall(r"^\| `([^`]+)` \|", text, flags=re.M))
    names = [c.name for m in MODULES for c in m.CASES]
    assert len(names) == len(set(names)), "case names must be unique"
    assert len(names) >= 40
    missing = sorted(set(names) - listed)
    stale = sorted(listed - set(names))
    assert not missing, f"cases missing from README.md (regenerate, see this module): {missing}"
    assert not stale, f"README.md lists cases that do not exist: {stale}"


if __name__ == "__main__":
    s = README.read_text(encoding="utf-8")
    head, rest = s.split(BEGIN + "\n", 1)
    tail = rest.split(END, 1)[1]
    README.write_text(head + BEGIN + "\n" + case_tables() + "\n" + END + tail, encoding="utf-8")
    print(f"wrote {README}")
