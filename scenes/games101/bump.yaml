# GAMES101 assignment 3 set-up (bump shader): Spot the cow, 700×700, as in the course's main.cpp.
# The course's bump_fragment_shader perturbs the normal with hmap.jpg's heights and returns that
# normal as the colour (result_color = normal; ×255): so this scene uses the normal shader on the
# bumped normal (raster encodes it as (n + 1)/2, like normal_fragment_shader; the course writes
# n·255 saturated, so its negative components are black - see README.md here).
# Needs the Spot assets: run with --assets <folder containing spot/> or set RASTER_ASSETS.
# See README.md here for what differs from the course (heights, tangent frame, encoding).
render:
  width: 700
  height: 700
  samples: 1               # the course takes one sample per pixel
  background: [0, 0, 0]
  color_space: linear      # the course writes shaded values straight to 8 bits (no sRGB encode)
  cull: none
camera:
  type: perspective
  eye: [0, 0, 10]          # eye_pos = (0, 0, 10)
  target: [0, 0, 0]
  up: [0, 1, 0]
  fov: 45                  # get_projection_matrix(45, 1, 0.1, 50)
  near: 0.1
  far: 50
textures:
  hmap:
    type: image
    file: spot/hmap.jpg
    srgb: false            # height maps are linear data (the course reads the 8-bit values as they are)
    filter: nearest        # the course's getColor reads the nearest texel
    wrap: clamp
materials:
  spot:
    shader: normal         # the course returns the bumped normal as the colour
    bump:                  # bump_fragment_shader
      texture: hmap        # height h = Rec. 709 luminance of hmap.jpg in [0, 1]
      # The course's slopes: dU = kh*kn*(h(u+1/w, v) - h(u, v)), dV likewise, with kh = 0.2, kn = 0.1
      # on its heights |RGB| (0..255*sqrt(3)). hmap.jpg is a colour image (mean RGB 127, 127, 213),
      # so kn is fitted to its per-texel forward differences: least squares over both axes gives
      # kn = 35.54 (correlation 0.959; per axis u 39.98, v 33.57), and with kn 35.5 our rms slopes
      # are 0.86x (u) and 1.02x (v) the course's (the grey-map value 0.1*255*sqrt(3) = 44.17 would
      # give 1.07x and 1.27x). Reproduce: python tests/test_games101_kn.py <assets folder>.
      kh: 0.2
      kn: 35.5
objects:
  - name: spot
    mesh: spot/spot_triangulated_good.obj
    transform:
      rotate: [0, 140, 0]  # get_model_matrix(140): R_y(140°)·S(2.5), no translation
      scale: 2.5
    material: spot
