# Displacement mapping: a sphere tessellated 4 levels and its vertices moved along the normal by
# a `waves` height field, so the silhouette itself is bumpy (bump mapping would keep it round).
# No external assets.
# Try:  --set materials.wavy.displacement.mode=shading        (course approximation: shading only,
#                                                               round silhouette)
#       --set materials.wavy.displacement.budget_px=4         (adaptive: edges <= 4 px on screen)
render:
  width: 720
  height: 720
  samples: 4
  background: [0.02, 0.02, 0.03]
camera:
  eye: [0, 0.6, 4.8]
  target: [0, 0, 0]
  fov: 40
lights:
  ambient: 0.3
  points:
    - position: [-4, 4, 4]
      intensity: 50
    - position: [4, 1, -3]          # rim light from behind: outlines the bumpy silhouette
      intensity: [14, 18, 28]
textures:
  ridges:
    type: waves                    # h = 0.5 + 0.5*sin(2*pi*scale*u), in [0, 1]
    size: 1024
    scale: 12                      # 12 ridges around the sphere (u runs around it)
    axis: u
    wrap: repeat
materials:
  wavy:
    shader: blinn_phong
    color: [0.3, 0.55, 0.75]
    ka: 0.05
    ks: 0.5
    shininess: 80
    displacement:
      texture: ridges
      scale: 0.12                  # world units per unit of height (may be negative)
      midlevel: 0.5                # heights above 0.5 push out, below pull in
      mode: geometry               # geometry (tessellate + move vertices) | shading
      subdivisions: 4              # uniform levels 0..7 (each level: 4x the triangles)
      budget_px: null              # > 0: adaptive tessellation; subdivisions is then the maximum
objects:
  - name: sphere
    primitive: {type: uv_sphere, radius: 1.2, segments: 32, rings: 16}   # 1 024 triangles x 4^4
    material: wavy
