"""Every shell command in the code blocks of README.md and docs/*.md runs as written (sizes made
small), so the examples cannot rot.

Commands are the lines of a document's indented code blocks (its shell style), of ```sh / ```bash /
```console blocks, and the `run:` steps of its ```yaml CI workflows. Each document's commands run in
order with bash in a temporary folder of their own holding a copy of scenes/ (and tests/golden/),
with `raster` on PATH (this checkout's CLI), RASTER_ASSETS set to the Spot assets; `raster
render`/`turntable` lines get small sizes, `--workers N` becomes `--workers 1` (in process: the
embedded cluster is tests/test_distributed.py's business) and `--width 400` of the gallery update
becomes 48. A ```yaml block whose first line is `# NAME.yaml: ...` is the file NAME.yaml a command
of the same document renders ("save this as NAME.yaml"). Each command must exit 0 and leave the
files it promises. What is not run is in SKIP, with the reason; every line of an indented block is
either a command, a listed non-command (OUTPUT) or skipped, so a new example has to be classified
here.
"""
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = [REPO / "README.md"] + sorted((REPO / "docs").glob("*.md"))
SCENE_FILE = re.compile(r"^```yaml\n(# ([\w.-]+\.yaml): .*?)^```", re.S | re.M)

SKIP = {
    "pip install": "installs the package: the suite runs this checkout (.ci/run tests installing)",
    "python -m pytest": "the test suite itself",
    "mkdir -p ~/raster-assets/spot": "copies the course's files from a placeholder path; the test "
                                      "sets RASTER_ASSETS to the assets instead",
    "export RASTER_ASSETS=~/raster-assets": "placeholder folder (see the line above)",
    "raster golden check": None,        # decided per command in _skip_reason
    "benchmarks.side_by_side": "needs pyrender in its own venv (/work/shared/peers/README.md) "
                               "and the Khronos sample models",
    "_RASTER_COMPLETE=zsh_source": "zsh completion script: needs zsh",
    "_RASTER_COMPLETE=fish_source": "fish completion script: needs fish",
    "dask scheduler": "the real-cluster example: run verbatim by "
                      "tests/test_distributed.py::test_readme_real_cluster_commands_run",
    "dask worker": "(same block)",
    "--scheduler-file sched.json": "(same block)",
    "kill $W $S": "(same block)",
}
OUTPUT = {                                    # lines of indented blocks that are not commands
    "scene.yaml:12: objects[0].material.shininess:": "an error message",
    "raster [--debug] COMMAND [ARGS]...": "the synopsis",
}
COMMAND_WORDS = {"raster", "python", "pip", "mkdir", "cp", "export", "eval", "dask", "kill", "cat",
                 "_RASTER_COMPLETE=fish_source"}


def _skip_reason(cmd: str):
    if cmd.startswith("raster golden check") and "--scenes" not in cmd:
        return ("renders every shipped scene against tests/golden: that is "
                "tests/test_golden.py::test_shipped_scenes_match_goldens")
    for key, why in SKIP.items():
        if key in cmd and why is not None:
            return why
    return None


def _name(doc: Path) -> str:
    return doc.relative_to(REPO).as_posix()


def scene_files(doc: Path) -> dict:
    """{NAME.yaml: text} of the document's ```yaml blocks that open with `# NAME.yaml: ...`."""
    return {m.group(2): m.group(1) for m in SCENE_FILE.finditer(doc.read_text())}


def readme_commands(doc: Path = DOCS[0]):
    """[(line, command)] of one document (README.md by default), in document order."""
    lines = doc.read_text().split("\n")
    out, fence, run_block = [], None, None
    for i, line in enumerate(lines, 1):
        if line.startswith("```"):
            fence = line[3:].strip() if fence is None else None
            run_block = None
            continue
        if fence in ("sh", "bash", "console"):
            cmd = line[2:] if line.startswith("$ ") else line
            if cmd.strip() and not cmd.startswith("#"):
                out.append((i, cmd.strip()))
        elif fence == "yaml":
            m = re.match(r"^(\s*)(?:- )?run: (.*)$", line)
            if m and m.group(2).strip() == "|":
                run_block = len(m.group(1))
            elif m:
                out.append((i, re.sub(r"\s+#.*$", "", m.group(2)).strip()))
            elif run_block is not None:
                if line.strip() and len(line) - len(line.lstrip()) > run_block:
                    out.append((i, line.strip()))
                else:
                    run_block = None
        elif fence is None and line.startswith("    ") and not line.lstrip().startswith(("*", "|")) \
                and (lines[i - 2].strip() == "" or lines[i - 2].startswith("    ")):
            cmd = line.strip()
            if any(cmd.startswith(k) for k in OUTPUT):
                continue
            first = cmd.split("=")[0] if re.match(r"^[A-Z_]+=\S+ ", cmd) else None
            word = cmd.split()[0] if first is None else cmd.split()[1]
            assert word in COMMAND_WORDS, f"{_name(doc)}:{i}: classify this code line: {cmd!r}"
            out.append((i, re.sub(r"\s+# .*$", "", cmd)))
    split = []                      # "pip install ... && raster render": the install is skipped
    for i, cmd in out:
        if cmd.startswith("pip install") and " && " in cmd:
            head, tail = cmd.split(" && ", 1)
            split += [(i, head), (i, tail)]
        else:
            split.append((i, cmd))
    return split


def _rewrite(cmd: str, assets: str) -> str:
    cmd = re.sub(r"RASTER_ASSETS=\S+", f"RASTER_ASSETS={shlex.quote(assets)}", cmd)
    cmd = re.sub(r"--workers \d+", "--workers 1", cmd)
    cmd = cmd.replace("--width 400", "--width 48")
    parts = []
    for part in cmd.split(" && "):
        if re.match(r"^raster (render|turntable)( |$)", part) and "--width" not in part:
            part += " --width 48 --height 36"
        parts.append(part)
    return " && ".join(parts)


def _promised(cmd: str, cwd: Path) -> list:
    """Files (or folders with PNGs) the command says it writes."""
    out = []
    words = shlex.split(cmd.replace("$(", "").replace(")\"", "\""))
    for flag in ("-o", "--diff"):
        if flag in words:
            out.append(cwd / words[words.index(flag) + 1])
    if re.match(r"^raster render( |$)", cmd) and "-o" not in words:
        out.append(cwd / "render.png")
    for flag in ("--out-dir", "--golden-dir"):
        if flag in words and ("golden update" in cmd or flag == "--out-dir"):
            out.append(cwd / words[words.index(flag) + 1] / "*.png")
    return out


def _setup(cmd: str, cwd: Path, files: dict):
    """What a command presupposes and the document says in prose."""
    for name, text in files.items():                    # "save this as NAME.yaml"
        if re.search(rf"(^| ){re.escape(name)}( |$)", cmd) and not (cwd / name).exists():
            (cwd / name).write_text(text)
    if cmd.startswith("raster compare lights.png reference/lights.png"):
        (cwd / "reference").mkdir(exist_ok=True)       # "an image you keep yourself"
        shutil.copy(cwd / "lights.png", cwd / "reference" / "lights.png")
    for folder in ("my_scenes", "render-scenes"):       # "scenes in your own project"
        if folder in cmd and not (cwd / folder).exists():
            (cwd / folder).mkdir()
            shutil.copy(REPO / "scenes" / "normals.yaml", cwd / folder / "normals.yaml")
    if "--golden-dir render-goldens" in cmd and not (cwd / "render-goldens").exists():
        _run("raster golden update --scenes render-scenes --golden-dir render-goldens --no-builtin",
             cwd)


def _env(bindir: Path) -> dict:
    e = dict(os.environ)
    e["PATH"] = f"{bindir}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}{e['PATH']}"
    e["PYTHONPATH"] = str(REPO) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    e.pop("NO_COLOR", None)
    return e


def _run(cmd, cwd):
    p = subprocess.run(["bash", "-c", cmd], cwd=cwd, env=_env(cwd / ".bin"), capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, f"{cmd}\nexit {p.returncode}\n{p.stdout}\n{p.stderr}"
    return p


def test_readme_commands_are_classified():
    per_doc = {_name(d): readme_commands(d) for d in DOCS}
    assert per_doc["README.md"] and per_doc["docs/cli.md"] and per_doc["docs/ci.md"]
    cmds = [c for doc in per_doc.values() for c in doc]
    assert len(cmds) >= 15
    texts = [c for _, c in cmds]
    assert any(c.startswith("raster render-batch") for c in texts)
    assert any("golden check --scenes" in c for c in texts)
    assert sum(_skip_reason(c) is None for c in texts) >= 10


@pytest.mark.parametrize("doc", [d for d in DOCS if any(not _skip_reason(c)
                                                         for _, c in readme_commands(d))], ids=_name)
def test_readme_commands_run(doc, tmp_path, assets_dir):
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    shutil.copytree(REPO / "tests" / "golden", tmp_path / "tests" / "golden")
    bindir = tmp_path / ".bin"
    bindir.mkdir()
    (bindir / "raster").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m cli.main "$@"\n')
    (bindir / "raster").chmod(0o755)
    ran, files = [], scene_files(doc)
    for line, cmd in readme_commands(doc):
        if _skip_reason(cmd):
            continue
        cmd = _rewrite(cmd, str(assets_dir))
        if not cmd:
            continue
        _setup(cmd, tmp_path, files)
        env_cmd = f"export RASTER_ASSETS={shlex.quote(str(assets_dir))}; {cmd}"
        try:
            _run(env_cmd, tmp_path)
        except AssertionError as e:
            raise AssertionError(f"{_name(doc)}:{line}: {e}") from None
        for f in _promised(cmd, tmp_path):
            found = list(f.parent.glob(f.name)) if "*" in f.name else [f] if f.exists() else []
            assert found, f"{_name(doc)}:{line}: {cmd}: {f} was not written"
        ran.append(cmd)
    assert ran


def _anchor(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_doc_links_resolve():
    """Every relative link and image of README.md and docs/*.md names a file that exists, and a
    #fragment names a heading of that file, so splitting or renaming a document cannot leave
    dangling links."""
    anchors = {}
    for doc in DOCS:
        text = re.sub(r"(?ms)^```.*?^```", "", doc.read_text())
        anchors[doc] = {_anchor(h) for h in re.findall(r"(?m)^#+ (.*)$", text)}
    bad = []
    for doc in DOCS:
        text = re.sub(r"(?ms)^```.*?^```", "", doc.read_text())
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"^[a-z]+:", target):
                continue                                    # https:, mailto:
            path, _, frag = target.partition("#")
            f = (doc.parent / path).resolve() if path else doc
            if not f.exists():
                bad.append(f"{_name(doc)}: {target}: no such file")
            elif frag and frag not in anchors.get(f, set()):
                bad.append(f"{_name(doc)}: {target}: no such heading")
    assert not bad, "\n".join(bad)
