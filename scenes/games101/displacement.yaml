# GAMES101 assignment 3 set-up (displacement shader): Spot the cow, 700×700, as in the course's
# main.cpp, with displacement_fragment_shader's texture-free Blinn-Phong (kd = (148, 121, 92)/255) and
# hmap.jpg heights; here the mesh is really tessellated and displaced.
# Needs the Spot assets: run with --assets <folder containing spot/> or set RASTER_ASSETS.
# See README.md here for what differs from the course (heights, tangent frame, real displacement).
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
    displacement:          # displacement_fragment_shader, done as real geometry
      texture: hmap        # height = luminance of hmap.jpg in [0, 1]
      # world units per unit of height, chosen so the surface slopes match bump.yaml's: the course
      # bends the displacement normal by the same kh*kn slopes as its bump shader, i.e. 0.2*35.5 per
      # texel of height difference; a texel of hmap.jpg (800 px) spans ~10.2/800 world units on
      # Spot (median |dP/du| 9.35, |dP/dv| 11.04), so scale = 7.1*10.2/800 = 0.09
      scale: 0.09
      midlevel: 0          # like the course: heights only push outwards
      mode: geometry       # tessellate and move the vertices (the course only moves the shading point:
                           #   --set materials.spot.displacement.mode=shading is that approximation)
      subdivisions: 3      # 5856 -> 374 784 triangles (vertices ~1.3 texels apart)
objects:
  - name: spot
    mesh: spot/spot_triangulated_good.obj
    transform:
      rotate: [0, 140, 0]  # get_model_matrix(140): R_y(140°)·S(2.5), no translation
      scale: 2.5
    material: spot
