"""The package's shape: stages import one way (scene model -> prepare -> clip + setup -> binning ->
per-tile work -> frame), no import cycles, the oracles never import production stages, the core
never imports the tools built on it (cli, benchmarks, accuracy), and every module says in its
opening docstring what it does. Read from the source (ast), nothing is imported."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "rasterizer"

# rank of each module of rasterizer/: a module may import modules of its own rank or lower
STAGES = {
    0: ("limits", "errors", "_env", "atomic", "metrics", "buffers", "jit", "samples",  # foundation
        "keys", "files", "memo", "sched", "stages"),
    1: ("scene", "meshes", "mesh_files", "meshcache", "textures", "procedural", "sampler",  # scene
        "geometry", "tessellate", "tangents", "bundle", "gltf"),
    2: ("effects", "prepare", "pack"),                                                 # prepare
    3: ("setup",),                                                                     # clip + setup
    4: ("binning",),                                                                   # binning
    5: ("raster", "interpolate", "shade", "lighting", "pbr", "resolve", "tile_shade", "tiles"),             # per-tile work
    6: ("pipeline", "shadows", "framebuffers", "output", "frame", "renderer", "precompile",
        "__init__"),                                                                  # the frame
}
ORACLES = ("reference", "reference_shade")      # may import the foundation and the scene model only
ORACLE_MAX_RANK = 1
TOOLS = ("cli", "benchmarks", "accuracy", "raster_dask")  # built on the core; never imported by it


def _rank_of(mod: str):
    top = mod.split(".")[0]
    for rank, names in STAGES.items():
        if top in names:
            return rank
    return None


def _modules():
    out = {}
    for f in sorted(PKG.rglob("*.py")):
        rel = f.relative_to(PKG).with_suffix("").parts
        name = ".".join(rel)
        out[name] = f
    return out


def _imports(name: str, path: Path) -> set:
    """rasterizer-relative module names imported by the module `name` (e.g. 'scene.model')."""
    parts = name.split(".")
    is_pkg = path.name == "__init__.py"
    here = parts[:-1] if is_pkg else parts[:-1]
    if is_pkg:
        here = parts[:-1] if parts[-1] == "__init__" else parts
    deps = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)] if node.level > 1 else here
                base = [p for p in base if p != "__init__"]
                if node.module:
                    deps.add(".".join(base + node.module.split(".")))
                else:
                    deps.update(".".join(base + [a.name]) for a in node.names)
            elif node.module and (node.module == "rasterizer" or node.module.startswith("rasterizer.")):
                sub = node.module.split(".")[1:]
                deps.update(".".join(sub + [a.name]) if not sub else ".".join(sub) for a in node.names)
            elif node.module and node.module.split(".")[0] in TOOLS:
                deps.add("TOOL:" + node.module)
        elif isinstance(node, ast.Import):
            for a in node.names:
                top = a.name.split(".")[0]
                if top == "rasterizer" and "." in a.name:
                    deps.add(a.name.split(".", 1)[1])
                elif top in TOOLS:
                    deps.add("TOOL:" + a.name)
    mods = _modules()
    resolved = set()
    for d in deps:
        if d.startswith("TOOL:"):
            resolved.add(d)
            continue
        # 'from . import x' may name a module or a package attribute (e.g. load_scene)
        while d and d not in mods and d + ".__init__" not in mods:
            d = d.rsplit(".", 1)[0] if "." in d else ""
        if d and d != name and d != name.replace(".__init__", ""):
            resolved.add(d)
    return resolved


GRAPH = {name: _imports(name, path) for name, path in _modules().items()}


def test_every_module_has_a_stage():
    unplaced = [m for m in GRAPH if _rank_of(m) is None and m.split(".")[0] not in ORACLES]
    assert not unplaced, f"place these modules in STAGES (tests/test_architecture.py): {unplaced}"


@pytest.mark.parametrize("mod", sorted(GRAPH))
def test_imports_flow_one_way(mod):
    r = _rank_of(mod)
    for dep in GRAPH[mod]:
        assert not dep.startswith("TOOL:"), f"{mod} imports the tool {dep[5:]}"
        top = mod.split(".")[0]
        if top in ORACLES:
            if dep.split(".")[0] in ORACLES:
                continue
            assert _rank_of(dep) is not None and _rank_of(dep) <= ORACLE_MAX_RANK, \
                f"oracle {mod} imports the production stage {dep}"
            continue
        dr = _rank_of(dep)
        if dep.split(".")[0] in ORACLES:
            assert r is not None and r >= STAGES_RANK_ORACLE_USERS, f"{mod} imports the oracle {dep}"
            continue
        assert dr is not None and dr <= r, f"{mod} (stage {r}) imports {dep} (stage {dr})"


STAGES_RANK_ORACLE_USERS = 6      # only the frame (render.precision: float64) uses an oracle


def test_no_import_cycles():
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in GRAPH.get(m, ()):
            if d.startswith("TOOL:") or d not in GRAPH:
                continue
            if state.get(d) == 1:
                cycle = stack[stack.index(d):] + [d]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2
    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_tools_are_above_the_core():
    for pkg in TOOLS:
        assert (ROOT / pkg / "__init__.py").is_file(), pkg


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT).as_posix() for d in ("rasterizer",) + TOOLS
                                        for p in (ROOT / d).rglob("*.py")))
def test_every_module_opens_with_a_docstring(path):
    tree = ast.parse((ROOT / path).read_text())
    doc = ast.get_docstring(tree)
    if Path(path).name == "__main__.py":
        return
    assert doc and len(doc.split()) >= 4, f"{path}: say what this module does in a docstring"


def test_graph_reader_sees_known_edges():
    """The checker itself: it must see the edges it is meant to police."""
    assert "prepare" in GRAPH["renderer"] and "setup" in GRAPH["pipeline"]
    assert "textures" in GRAPH["reference_shade"] and "limits" in GRAPH["setup"]


MAX_MODULE_LINES = 600
# modules allowed over the limit for now, with the reason (split them, do not add to this)
OVER_LIMIT: dict = {}


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT).as_posix() for p in PKG.rglob("*.py")))
def test_modules_stay_readable(path):
    """No module of the core over ~600 lines: a stage that grows splits by what it does."""
    n = len((ROOT / path).read_text().splitlines())
    if path in OVER_LIMIT:
        pytest.xfail(f"{path}: {n} lines ({OVER_LIMIT[path]})")
    assert n <= MAX_MODULE_LINES, f"{path} has {n} lines; split it (limit {MAX_MODULE_LINES})"
