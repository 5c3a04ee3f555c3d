"""Scene bundles: a loaded scene as self-contained data for a process that may not share this
machine's file system (a Dask worker on another host).

A bundle is the validated scene data (after overrides) with every file reference rewritten to a
path inside the bundle, plus the SHA-256 of every file the scene uses: meshes, textures and the
files a mesh loader opens on its own (OBJ `mtllib` and the MTL's texture maps, glTF/GLB buffers
and images). The bytes travel separately, once per content hash; `materialize` rebuilds the
scene folder from them, and the receiver builds the scene from the bundle's data as it is
(build.check_data), with the client's line map when the bundle was made from check_scene (no
mesh read, only hashed), so its errors are located as the client would locate them.
`scene_key` hashes everything an image depends on (scene data, file bytes, extra settings,
renderer version and source), the manifest key of resumable batches. Standard library, PyYAML and the scene model only.
"""
from __future__ import annotations

import hashlib
import json
import os
import posixpath
import re
import shutil
import struct
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from rasterizer.core.errors import SceneError
from rasterizer.core.files import BadFile, open_checked
from rasterizer.core.limits import MAX_MESH_BYTES, MESH_EXTENSIONS

SCENE_FILE = "scene.yaml"
_CHUNK = 1 << 20


@dataclass(frozen=True)
class Bundle:
    data: dict            # scene data, file references rewritten to bundle-relative paths
    files: tuple          # ((path inside the bundle, sha256), ...) sorted by path
    key: str              # sha256 over data and files: the scene's content identity
    nbytes: int           # total size of the files
    # where the data came from, to locate errors as the client would: (file name, {key path:
    # line}, {key path: --set text}) of a check_scene; not part of the key
    origin: tuple | None = None
    scene_file: str = SCENE_FILE     # the scene inside the bundle: scene.yaml, or a mesh file

    def yaml(self) -> str:
        import yaml
        # libyaml's emitter when present (the representers, so the values, are the same): the
        # pure-Python one took ~2/3 of a client's per-scene cost in a Dask batch
        return yaml.dump(self.data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                         sort_keys=False, allow_unicode=True)

    def blobs(self) -> list:
        """Distinct content hashes, in a stable order."""
        return sorted({sha for _, sha in self.files})


def _open(path, what="asset"):
    """A regular file of at most MAX_MESH_BYTES (what the loaders accept), or SceneError."""
    try:
        return open_checked(path, MAX_MESH_BYTES, what)
    except BadFile as e:
        raise SceneError(e.message, file=str(path)) from None


_MEMO: dict = {}                 # (what, file identity and version) -> result, per process
_MEMO_ENTRIES = 4096


def _memo(f, what, compute):
    """compute(f) for the open file f, remembered by the file's identity and version (device,
    inode, size, mtime and ctime in ns): a batch whose scenes share a mesh reads it once."""
    st = os.fstat(f.fileno())
    key = (what, st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
    if key not in _MEMO:
        if len(_MEMO) >= _MEMO_ENTRIES:
            _MEMO.clear()
        _MEMO[key] = compute(f)
    return _MEMO[key]


def file_sha256(path) -> str:
    """The sha256 of an asset file, read under the loaders' checks (SceneError)."""
    with _open(path) as f:
        return _memo(f, "sha256", stream_sha256)


def stream_sha256(f) -> str:
    """The sha256 of the rest of an open binary file, read a chunk at a time."""
    h = hashlib.sha256()
    for block in iter(lambda: f.read(_CHUNK), b""):
        h.update(block)
    return h.hexdigest()


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":"),
                                     ensure_ascii=False).encode()).hexdigest()


# ----------------------------------------------------------------------------- which files

def _search_dirs(scene, assets) -> list[Path]:
    """The documented search order for relative paths: the scene's folder (the current one for
    dict scenes), each --assets folder, each RASTER_ASSETS entry."""
    dirs = [scene.path.parent if scene.path is not None else Path.cwd()]
    dirs += [Path(os.path.expanduser(str(a))) for a in assets]
    env = os.environ.get("RASTER_ASSETS", "")
    dirs += [Path(os.path.expanduser(p)) for p in env.split(os.pathsep) if p.strip()]
    return [d.absolute() for d in dirs]


def _used_files(scene) -> set:
    """Real paths of the files the loaded scene read (or will read): mesh sources and the file of
    every image texture reachable from its textures, materials and objects."""
    used = set()
    for o in scene.objects:
        if not str(o.source).startswith("primitive:"):
            used.add(os.path.realpath(o.source))
    mats = list(scene.materials.values()) + [o.material for o in scene.objects]
    texs = list(scene.textures.values())
    for m in mats:
        texs.append(getattr(m, "texture", None))
        for part in ("normal_map", "bump", "displacement"):
            texs.append(getattr(getattr(m, part, None), "texture", None))
    for t in texs:
        if t is not None and getattr(t, "path", None) is not None:
            used.add(os.path.realpath(t.path))
    return used


def _file_refs(data):
    """(container, key, value, where) for every file reference in scene data: objects[i].mesh and
    the `file` of every image texture mapping (named or inline)."""
    refs = []
    objs = data.get("objects")
    if isinstance(objs, list):
        for i, o in enumerate(objs):
            if isinstance(o, dict) and isinstance(o.get("mesh"), str):
                refs.append((o, "mesh", o["mesh"], f"objects[{i}].mesh"))

    def walk(node, where):
        if isinstance(node, dict):
            if isinstance(node.get("file"), str) and node.get("type", "image") == "image":
                refs.append((node, "file", node["file"], f"{where}.file" if where else "file"))
            for k, v in node.items():
                walk(v, f"{where}.{k}" if where else str(k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{where}[{i}]")
    walk({k: v for k, v in data.items() if k != "objects"}, "")
    if isinstance(objs, list):
        for i, o in enumerate(objs):
            if isinstance(o, dict) and "material" in o:
                walk(o["material"], f"objects[{i}].material")
    return refs


def _resolve(value: str, dirs) -> Path | None:
    p = Path(os.path.expanduser(value))
    if p.is_absolute():
        return p if p.is_file() else None
    for d in dirs:
        if (d / p).is_file():
            return d / p
    return None


# ----------------------------------------------------------------------------- side files

_MTL_MAPS = {"map_kd", "map_ka", "map_ks", "map_ns", "map_d", "map_bump", "bump", "disp",
             "decal", "refl", "norm", "map_ke", "map_pr", "map_pm", "map_ps"}


def _text_lines(path: Path, keyword: bytes):
    with _open(path, "mesh") as f:
        return _memo(f, keyword, lambda f: _scan_lines(f.read(), keyword))


def _scan_lines(data: bytes, keyword: bytes):
    lowered = data.lower()
    if not any(k in lowered for k in keyword.lower().split(b"|")):
        return []                   # a mesh without the keyword: no regex over its lines
    pat = re.compile(rb"^[ \t]*(" + keyword + rb")[ \t]+([^\r\n]+)", re.M | re.I)
    return [(m.group(1).decode("latin-1").lower(), m.group(2).decode("utf-8", "replace").strip())
            for m in pat.finditer(data)]


def _obj_side_files(mesh: Path) -> list[str]:
    """Candidate relative paths (from the OBJ's folder) of its MTL files and their maps."""
    out = []
    for _, rest in _text_lines(mesh, rb"mtllib"):
        names = [rest] + rest.split()
        for name in dict.fromkeys(names):
            mtl = mesh.parent / name
            if not mtl.is_file():
                continue
            out.append(name)
            for _, args in _text_lines(mtl, rb"|".join(k.encode() for k in _MTL_MAPS)):
                toks = args.split()
                for cand in dict.fromkeys([toks[-1], args] if toks else []):
                    for base in (Path(name).parent, Path(".")):
                        rel = (base / cand).as_posix()
                        if (mesh.parent / rel).is_file():
                            out.append(rel)
    return out


def _gltf_json(mesh: Path):
    if mesh.suffix.lower() == ".gltf":
        with _open(mesh, "mesh") as f:
            return json.loads(f.read().decode("utf-8"))
    with _open(mesh, "mesh") as f:
        head = f.read(20)
        if len(head) < 20 or head[:4] != b"glTF":
            return None
        length, ctype = struct.unpack("<II", head[12:20])
        if ctype != 0x4E4F534A:          # 'JSON'
            return None
        return json.loads(f.read(length).decode("utf-8"))


def _gltf_side_files(mesh: Path) -> list[str]:
    try:
        doc = _gltf_json(mesh)
    except (OSError, ValueError, UnicodeDecodeError):
        return []                         # the loader reports a broken file; nothing to send
    if not isinstance(doc, dict):
        return []
    out = []
    for section in ("buffers", "images"):
        for item in doc.get(section) or []:
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and uri and not uri.startswith("data:"):
                rel = unquote(uri)
                if (mesh.parent / rel).is_file():
                    out.append(rel)
    return out


def side_files(mesh: Path) -> list[str]:
    """Relative paths (from the mesh's folder) of the existing files a mesh loader opens besides
    the mesh itself."""
    ext = mesh.suffix.lower()
    if ext == ".obj":
        rels = _obj_side_files(mesh)
    elif ext in (".gltf", ".glb"):
        rels = _gltf_side_files(mesh)
    else:
        rels = []
    for r in rels:
        if Path(r).is_absolute():
            raise SceneError(f"refers to the absolute path {r}, which cannot be sent to a worker",
                             file=str(mesh))
    return list(dict.fromkeys(posixpath.normpath(r.replace(os.sep, "/")) for r in rels))


# ----------------------------------------------------------------------------- bundle

def bundle_scene(scene, assets=()) -> tuple[Bundle, dict]:
    """-> (Bundle, {sha256: local Path}) for a scene returned by load_scene or check_scene (with
    the `assets` folders it was loaded with; from check_scene no mesh is read but to hash it).
    Raises SceneError naming the key of a reference it cannot place."""
    import copy
    data = copy.deepcopy(scene.data)
    dirs = _search_dirs(scene, assets)
    used = scene.used_files() if hasattr(scene, "used_files") else _used_files(scene)
    label = str(scene.path) if scene.path is not None else None
    files: dict = {}                       # bundle path -> sha
    local: dict = {}                       # sha -> local path
    placed: dict = {}                      # real path -> bundle path
    refs = []
    for node, key, value, where in _file_refs(data):
        found = _resolve(value, dirs)
        if found is None or os.path.realpath(found) not in used:
            raise SceneError(f'cannot tell which file "{value}" is (not among the files the '
                             "loaded scene uses)", file=label, key=where)
        real = os.path.realpath(found)
        if real not in placed:
            placed[real] = _place(found, key, files, local)
        refs.append((node, key, real))
    # a mesh file given as the scene stays the scene (its camera frames it, a glTF's own camera
    # and lights apply): references are relative to its place in the bundle
    entry = SCENE_FILE
    if scene.path is not None and Path(scene.path).suffix.lower() in MESH_EXTENSIONS:
        entry = placed.get(os.path.realpath(scene.path), SCENE_FILE)
    base = posixpath.dirname(entry) or "."
    for node, key, real in refs:
        node[key] = posixpath.relpath(placed[real], base)
    file_list = tuple(sorted(files.items()))
    nbytes = sum(os.path.getsize(local[s]) for s in {s for _, s in file_list})
    ctx = getattr(scene, "ctx", None)
    ident = {"data": data, "files": file_list}
    if entry != SCENE_FILE:
        ident["scene"] = entry
    return Bundle(data=data, files=file_list, key=_digest(ident), nbytes=nbytes,
                  origin=(ctx.file, ctx.lines, ctx.tags) if ctx is not None else None,
                  scene_file=entry), local


def _place(found: Path, key: str, files: dict, local: dict) -> str:
    """The bundle path of a referenced file (a mesh with its side files beside it, as its
    loader expects them); adds it to files (bundle path -> sha) and local (sha -> path)."""
    sha = file_sha256(found)
    local[sha] = Path(found)
    if key != "mesh":
        files[f"t/{sha[:20]}/{Path(found).name}"] = sha
        return f"t/{sha[:20]}/{Path(found).name}"
    sides = side_files(Path(found))
    side_shas = []
    for rel in sides:
        s = file_sha256(Path(found).parent / rel)
        local[s] = Path(found).parent / rel
        side_shas.append((rel, s))
    depth = max([len(re.match(r"^(\.\./)*", r + "/").group(0)) // 3 for r in sides] or [0])
    group = "m/" + _digest([sha, side_shas])[:20] + "/" + "_/" * depth
    files[group + Path(found).name] = sha
    for rel, s in side_shas:
        files[posixpath.normpath(group + rel)] = s
    return group + Path(found).name


def materialize(bundle: Bundle, root, blob_path) -> Path:
    """Write the bundle's scene folder under `root`: every file, each taken from blob_path(sha256)
    (a local file with that content: hard-linked, or copied across file systems), and
    scene.yaml (unless a mesh file is the scene). -> the scene file's path (build it from
    bundle.data with build.check_data: the YAML is a rendition for people)."""
    root = Path(root)
    for rel, sha in bundle.files:
        dest = root / rel
        if dest.is_file():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        src = blob_path(sha)
        tmp = dest.with_name(f".{dest.name}.{os.getpid()}.part")
        try:
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)
        os.replace(tmp, dest)
    scene = root / bundle.scene_file
    if not scene.is_file():
        root.mkdir(parents=True, exist_ok=True)
        tmp = root / f".{SCENE_FILE}.{os.getpid()}.part"
        tmp.write_text(bundle.yaml(), encoding="utf-8")
        os.replace(tmp, scene)
    return scene


_VERSION: list = []


def renderer_version() -> str:
    """The package version plus the hash of its sources (any code change re-renders)."""
    if not _VERSION:
        from rasterizer.core import env as _env
        from rasterizer.core import __version__
        _VERSION.append(f"{__version__}+{_env.source_hash()}")
    return _VERSION[0]


def scene_key(bundle: Bundle, overrides=(), **extra) -> str:
    """The manifest key of one output: scene data, file bytes, overrides, extra settings (output
    format, size, ...) and the renderer version."""
    return _digest({"bundle": bundle.key, "overrides": list(overrides), "extra": extra,
                    "renderer": renderer_version()})
