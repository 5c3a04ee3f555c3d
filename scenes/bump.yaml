# Bump mapping: a smooth sphere shaded as if its surface were rough, from a procedural noise
# height map.  The geometry (and so the silhouette) stays a perfect sphere; compare with
# displacement.yaml, which moves the vertices.  No external assets.
# Try:  --set materials.rough.bump.height_scale=0.3             (taller bumps)
#       --set materials.rough.bump={texture: bumps}
#             (the course's form with the defaults kh 0.2, kn 44.17: slope = kh*kn per unit of
#              height difference between neighbouring texels, so it depends on the texture
#              resolution; mean normal deviation 3.9 deg here against 5.4 deg with height_scale
#              0.12, and 0.009 deg - invisible - with the course's literal kn 0.1)
render:
  width: 720
  height: 720
  samples: 4
  background: [0.02, 0.02, 0.03]
camera:
  eye: [0, 0.8, 4.5]
  target: [0, 0, 0]
  fov: 40
lights:
  ambient: 0.3
  points:
    - position: [-4, 4, 4]
      intensity: 50
    - position: [5, -1, 2]
      intensity: [8, 10, 16]
textures:
  bumps:
    type: noise                    # heights: the luminance of the noise (black = 0, white = 1)
    size: 512
    scale: 16
    seed: 3
    octaves: 4
    filter: trilinear
    wrap: repeat
materials:
  rough:
    shader: blinn_phong
    color: [0.7, 0.55, 0.35]
    ka: 0.05
    ks: 0.5
    shininess: 60
    bump:
      texture: bumps               # linear data (procedural textures always are)
      height_scale: 0.12           # world units per unit of height: physically scaled slopes
                                   # (instead of the course's kh, kn; give one or the other)
objects:
  - name: sphere
    primitive: {type: uv_sphere, radius: 1.3, segments: 128, rings: 64}
    material: rough
