# GAMES101 assignment 3 set-up (normal shader): Spot the cow, 700×700, as in the course's main.cpp.
# Needs the Spot assets: run with --assets <folder containing spot/> or set RASTER_ASSETS.
# See README.md here for the course quirks that are deliberately NOT reproduced.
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
materials:
  normals:
    shader: normal         # colour = (n + 1) / 2, like normal_fragment_shader
objects:
  - name: spot
    mesh: spot/spot_triangulated_good.obj
    transform:
      rotate: [0, 140, 0]  # get_model_matrix(140): R_y(140°)·S(2.5), no translation
      scale: 2.5
    material: normals
