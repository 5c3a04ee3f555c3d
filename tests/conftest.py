# --- hypothesis profiles (rasterizer equivalence tests) -------------------------------------
# "ci" is the default: few examples, no deadline (the fast path JIT-compiles on first use).
# "deep" is for nightly runs: select it with `pytest --hypothesis-profile=deep`.
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci", max_examples=12, deadline=None, derandomize=True, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile(
    "deep", max_examples=400, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.load_profile("ci")


# --- shared assets (Spot the cow) -----------------------------------------------------------
# Found by the renderer's own asset search (RASTER_ASSETS, as README and .ci/run say), falling
# back to the development layout <repo>/../shared/assets.
from pathlib import Path as _Path  # noqa: E402

import pytest  # noqa: E402

from rasterizer.scene.asset_paths import find_asset_folder  # noqa: E402

SPOT_FILES = ("spot/spot_triangulated_good.obj", "spot/spot_texture.png")
ASSETS_DIR = find_asset_folder(*SPOT_FILES,
                               fallbacks=[_Path(__file__).resolve().parents[1].parent / "shared"
                                          / "assets"])


@pytest.fixture(scope="session")
def assets_dir():
    """Folder that contains spot/; tests needing it are skipped when it is absent."""
    if ASSETS_DIR is None:
        pytest.skip("Spot assets not found (set RASTER_ASSETS to the folder that contains spot/)")
    return ASSETS_DIR
