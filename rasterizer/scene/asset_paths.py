"""Where the files a scene names are found, and which of them may be read: one path policy for
meshes, textures and the files a mesh names (glTF buffers).

* A relative path is looked up in the scene file's folder (the current folder for a scene given
  as a dict), then each `--assets` folder, then each RASTER_ASSETS folder, then the package's
  own assets (data/assets: Spot); the first existing candidate wins. Absolute paths (and ~) are taken as they are.
* Whatever is found must be a regular file within its size limit (no FIFO, device or directory).
* Confined (`--confine`, ``load_scene(..., confine=True)``): absolute paths are refused, and so is
  any candidate whose real path (symlinks resolved) is outside every search folder — ``../x``, a
  symlink pointing out, a glTF buffer outside.

Touches the file system only through stat/realpath (files.py reads). Raises SceneError messages
without a location; the builder adds the key path.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

from rasterizer.core.errors import SceneError
from rasterizer.core.files import file_type, inside, size_text
from rasterizer.core.limits import MAX_IMAGE_BYTES, MAX_MESH_BYTES
from rasterizer.assets.mesh_files import locate_side_file

__all__ = ["asset_search_path", "asset_path", "find_asset_folder", "AssetPolicy", "LIMITS",
           "PACKAGED_ASSETS", "GENERATED"]

LIMITS = {"mesh": MAX_MESH_BYTES, "texture": MAX_IMAGE_BYTES}


# assets shipped with the package (Spot: mesh and texture public domain, a generated height map;
# data/assets/spot/README.md), searched after every folder the user gives
PACKAGED_ASSETS = Path(__file__).resolve().parent.parent / "data" / "assets"
GENERATED = (PACKAGED_ASSETS / "spot" / "hmap.jpg",)      # stand-ins, not the course's files


def asset_search_path(scene_dir=None, assets=(), packaged=True) -> list[Path]:
    """Directories searched for relative asset paths, in order: the scene file's folder (or the
    current directory for scenes given as dicts), each of `assets`, each entry of RASTER_ASSETS
    (os.pathsep-separated), then (packaged) the package's own assets (PACKAGED_ASSETS: spot/).
    Duplicates are dropped."""
    dirs = [Path(scene_dir) if scene_dir is not None else Path.cwd()]
    dirs += [Path(os.path.expanduser(str(a))) for a in assets]
    env = os.environ.get("RASTER_ASSETS", "")
    dirs += [Path(os.path.expanduser(p)) for p in env.split(os.pathsep) if p.strip()]
    if packaged:
        dirs.append(PACKAGED_ASSETS)
    out, seen = [], set()
    for d in dirs:
        key = str(d.absolute())
        if key not in seen:
            seen.add(key)
            out.append(d.absolute())
    return out


def asset_path(relative, assets=()) -> Path:
    """The file `relative` (e.g. "spot/spot_texture.png") as the scenes find it: in each of
    `assets`, each RASTER_ASSETS folder, then the package's own assets (Spot ships with the
    package). Raises SceneError naming every place it looked and what to do."""
    rel = Path(relative)
    dirs = asset_search_path(None, assets)[1:]
    for d in dirs:
        if (d / rel).is_file():
            return (d / rel).resolve()
    looked = ", ".join(str(d / rel) for d in dirs)
    raise SceneError(f'asset file not found: "{relative}"; looked in: {looked} (put it in a '
                     f'folder on RASTER_ASSETS, or pass assets=[folder])')


def find_asset_folder(*relative, extra=(), fallbacks=(), packaged=False):
    """The first folder of the asset search path (`extra` folders, then RASTER_ASSETS, then
    `fallbacks`, then with `packaged` the package's assets) that holds every one of the
    `relative` files, as an absolute Path, or None (for benchmarks and tests: the folder
    containing spot/; user code: asset_path)."""
    dirs = asset_search_path(None, extra, packaged=False)[1:] + [Path(f).absolute() for f in fallbacks]
    for d in dirs + ([PACKAGED_ASSETS] if packaged else []):
        if all((d / r).is_file() for r in relative):
            return d.resolve()
    return None


class AssetPolicy:
    """Locates scene files by the policy in the module doc."""

    def __init__(self, search: list[Path], confine: bool = False):
        self.search = list(search)
        self.confine = bool(confine)

    def check_path(self, path, what: str):
        """SceneError when `path` may not be read under confinement (see the module doc)."""
        if self.confine and not inside(path, self.search):
            raise SceneError(f"{what} resolves to {os.path.realpath(path)}, outside the scene "
                             f"folder and the asset folders (--confine)")

    def _regular(self, cand: Path, value: str, kind: str, st) -> Path:
        if not stat.S_ISREG(st.st_mode):
            raise SceneError(f'"{value}" ({cand}) is {file_type(st.st_mode)}, not a regular {kind} file')
        if st.st_size > LIMITS[kind]:
            raise SceneError(f'"{value}" ({cand}) is {size_text(st.st_size)}; {kind} files are read '
                             f'only up to {size_text(LIMITS[kind])}')
        self.check_path(cand, f'"{value}"')
        return cand

    def locate(self, value: str, kind: str) -> Path:
        """The file a scene's `value` (a mesh or texture path) names."""
        p = Path(os.path.expanduser(value))
        if p.is_absolute():
            if self.confine:
                raise SceneError(f'"{value}" is an absolute path; with --confine only paths relative '
                                 f'to the scene folder and the asset folders are read')
            try:
                st = os.stat(p)
            except OSError:
                raise SceneError(f'{kind} file not found: "{value}"') from None
            if stat.S_ISDIR(st.st_mode):
                raise SceneError(f'"{value}" is a directory, expected a {kind} file')
            return self._regular(p, value, kind, st)
        tried = [d / p for d in self.search]
        dirs = []
        for cand in tried:
            try:
                st = os.stat(cand)
            except OSError:
                continue
            if stat.S_ISDIR(st.st_mode):
                dirs.append(cand)
                continue
            return self._regular(cand, value, kind, st)
        if dirs:
            raise SceneError(f'"{value}" is a directory ({dirs[0]}), expected a {kind} file')
        raise SceneError(f'{kind} file not found: "{value}"; looked in: '
                         + ", ".join(str(t) for t in tried)
                         + " (add a folder with --assets or RASTER_ASSETS)")

    def check_side_files(self, mesh_path: Path, names):
        """Every file a mesh names must exist, be regular, within MAX_MESH_BYTES, and (confined)
        inside the search folders."""
        for name in names:
            p = locate_side_file(mesh_path, name)
            what = f'file "{name}" named by the mesh'
            try:
                st = os.stat(p)
            except OSError:
                raise SceneError(f"{what} was not found ({p})") from None
            if not stat.S_ISREG(st.st_mode):
                raise SceneError(f"{what} ({p}) is {file_type(st.st_mode)}, not a regular file")
            if st.st_size > MAX_MESH_BYTES:
                raise SceneError(f"{what} ({p}) is {size_text(st.st_size)}; mesh files are read "
                                 f"only up to {size_text(MAX_MESH_BYTES)}")
            self.check_path(p, what)

