"""raster cache info|clear: show or empty the on-disk caches of prepared assets and loaded meshes."""
from __future__ import annotations

import os

import click

from .common import echo_json


def _folder_stats(folder, suffix):
    n = size = 0
    if folder is not None:
        try:
            for e in os.scandir(folder):
                if e.name.endswith(suffix) and not e.name.startswith(".") and e.is_file():
                    n += 1
                    size += e.stat().st_size
        except OSError:
            pass
    return {"folder": str(folder) if folder is not None else None, "entries": n, "bytes": size}


def _mib(n) -> str:
    return f"{n / (1 << 20):.1f} MiB"


@click.command(short_help="Show or empty the caches of prepared assets and meshes.")
@click.argument("action", type=click.Choice(["info", "clear"]))
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def cache(action, as_json):
    """info: where the caches are, how many entries and bytes they hold, and the asset cache's
    size bound (RASTER_ASSET_CACHE_BYTES). clear: remove every entry of the asset cache (mip
    chains, decoded images, procedural textures, displaced meshes) and of the mesh cache; compiled
    kernels are kept. Both caches live in the kernel cache folder of this package version
    (RASTER_CACHE_DIR) and refill on the next render."""
    from rasterizer.assets import asset_cache as assetcache
    from rasterizer.assets import mesh_cache as meshcache
    if action == "clear":
        assets = assetcache.clear()
        meshes = 0
        folder = meshcache._folder()
        if folder is not None and folder.is_dir():
            for e in os.scandir(folder):
                if e.name.endswith(".npz") and e.is_file():
                    try:
                        os.unlink(e.path)
                        meshes += 1
                    except OSError:
                        pass
        if as_json:
            echo_json({"action": "clear", "assets_removed": assets, "meshes_removed": meshes})
        else:
            click.echo(f"cache clear: removed {assets} asset entries and {meshes} mesh entries")
        return
    info = {"assets": assetcache.info(), "meshes": _folder_stats(meshcache._folder(), ".npz"),
            "kernels": os.environ.get("NUMBA_CACHE_DIR")}
    if as_json:
        echo_json(info)
        return
    a, m = info["assets"], info["meshes"]
    click.echo(f"assets:  {a['entries']} entries, {_mib(a['bytes'])} of {_mib(a['limit'])}"
               f"{' (off)' if a['limit'] == 0 else ''}  {a['folder']}")
    click.echo(f"meshes:  {m['entries']} entries, {_mib(m['bytes'])}  {m['folder']}")
    click.echo(f"kernels: {info['kernels']}")
