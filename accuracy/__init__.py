"""What accuracy costs in time: sweep the renderer's accuracy knobs against a converged reference.

    result = accuracy.study("scenes/checker_plane.yaml", knobs=["samples", "filter"],
                                       out_dir="accuracy-checker_plane", frames=5)

Each knob is swept one setting at a time from a **baseline** (the scene as written); every setting
is timed like the benchmarks (one Renderer per setting, one untimed warm-up frame so JIT compile or
cache load is excluded, then ``frames`` timed frames, median of ``frame.stats["timings"]["frame"]``)
and compared with a **reference** render in which every knob is at its most accurate setting:

============== ======================================================================================
knob           settings swept (reference setting last where it is one of them)
============== ======================================================================================
samples        1, 4, 16, 64 spp (render.samples). Patterns: D3D standard 4/8/16 (1/16-px grid),
               regular 8×8 grid for 64 (rasterizer.core.sample_patterns). Reference: 64.
filter         nearest, bilinear, trilinear, anisotropic on every colour texture (Texture.filter).
               Reference: bilinear **at 64 spp** (see below). Skipped without colour textures.
interpolation  perspective, affine (render.interpolation). Reference: perspective.
coverage       fixed8, fixed4, float (render.coverage: int64 edge functions on 8 / 4 sub-pixel
               bits with the top-left rule, or float32 edge functions without a tie rule).
               Reference: fixed8.
precision      float32 (Numba kernels), float64 (NumPy, rasterizer.oracle.shade).
               Reference: float64.
tessellation   displacement.subdivisions 0..5 (uniform) and budget_px 8/4/2 (adaptive, at most 5
               levels); only materials with geometric displacement. Reference: 5 levels uniform.
tangent_frame  per_vertex, per_pixel (materials with a normal map / bump). Reference: per_pixel.
shadow_*       shadow_resolution 256..4096, shadow_pcf 1/2/3/5, shadow_bias (bias/slope_bias 0/0 ..
               2/4), set on every shadowed light (accuracy.shadows). Reference: exact ray-cast
               visibility (below).
============== ======================================================================================

The shadow knobs are measured against the scene as written with exact visibility instead of
shadow maps (float64 shading, each shadowed light's term times the ray cast of
accuracy.visibility): the image metrics below plus ``lit_wrong``, the share of light-reached
samples whose lit/shadowed state (lit share of the PCF taps >= 1/2) differs from the ray cast.
Their time is the frame rendering its shadow maps again (``maps_reused_ms``: reusing them).
A study of shadow knobs only renders no converged reference. The converged reference itself
shades every light type with exact ray-cast shadows.

plus a joint sweep samples × filter (1/4/16 spp × bilinear/trilinear/anisotropic) when there
are textures. Area lights are measured by an analytic study (accuracy.area: the renderer's exact
diffuse and LTC specular against a converged stratified Monte Carlo estimate); a scene's float64
reference shades them with the float64 twin of the same formulas (rasterizer.prepare.area_lights).

Why bilinear (not trilinear) in the reference: the quantity a pixel should show is the integral of
the (bilinearly reconstructed) texture over the pixel's footprint. 64 box-resolved samples of a
*bilinear* lookup estimate exactly that integral. Trilinear mip-mapping already pre-filters each
lookup over a whole-pixel footprint (its LOD comes from the per-pixel uv derivatives, not the
per-sample spacing), so 64 trilinear samples integrate a blurred texture over the pixel a second
time: the result converges to the integral of the texture convolved with an extra ≈ 1-2 pixel box,
i.e. an over-blurred image. `checker_filter_study` measures this against an analytic checkerboard.

Error metrics are computed in linear space on the clamped [0, 1] image (``color · 2^exposure``):
RMSE, PSNR (peak 1), max abs error, share of pixels whose max channel error exceeds 1/255, and an
edge-only RMSE over the pixels within 1 px of a silhouette. Silhouettes come from the reference's
triangle_id AOV: neighbouring pixels whose triangle differs *and* one is background, they belong to
different objects, or their depths differ by more than 10 % (a depth discontinuity). Plain
triangle-id changes inside a smooth mesh are not silhouettes (they would mark most of a fine mesh).

The reference image is cached per scene (key: SHA-256 of the scene's validated data, the overrides,
the image size, the reference recipe version and the size/mtime of the asset files) in the user
cache dir (platformdirs) or ``cache_dir``. The analytic references (`coverage_area_study`,
`shared_edge_double_hits`, `checker_filter_study`, `uv_interpolation_study`,
`displaced_sphere_study`) need no reference image; they are reported with ``analytic=True``.
"""
from .analytic import (analytic_studies, checker_filter_study, coverage_area_study,  # noqa: F401
                       displaced_sphere_study, shared_edge_double_hits, uv_interpolation_study)
from .knobs import KNOBS, REFERENCE_SETTINGS, SCHEMA, reference_scene  # noqa: F401
from .measure import display, image_metrics, silhouette_mask  # noqa: F401
from .reference import reference_key, render_reference  # noqa: F401
from .report import analytic_markdown, markdown_table, pareto_front  # noqa: F401
from .study import study  # noqa: F401

__all__ = ["KNOBS", "REFERENCE_SETTINGS", "SCHEMA", "study", "image_metrics", "silhouette_mask",
           "display", "render_reference", "reference_scene", "reference_key", "pareto_front",
           "markdown_table", "analytic_markdown", "analytic_studies", "coverage_area_study",
           "shared_edge_double_hits", "checker_filter_study", "uv_interpolation_study",
           "displaced_sphere_study"]
