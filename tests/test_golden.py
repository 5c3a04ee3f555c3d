"""Regression images: every shipped scene matches its golden PNG in tests/golden.

Tolerance: RMSE <= 0.01 on [0, 1] 8-bit images at 160 px wide (rendering is deterministic, so a
change is a real change). On failure, tests/_failures/<scene>.actual.png and .diff.png are written
and named in the assertion message. Regenerate after an intended change with:

    RASTER_ASSETS=../shared/assets raster golden update
"""
from pathlib import Path

from click.testing import CliRunner

from cli.main import cli

ROOT = Path(__file__).resolve().parent.parent


def test_shipped_scenes_match_goldens(monkeypatch):
    from conftest import ASSETS_DIR
    monkeypatch.chdir(ROOT)
    if ASSETS_DIR is not None:              # without the assets, the Spot scenes are skipped
        monkeypatch.setenv("RASTER_ASSETS", str(ASSETS_DIR))
    res = CliRunner().invoke(cli, ["golden", "check"])
    failures = sorted(p.name for p in (ROOT / "tests" / "_failures").glob("*.diff.png")) \
        if res.exit_code else []
    assert res.exit_code == 0, (f"golden check failed (exit {res.exit_code}); diffs in "
                                f"tests/_failures: {failures}\n{res.output}")
    assert "fail" not in res.output.lower() or "0 failed" in res.output.lower()
