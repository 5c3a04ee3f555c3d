# GAMES101 assignment 3 set-up (bump shader): Spot the cow, 700×700, as in the course's main.cpp,
# with bump_fragment_shader's texture-free Blinn-Phong (kd = (148, 121, 92)/255) and hmap.jpg heights.
# Needs the Spot assets: run with --assets <folder containing spot/> or set RASTER_ASSETS.
# See README.md here for what differs from the course (heights, tangent frame).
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
lights:
  # The course adds ka*Ia once per light inside its light loop; with Ia = 10 and two lights that is
  # ka*20 in total, so ambient 20 (with ka = 0.005) matches its images.
  ambient: 20
  points:
    # The course gives (20, 20, 20) and (-20, 20, 0) in view space; with the view a pure translation
    # by -eye, these are (20, 20, 30) and (-20, 20, 10) in world space.
    - position: [20, 20, 30]
      intensity: 500
    - position: [-20, 20, 10]
      intensity: 500
textures:
  hmap:
    type: image
    file: spot/hmap.jpg
    srgb: false            # height maps are linear data (the course reads the 8-bit values as they are)
    filter: bilinear       # smooth height differences (the course's getColor is nearest)
    wrap: clamp
materials:
  spot:
    shader: blinn_phong
    color: [0.5803921568627451, 0.4745098039215686, 0.3607843137254902]   # kd = (148, 121, 92) / 255
    ka: 0.005
    ks: 0.7937
    shininess: 150         # p = 150
    bump:                  # bump_fragment_shader
      texture: hmap        # height h = luminance of hmap.jpg in [0, 1]
      # The course's slopes: dU = kh*kn*(h(u+1/w, v) - h(u, v)), dV likewise, with kh = 0.2, kn = 0.1
      # but its h is the norm of the 8-bit RGB colour (0..255*sqrt(3), i.e. 255*sqrt(3) times our
      # luminance for a grey pixel).  kn = 0.1*255*sqrt(3) = 44.17 gives the course's slopes on our
      # [0, 1] heights; with kn: 0.1 the bumps are ~440x weaker and practically invisible.
      kh: 0.2
      kn: 44.17
objects:
  - name: spot
    mesh: spot/spot_triangulated_good.obj
    transform:
      rotate: [0, 140, 0]  # get_model_matrix(140): R_y(140°)·S(2.5), no translation
      scale: 2.5
    material: spot
