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
# The assets live outside the repo at <repo>/../shared/assets (override with RASTER_TEST_ASSETS).
import os as _os  # noqa: E402
from pathlib import Path as _Path  # noqa: E402

import pytest  # noqa: E402

ASSETS_DIR = _Path(_os.environ.get("RASTER_TEST_ASSETS",
                                   _Path(__file__).resolve().parents[1].parent / "shared" / "assets"))


@pytest.fixture(scope="session")
def assets_dir():
    """Folder that contains spot/; tests needing it are skipped when it is absent."""
    if not (ASSETS_DIR / "spot" / "spot_triangulated_good.obj").is_file():
        pytest.skip(f"Spot assets not found in {ASSETS_DIR} (set RASTER_TEST_ASSETS to the folder "
                    f"that contains spot/)")
    return ASSETS_DIR
