"""The project's shape: every package (rasterizer's stage folders, accuracy, raster_dask,
benchmarks, cli) imports one way, bottom to top, with no import cycles; the oracles never import
production stages; every module says in its opening docstring what it does and stays readable.
Read from the source (ast), nothing is imported."""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "rasterizer"

# Every package of the project, bottom to top: a module may import modules of its own layer or a
# lower one. The folders of rasterizer/ are its stages (docs/architecture.md, "How it renders").
LAYERS = (
    "rasterizer.core",      # limits, errors, keys, files, atomic writes, metrics, numba plumbing
    "rasterizer.assets",    # meshes and textures
    "rasterizer.scene",     # the scene model and its YAML loader
    "rasterizer.prepare",   # scene -> static per-scene data and the tables the tile loop reads
    "rasterizer.front",     # clip + setup, binning
    "rasterizer.tiles",     # the parallel loop over tiles and everything it calls
    "rasterizer.oracle",    # NumPy references (used by the frame only for precision: float64)
    "rasterizer.frame",     # pipeline driver, shadow maps, Renderer, Frame, output
    "rasterizer",           # the package's public names
    "accuracy",             # tools built on the core, never imported by it
    "raster_dask",
    "benchmarks",
    "cli",
)
# what an oracle may import besides the layers below the stages it checks: plain data types
ORACLE_MAX_LAYER = LAYERS.index("rasterizer.prepare")
ORACLE_DATA = ("rasterizer.tiles.visibility",)
# within a layer, the order where it matters: rasterizer.core.env runs before numba is imported,
# so it imports nothing of the package
CORE_FIRST = "rasterizer.core.env"


def _layer_of(mod: str):
    best = None
    for i, name in enumerate(LAYERS):
        if mod == name or mod.startswith(name + "."):
            if best is None or len(name) > len(LAYERS[best]):
                best = i
    return best


def _modules():
    out = {}
    for top in ("rasterizer", "accuracy", "raster_dask", "benchmarks", "cli"):
        for f in sorted((ROOT / top).rglob("*.py")):
            rel = f.relative_to(ROOT).with_suffix("").parts
            if rel[-1] == "__init__":
                rel = rel[:-1]
            out[".".join(rel)] = f
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set:
    """Project modules imported by the module `name` (anywhere in it, functions included)."""
    is_pkg = path.name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    deps = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)] if node.level > 1 else here
                mod = ".".join(base + (node.module.split(".") if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                deps.add(mod + "." + a.name if mod + "." + a.name in MODULES else mod)
        elif isinstance(node, ast.Import):
            deps.update(a.name for a in node.names)
    out = set()
    for d in deps:
        while d and d not in MODULES:
            d = d.rsplit(".", 1)[0] if "." in d else ""
        if d and d != name:
            out.add(d)
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    unplaced = [m for m in GRAPH if _layer_of(m) is None]
    assert not unplaced, f"place these modules in LAYERS (tests/test_architecture.py): {unplaced}"


def test_rasterizer_folders_are_the_layers():
    """Every folder of rasterizer/ is a layer, and no module sits loose beside them."""
    folders = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert {f"rasterizer.{f}" for f in folders} == {x for x in LAYERS if x.startswith("rasterizer.")}
    loose = sorted(p.name for p in PKG.glob("*.py") if p.name != "__init__.py")
    assert not loose, f"modules loose in rasterizer/: {loose}"


def test_docs_table_is_the_tree():
    """docs/architecture.md's stage table names exactly the folders and modules on disk."""
    import re
    table = {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        m = re.match(r"\| [^|]+ \| `(\w+)/` \| ([^|]+) \|", line)
        if m:
            table[m.group(1)] = set(re.findall(r"`(\w+)`", m.group(2)))
    disk = {p.name: {f.stem for f in p.glob("*.py") if f.stem != "__init__"}
            for p in PKG.iterdir() if (p / "__init__.py").is_file()}
    assert table == disk


@pytest.mark.parametrize("mod", sorted(GRAPH))
def test_imports_flow_one_way(mod):
    r = _layer_of(mod)
    for dep in GRAPH[mod]:
        dr = _layer_of(dep)
        if LAYERS[r] == "rasterizer.oracle":
            assert dr <= ORACLE_MAX_LAYER or dep in ORACLE_DATA or LAYERS[dr] == LAYERS[r], \
                f"oracle {mod} imports the production stage {dep}"
            continue
        assert dr <= r, f"{mod} ({LAYERS[r]}) imports {dep} ({LAYERS[dr]}), a layer above it"


def test_env_runs_first():
    assert not GRAPH[CORE_FIRST], f"{CORE_FIRST} must import nothing of the project"


def test_no_import_cycles():
    state, stack = {}, []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(GRAPH.get(m, ())):
            if d not in GRAPH:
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


@pytest.mark.parametrize("path", sorted(p.relative_to(ROOT).as_posix() for p in MODULES.values()))
def test_every_module_opens_with_a_docstring(path):
    tree = ast.parse((ROOT / path).read_text())
    doc = ast.get_docstring(tree)
    if Path(path).name == "__main__.py":
        return
    assert doc and len(doc.split()) >= 4, f"{path}: say what this module does in a docstring"


def test_graph_reader_sees_known_edges():
    """The checker itself: it must see the edges it is meant to police."""
    assert "rasterizer.prepare.prepared" in GRAPH["rasterizer.frame.renderer"]
    assert "rasterizer.front.setup" in GRAPH["rasterizer.frame.pipeline"]
    assert "rasterizer.assets.textures" in GRAPH["rasterizer.oracle.shade"]
    assert "rasterizer.core.limits" in GRAPH["rasterizer.front.setup"]
    assert "cli.common" in GRAPH["cli.main"] and "benchmarks.options" in GRAPH["cli.cmd_bench"]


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
