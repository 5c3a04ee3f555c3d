# A lit UV sphere with a grid texture: shows the UV mapping (u around, v from bottom to top),
# the seam at -Z (turned towards the camera by the Y rotation) and the poles.
# To use an image instead:  color: {type: image, file: spot/spot_texture.png}
# (found through --assets DIR or RASTER_ASSETS).
render:
  width: 720
  height: 720
  samples: 4
camera:
  eye: [0, 1.2, 4.5]
  target: [0, 0, 0]
  fov: 45
lights:
  ambient: 0.5
  points:
    - position: [4, 5, 5]
      intensity: 60          # falls off as 1/r^2
textures:
  grid:
    type: grid
    size: 1024
    scale: 16                # 16 × 16 cells over u, v in [0, 1]
    colors: [[0.95, 0.8, 0.3], [0.1, 0.1, 0.3]]
    line_width: 0.1
    filter: trilinear
    wrap: repeat
materials:
  globe:
    shader: blinn_phong
    color: grid
    ka: 0.05
    ks: 0.4
    shininess: 60
objects:
  - name: globe
    primitive: {type: uv_sphere, radius: 1.3, segments: 128, rings: 64}
    transform:
      rotate: [20, 160, 0]   # tilt, then turn the seam (at -Z) towards the viewer
    material: globe
