# raster — the built-in default scene (rendered by `raster render` with no scene file).
# It doubles as an annotated example of the scene format; the complete key reference is
# generated into docs/scenes.md from the declarations in rasterizer/scene/.
# Only procedural geometry and textures are used, so it needs no external assets.
# Conventions: world space is right-handed with +Y up; colours are linear RGB floats.

render:
  width: 960              # image width in pixels, integer 1..16384
  height: 540             # image height in pixels; width*height*samples must be <= 2**28
  samples: 4              # samples per pixel: one of 1, 4, 8, 16, 64
  shading: pixel          # sample: shade every sample (supersampling) | pixel: shade once per
                          # pixel and triangle and share it with its covered samples (MSAA)
  background: [0.02, 0.025, 0.035]   # linear RGB clear colour (one number = grey)
  output: render.png      # default output file, relative to the current directory
  color_space: srgb       # output transfer: srgb (encode for display) or linear (raw values)
  exposure: 0.0           # in stops: colour *= 2**exposure before the transfer
  cull: back              # none | back | front — back-face culling (front = counter-clockwise)
  interpolation: perspective   # perspective (correct) | affine (the course's shortcut)
  # coverage: fixed8      # edge functions: fixed8 / fixed4 (8 or 4 sub-pixel bits) | float (float32)
  # precision: float32    # shading arithmetic: float32 (Numba kernels) | float64 (NumPy reference)
  # tile_size: 64         # binning tile in pixels: 8, 16, 32, 64 or 128
  # threads: null         # worker threads, integer >= 1, or null = all cores

camera:
  type: perspective       # perspective | orthographic
  eye: [0.0, 2.2, 7.5]    # camera position (world)
  target: [0.0, 0.6, 0.0] # point looked at
  up: [0, 1, 0]           # approximate up direction (must not be parallel to target - eye)
  fov: 40                 # vertical field of view in degrees, 0 < fov < 180 (perspective only)
  height: 2.0             # vertical extent of the view in world units (orthographic only)
  near: 0.1               # near clipping plane distance, > 0
  far: 50                 # far clipping plane distance, > near

lights:
  ambient: 0.3            # ambient intensity Ia, scalar or RGB (>= 0); adds ka*Ia
  points:                 # point lights: any number (0 included); falloff is 1/r^2
    - position: [-4, 6, -2]      # world position: behind and left, so shadows fall towards us
      intensity: [70, 62, 52]    # warm key light, scalar or RGB (>= 0)
      shadow:                    # optional: this light casts shadows (a cube of six depth maps)
        resolution: 1024         # texels per side of each map, 16..8192
        bias: 0.5                # constant depth bias, in texels of the map
        slope_bias: 1.0          # + this many texels per unit of tan(angle to the light)
        pcf: 2                   # percentage-closer filter: 1 tap, 2 (bilinear 2x2), 3 or 5 (3x3, 5x5 taps)
    - position: [5, 3, 6]
      intensity: [10, 14, 24]    # cool fill light from the front (no shadow: fill lights rarely
                                 # need one; kept dim so the key light's shadows show)
    - position: [0, 5, -6]
      intensity: [12, 12, 12]    # rim light from behind
  # directional:          # lights at infinity: no falloff, the same direction everywhere
  #   - direction: [-1, -2, -1]  # the direction the light travels, any non-zero length
  #     irradiance: 1.5          # E on a surface facing the light, scalar or RGB
  #     shadow: {resolution: 2048}   # an orthographic map fitted to the scene's bounds
  # spots:                # cones: full inside inner_angle, smooth falloff to 0 at outer_angle
  #   - position: [0, 6, 3]
  #     direction: [0, -2, -1]   # the cone's axis
  #     intensity: 80            # on the axis; 1/r^2
  #     inner_angle: 20          # degrees (half-angles), inner <= outer <= 89
  #     outer_angle: 30
  #     shadow: {resolution: 1024, pcf: 5}   # a perspective map of the cone

textures:                 # named textures, referenced by name from materials
  ground_checker:
    type: checker         # image | checker | grid | noise (procedural types need no file)
    size: 512             # procedural resolution in texels: an integer or [width, height]
    scale: 16             # number of checks along each side
    colors: [[0.75, 0.75, 0.72], [0.08, 0.08, 0.09]]   # the two linear RGB colours
    filter: trilinear     # nearest | bilinear | trilinear (mip-mapped, best at grazing angles)
    wrap: repeat          # repeat | clamp | mirror
  box_grid:
    type: grid            # grid lines: colors[0] = background, colors[1] = lines
    size: 512
    scale: 4              # cells per side
    colors: [[0.15, 0.35, 0.8], [0.95, 0.95, 0.95]]
    line_width: 0.08      # line width as a fraction of a cell (grid only)
    filter: trilinear
    wrap: repeat
  # An image texture would look like:
  #   wood: {type: image, file: textures/wood.png, srgb: true, filter: trilinear, wrap: repeat}
  # `file` is resolved against this file's folder, then --assets folders, then RASTER_ASSETS.
  # `srgb: true` (default) decodes 8/16-bit sRGB-encoded colour images to linear.
  # Normal and height maps are linear data: a texture used by normal_map / bump / displacement is
  # read with srgb: false (an explicit srgb: true there is an error).  Procedural map textures:
  #   bricks: {type: bricks_normal, size: 1024, scale: 8, mortar: 0.1}   # tangent-space normal map
  #   ridges: {type: waves, size: 512, scale: 8, axis: u}     # height 0.5 + 0.5*sin(2*pi*scale*u)

materials:                # named materials, referenced by name from objects
  red_plastic:
    shader: blinn_phong   # normal | color | depth | blinn_phong
    color: [0.85, 0.22, 0.08]   # kd: RGB, "vertex" (mesh vertex colours) or a texture name/mapping
    ka: 0.05              # ambient coefficient, scalar or RGB
    ks: 0.6               # specular coefficient, scalar or RGB
    shininess: 80         # Blinn-Phong exponent p, >= 0
    # Optional surface detail (all need a mesh with UVs; see scenes/normal_map.yaml, bump.yaml,
    # displacement.yaml):
    # normal_map: {texture: bricks, space: tangent, strength: 1.0, flip_green: false}
    #                       # space tangent | object; strength >= 0 scales xy; flip_green for DirectX maps
    # bump: {texture: ridges, kh: 0.2, kn: 0.1}   # course slopes kh*kn*(h(u+1/w) - h(u)) ...
    #   or  {texture: ridges, height_scale: 0.02} # world units per unit of height (not with kh/kn)
    # displacement: {texture: ridges, scale: 0.05, midlevel: 0.0, mode: geometry, subdivisions: 3,
    #                budget_px: null}   # mode geometry (tessellate, move vertices) | shading;
    #                                   # subdivisions 0..7; budget_px > 0: adaptive, edges <= budget_px
    # tangent_frame: per_pixel          # per_pixel (re-orthonormalised per sample) | per_vertex
  gold:
    shader: blinn_phong
    color: [0.9, 0.62, 0.18]
    ka: 0.05
    ks: [0.9, 0.75, 0.45]
    shininess: 150
  ground:
    shader: blinn_phong
    color: ground_checker # the named texture above supplies kd
    ka: 0.05
    ks: 0.1
    shininess: 20
  blue_box:
    shader: blinn_phong
    color: box_grid
    ka: 0.05
    ks: 0.3
    shininess: 40

objects:                  # drawn in this order (on equal depth the earlier object wins)
  - name: ground
    primitive: {type: plane, size: 14, divisions: 1}   # XZ plane facing +Y; size or [sx, sz]
    material: ground
  - name: sphere
    primitive: {type: uv_sphere, radius: 1.0, segments: 96, rings: 48}
    transform:
      translate: [-0.6, 1.0, 0.0]   # world position
      rotate: [0, 0, 0]             # degrees about X, Y, Z; R = Rz*Ry*Rx (X applied first)
      scale: 1.0                    # uniform, or [sx, sy, sz]; model = T*R*S
    material: red_plastic
  - name: torus
    primitive: {type: torus, major: 0.8, minor: 0.28, segments: 96, rings: 48}
    transform:
      translate: [1.3, 0.75, 0.9]
      rotate: [62, 0, 25]
    material: gold
  - name: box
    primitive: {type: cube, size: 1.3}
    transform:
      translate: [2.9, 0.65, -1.6]
      rotate: [0, 35, 0]
    material: blue_box
  - name: cylinder
    primitive: {type: cylinder, radius: 0.45, height: 1.6, segments: 64}
    transform:
      translate: [-2.6, 0.8, -1.2]
    material:               # an inline material instead of a name
      shader: blinn_phong
      color:                # an inline texture instead of a name
        type: noise
        size: 256
        scale: 6
        colors: [[0.1, 0.45, 0.15], [0.6, 0.85, 0.3]]
        seed: 7             # noise only: lattice seed (deterministic)
        octaves: 4          # noise only: number of octaves
      ka: 0.05
      ks: 0.2
      shininess: 30
  # A mesh file instead of a primitive:
  #   - name: cow
  #     mesh: spot/spot_triangulated_good.obj   # OBJ/PLY/STL/OFF/GLB, resolved like texture files
  #     material: red_plastic                     # omitted material = the normal shader
