"""Every shell command in README.md's code blocks runs as written (sizes made small), so the
examples cannot rot.

Commands are the lines of the README's indented code blocks (its shell style), of ```sh / ```bash /
```console blocks, and the `run:` steps of its ```yaml CI workflows. Each runs with bash in a
temporary folder holding a copy of scenes/ (and tests/golden/), with `raster` on PATH (this
checkout's CLI), RASTER_ASSETS set to the Spot assets; `raster render`/`turntable` lines get small
sizes, `--workers N` becomes `--workers 1` (in process: the embedded cluster is
tests/test_distributed.py's business) and `--width 400` of the gallery update becomes 48. Each must
exit 0 and leave the files it promises. What is not run is in SKIP, with the reason; every line of
an indented block is either a command, a listed non-command (OUTPUT) or skipped, so a new example
has to be classified here.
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
COMMAND_WORDS = {"raster", "python", "pip", "mkdir", "cp", "export", "eval", "dask", "kill",
                 "_RASTER_COMPLETE=fish_source"}


def _skip_reason(cmd: str):
    if cmd.startswith("raster golden check") and "--scenes" not in cmd:
        return ("renders every shipped scene against tests/golden: that is "
                "tests/test_golden.py::test_shipped_scenes_match_goldens")
    for key, why in SKIP.items():
        if key in cmd and why is not None:
            return why
    return None


def readme_commands():
    """[(README line, command)] in document order."""
    lines = (REPO / "README.md").read_text().split("\n")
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
            assert word in COMMAND_WORDS, f"README.md:{i}: classify this code line: {cmd!r}"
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


def _setup(cmd: str, cwd: Path):
    """What a command presupposes and the README says in prose."""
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
    cmds = readme_commands()
    assert len(cmds) >= 15
    texts = [c for _, c in cmds]
    assert any(c.startswith("raster render-batch") for c in texts)
    assert any("golden check --scenes" in c for c in texts)
    assert sum(_skip_reason(c) is None for c in texts) >= 10


def test_readme_commands_run(tmp_path, assets_dir):
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    shutil.copytree(REPO / "tests" / "golden", tmp_path / "tests" / "golden")
    bindir = tmp_path / ".bin"
    bindir.mkdir()
    (bindir / "raster").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m cli.main "$@"\n')
    (bindir / "raster").chmod(0o755)
    ran = []
    for line, cmd in readme_commands():
        if _skip_reason(cmd):
            continue
        cmd = _rewrite(cmd, str(assets_dir))
        if not cmd:
            continue
        _setup(cmd, tmp_path)
        env_cmd = f"export RASTER_ASSETS={shlex.quote(str(assets_dir))}; {cmd}"
        try:
            _run(env_cmd, tmp_path)
        except AssertionError as e:
            raise AssertionError(f"README.md:{line}: {e}") from None
        for f in _promised(cmd, tmp_path):
            found = list(f.parent.glob(f.name)) if "*" in f.name else [f] if f.exists() else []
            assert found, f"README.md:{line}: {cmd}: {f} was not written"
        ran.append(cmd)
    assert len(ran) >= 10
