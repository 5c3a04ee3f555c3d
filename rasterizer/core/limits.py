"""Every limit, constant and choice list of the renderer, in one place.

Kernels import these names directly: numba freezes module globals into the compiled code, and the
kernel cache folder is keyed by a hash of the package's sources (rasterizer.core.env), so a change
here recompiles every kernel that uses it. Pure Python: no numpy, no numba.
"""

# --- fixed-point coverage --------------------------------------------------------------------
SUBPIXEL_BITS = 8                  # window coordinates in 1/256 px (int64), as llvmpipe
SUBPIXEL = 1 << SUBPIXEL_BITS
SUBPIXEL_F = float(SUBPIXEL)
SUBPIXEL_MASK = SUBPIXEL - 1
GUARD_BAND_PX = 1 << 21            # |x_win - W/2| <= 2^21 px keeps every int64 product < 2^62
MAX_SUB = 7                        # a triangle clipped by 6 planes is at most a 9-gon -> 7 fans

# --- images and samples ----------------------------------------------------------------------
SAMPLE_COUNTS = (1, 4, 8, 16, 64)  # D3D patterns for 4/8/16, a regular 8x8 grid for 64
MAX_SIZE = 16384                   # image width/height and procedural texture size, pixels
MAX_SAMPLES_TOTAL = 1 << 28        # width * height * spp; ~10 GiB of per-sample buffers
TILE_SIZES = (8, 16, 32, 64, 128)  # powers of two (binning shifts)
DEFAULT_TILE = 64

# --- kernel block sizes (fixed by sample index: results never depend on the thread count) -----
SHADE_BLOCK = 1024                 # samples per shading / interpolation / sampling block
ENCODE_BLOCK = 4096                # values per 8-bit encode block
BIN_CHUNK = 4096                   # triangles per parallel setup + binning chunk (at most 64
MAX_BIN_CHUNKS = 64                # chunks; fewer than PARALLEL_MIN_FACES triangles: serial)
PARALLEL_MIN_FACES = 16384

# --- geometry --------------------------------------------------------------------------------
MAX_SUBDIVISIONS = 7               # tessellation levels (displacement, icosphere)
BUMP_KN = 44.17                    # default bump kn: the course's 0.1 on heights 0..255·√3 (grey
                                   # |RGB8|) = 0.1·255·√3 on raster's heights in [0, 1]
MAX_SEGMENTS = 4096                # primitive segments / rings / plane divisions
UP_PARALLEL_EPS = 1e-12            # |f x up| <= eps * |f| * |up|: up is parallel to the view
                                   # (the scene check and geometry.look_at use this one test; at
                                   # 1e-12 the frame's direction is still good to ~1e-4 rad)
RIGID_EPS = 1e-6                   # a camera's world_to_camera rotation: |R^T R - I| <= this

# --- scene values ----------------------------------------------------------------------------
F32_MAX = 3.4028234663852886e38    # every scene number must fit float32, what the kernels use
MAX_EXPOSURE = 64                  # render.exposure in stops, -64..64
MAX_TEXTURE_SCALE = 4096           # procedural texture scale (cells / checks / frequency)
MAX_OCTAVES = 16                   # noise octaves
MAX_SEED = 2 ** 32 - 1             # noise seed

# --- hostile input: files, YAML, memory ------------------------------------------------------
MAX_SCENE_BYTES = 4 << 20          # a scene (YAML) file is read only when at most 4 MiB
PIPE_TIMEOUT = 10.0                # s a scene pipe/FIFO may stay silent (RASTER_PIPE_TIMEOUT)
MAX_MESH_BYTES = 1 << 30           # a mesh file, and each file it references (glTF buffers)
MAX_IMAGE_BYTES = 256 << 20        # a texture image file
MAX_COMPARE_BYTES = 1 << 30        # an image or .npy file given to raster compare / golden
MAX_YAML_ALIASES = 1000            # alias uses (*name, <<: *name) in one scene file
MAX_YAML_DEPTH = 64                # nesting of mappings and lists in one scene file
MAX_YAML_NODES = 200_000           # nodes of the document with every alias expanded
MEMORY_SHARE = 0.5                 # default render.memory_limit: this share of the smallest of
                                   # MemAvailable, rlimit and cgroup headroom (scene.budget)
FALLBACK_MEMORY = 4 << 30          # ... or of this when the available memory cannot be read
# resource estimate (rasterizer.scene.budget): bytes the renderer holds per unit
BUDGET_SAMPLE_BYTES = 64           # visibility 16 + colour 12 + sample index 8 + attributes ~28
BUDGET_VERTEX_BYTES = 96           # world position/normal/uv/colour/tangent, clip + window coords
BUDGET_TRIANGLE_BYTES = 160        # faces, material/object ids, setup entry, bin entries
BUDGET_FRAGMENT_BYTES = 84        # per fragment of a worker's transparency scratch (tiles/oit.py: 6 int64 + 9 float32 rows)
BUDGET_TEXEL_BYTES = 12            # per texel and channel: float32 kept, the decoded file, blocks
BUDGET_MIP_TEXEL_BYTES = 28        # ... of a trilinear texture: the mip chain's build peak (level
                                   # 0 in float32 and float64 and the first level's temporaries;
                                   # 24 measured with tracemalloc)

# --- scene choices (user-facing enumerations) ------------------------------------------------
SHADERS = ("normal", "color", "depth", "blinn_phong", "pbr")
COVERAGE_MODES = ("fixed8", "fixed4", "float")   # 8 / 4 sub-pixel bits, or float32 edges
CULL_MODES = ("none", "back", "front")
INTERPOLATIONS = ("perspective", "affine")
PRECISIONS = ("float32", "float64")
SHADING_RATES = ("sample", "pixel")
COLOR_SPACES = ("srgb", "linear")
CAMERA_TYPES = ("perspective", "orthographic")
NORMAL_MAP_SPACES = ("tangent", "object")
DISPLACEMENT_MODES = ("geometry", "shading")
TANGENT_FRAMES = ("per_pixel", "per_vertex")
# each texture filter and what it needs, the one place the rest reads: "mips" a mip chain built,
# packed and budgeted (MIP_FILTERS), "derivatives" the samples' screen-space uv derivatives
# computed (DERIVATIVE_FILTERS: trilinear picks its level from them, anisotropic walks the
# footprint they span; a geometry displacement has none). A new filter: its line here and its
# FILTER_* code below, its kernel branch (rasterizer.tiles.shade_step.sample_texture) and its
# float64 twin (rasterizer.assets.sampler.sample_reference).
FILTER_NEEDS = {"nearest": (), "bilinear": (), "trilinear": ("mips", "derivatives"),
                "anisotropic": ("mips", "derivatives")}
FILTERS = tuple(FILTER_NEEDS)
MIP_FILTERS = tuple(f for f, n in FILTER_NEEDS.items() if "mips" in n)
DERIVATIVE_FILTERS = tuple(f for f, n in FILTER_NEEDS.items() if "derivatives" in n)
MAX_ANISOTROPY = 64               # texture max_anisotropy: taps along the footprint (default 16)
WRAPS = ("repeat", "clamp", "mirror")
TEXTURE_TYPES = ("image", "checker", "grid", "noise", "bricks_normal", "waves", "leaf")
AOV_NAMES = ("depth", "normal", "triangle_id", "uv", "position", "alpha")
ALPHA_MODES = ("opaque", "mask", "blend")        # glTF's alphaMode names, lower case
# render.transparency: every fragment sorted (exact), the K nearest sorted and the rest merged
# (k_buffer, K = render.k_buffer), or weighted blended OIT (McGuire and Bavoil 2013)
TRANSPARENCY_METHODS = ("exact", "k_buffer", "weighted")
K_BUFFER_SIZES = (1, 2, 4, 8)
OIT_EXACT, OIT_K_BUFFER, OIT_WEIGHTED = 0, 1, 2
OIT_BAND_SAMPLES = 1024            # samples of a tile the blend pass handles at once (cache-sized)

# --- caches -------------------------------------------------------------------------------------
MEMO_BYTES = 256 << 20            # decoded/generated assets kept per process (rasterizer.core.memo)
ASSET_CACHE_BYTES = 1 << 30       # prepared assets kept on disk across processes (assets.asset_cache)

# --- files -----------------------------------------------------------------------------------
IMAGE_OUTPUTS = (".png", ".jpg", ".jpeg", ".exr", ".npy", ".tif", ".tiff")
MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf", ".npz")

# --- kernel codes shared between stages ------------------------------------------------------
FILTER_NEAREST, FILTER_BILINEAR, FILTER_TRILINEAR, FILTER_ANISOTROPIC = 0, 1, 2, 3
WRAP_REPEAT, WRAP_CLAMP, WRAP_MIRROR = 0, 1, 2
CULL_NONE, CULL_BACK, CULL_FRONT = 0, 1, 2
# per input triangle (setup.classify)
ST_INSIDE, ST_REJECTED, ST_CLIP, ST_NONFINITE = 0, 1, 2, 3
# per setup entry (setup -> binning -> raster)
E_OK, E_ZERO_AREA, E_CULLED, E_OFFSCREEN, E_NO_SAMPLE = 0, 1, 2, 3, 4
CODE_NONFINITE = 64                # vertex outcode bit: a non-finite clip coordinate

# --- the tile loop's material and texture tables (rasterizer.prepare.pack -> rasterizer.tiles.loop) --------
TILE_BLOCK = 256                   # samples per shading block inside a tile (L1/L2-sized rows)
VERTEX_CHUNK = 16384               # vertices per parallel chunk of the vertex stage (serial below 2)
# shader codes (SHADERS order) and the float64 reference (render.precision: float64, shaded in
# NumPy after the tile loop)
(SHADER_NORMAL, SHADER_COLOR, SHADER_DEPTH, SHADER_BLINN_PHONG, SHADER_PBR,
 SHADER_REFERENCE) = 0, 1, 2, 3, 4, 5
PBR_MIN_ROUGHNESS = 0.04           # perceptual roughness floor of shader pbr (a = r² > 0)
# attribute bits of a material
ATTR_POSITION, ATTR_NORMAL, ATTR_UV, ATTR_COLOR, ATTR_TANGENT, ATTR_UVLEN = 1, 2, 4, 8, 16, 32
# integer columns of the material table
(MI_SHADER, MI_ATTRS, MI_KD_TEX, MI_KD_MULT, MI_MIPMAPS, MI_SPECULAR, MI_NMAP_TEX, MI_NMAP_OBJECT,
 MI_NMAP_FLIP, MI_PER_PIXEL, MI_BUMP_TEX, MI_BUMP_SCALED, MI_BUMP_MOVES, MI_KA_KD, MI_ALPHA_MODE,
 MI_ALPHA_TEX, MI_MR_TEX, MI_AO_TEX, MI_EM_TEX,
 MI_COLUMNS) = range(20)  # MI_KA_KD: ka follows the per-sample kd (ka: null)
# MI_ALPHA_MODE: ALPHA_MODES index; MI_ALPHA_TEX: texture row of the colour texture's alpha
# (-1: none); with it, a blend material's colour texture row holds premultiplied colour
ALPHA_OPAQUE, ALPHA_MASK, ALPHA_BLEND = 0, 1, 2
KD_MULT_NONE, KD_MULT_VERTEX, KD_MULT_BASE = 0, 1, 2   # texel * nothing / vertex colour / colour
# float32 columns of the material table
MF_BASE, MF_KA, MF_KS = 0, 3, 6    # RGB triples
MF_SHININESS, MF_NMAP_STRENGTH, MF_BUMP_C1, MF_BUMP_C2, MF_DISP, MF_MID, MF_OPACITY, MF_CUTOFF = range(9, 17)
# shader pbr: metallic, roughness, occlusion strength, emissive RGB
MF_METALLIC, MF_ROUGHNESS, MF_AO_STRENGTH, MF_EMISSIVE, MF_COLUMNS = 17, 18, 19, 20, 23
# texture table columns: first row in the level table, level count, filter, wrap, decode table
# row of 8-bit texels (-1: float32 texels), max_anisotropy (anisotropic filter's tap limit)
TI_LEVEL0, TI_NLEVELS, TI_FILTER, TI_WRAP, TI_LUT, TI_ANISO, TI_COLUMNS = range(7)
# per-frame counters of the tile loop (per tile)
(TS_COVERED, TS_CLAMPED, TS_SHADED, TS_TEXTURED, TS_NORMAL_MAPPED, TS_BUMPED, TS_LIT,
 TS_FRAGMENTS, TS_COLUMNS) = range(9)    # TS_FRAGMENTS: transparent fragments composited
# phases of the instrumented tile loop (time stamp counter ticks summed over tiles)
PHASES = ("raster", "list", "interpolate", "texture", "shade", "resolve")
(PH_RASTER, PH_LIST, PH_INTERPOLATE, PH_TEXTURE, PH_SHADE, PH_RESOLVE) = range(6)

# --- lights and shadows (rasterizer.scene.lights, lighting, shadows) --------------------------
# (the light types and their kernel codes: rasterizer.scene.lights.LIGHT_TYPES)
SHADOW_PCF = (1, 2, 3, 5)          # percentage-closer filter: 1 tap, bilinear 2x2, 3x3, 5x5 taps
MIN_SHADOW_RESOLUTION = 16
MAX_SHADOW_RESOLUTION = 8192       # per map (a point light has six of them)
MAX_SPOT_ANGLE = 89.0              # the spot map is a perspective projection of the outer cone
MAX_SLOPE_TAN = 100.0              # slope-scaled bias: tan(angle to the light) capped (~89.4°)
SHADOW_MARGIN = 1e-3               # fitted map volumes grow by this share of the scene's size
# columns of the light table the lighting stage reads (one float32 row per light); an area light
# (rasterizer.area_light): P centre, D normal, RGB radiance, AX..AZ / BX..BZ the half edges
# (w/2)·e_w and (h/2)·e_h, TWO_SIDED 0 or 1
(LX_TYPE, LX_PX, LX_PY, LX_PZ, LX_DX, LX_DY, LX_DZ, LX_R, LX_G, LX_B, LX_COS_OUTER, LX_COS_INNER,
 LX_SHADOW, LX_PCF, LX_BIAS, LX_SLOPE, LX_AX, LX_AY, LX_AZ, LX_BX, LX_BY, LX_BZ, LX_TWO_SIDED,
 LX_COLUMNS) = range(24)
# an area light's soft shadow (rasterizer.tiles.area_light): SHADOW its first map, AREA_MAPS the
# n of its n x n grid of maps (the cone columns, unused by area rows), BIAS and SLOPE as above
LX_AREA_MAPS = LX_COS_OUTER
MAX_AREA_SHADOW_MAPS = 16          # n of the n x n grid of maps of an area light's soft shadow
AREA_SHADOW_MAX_TAN = 8.0          # an area light's map sees at most atan(8) = 82.9° off its normal
# columns of the shadow map table (one float64 row per map; a point light has six, face
# 2*axis + (component < 0)): the map's view-projection (16, row-major), its linear-depth row (4),
# texel size at depth d = TEXEL_A + TEXEL_B * d (world units), resolution, offset of its texels
(SM_VP, SM_DEPTH, SM_TEXEL_A, SM_TEXEL_B, SM_RES, SM_OFFSET, SM_COLUMNS) = (0, 16, 20, 21, 22, 23,
                                                                           24)
BUDGET_SHADOW_TEXEL_BYTES = 4      # per shadow map texel (float32 depth)
BUDGET_SHADOW_VIS_BYTES = 16       # per texel of the visibility buffer a map resolution renders
                                   # into (one per distinct resolution, shared by its maps)
