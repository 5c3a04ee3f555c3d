# Normal mapping: a brick wall floor and a brick sphere, both flat geometry shaded with the
# procedural `bricks_normal` map (bevelled brick edges, mortar grooves).  Two lights at low angles
# make the bevels catch the light.  No external assets.
# Try:  --set materials.bricks.normal_map.strength=0          (map off: flat shading)
#       --set materials.bricks.normal_map.strength=2          (exaggerated)
#       --set materials.bricks.tangent_frame=per_vertex       (accuracy knob: frame not re-orthonormalised)
render:
  width: 960
  height: 540
  samples: 4
  background: [0.02, 0.02, 0.03]
camera:
  eye: [0, 2.6, 6.5]
  target: [0, 0.7, 0]
  fov: 40
lights:
  ambient: 0.3
  points:
    - position: [-5, 3, 3]         # warm key light, low on the left: lights the left-facing bevels
      intensity: [45, 38, 30]
      shadow: {resolution: 1024}   # the ball's shadow on the floor (slope bias from the
                                   # geometric normal, so the bricks' bevels cause no acne)
    - position: [5, 2, -1]         # cool fill from the right and behind
      intensity: [12, 16, 26]
textures:
  bricks_n:
    type: bricks_normal            # generated tangent-space normal map (rgb = n*0.5 + 0.5, linear)
    size: 1024
    scale: 8                       # bricks across u (2*scale rows along v; bricks are 2:1)
    mortar: 0.1                    # mortar joint width, fraction of a brick's height (bevel = same)
    filter: trilinear
    wrap: repeat
  brick_colour:
    type: noise
    size: 256
    scale: 12
    colors: [[0.35, 0.09, 0.05], [0.6, 0.2, 0.1]]
materials:
  bricks:
    shader: blinn_phong
    color: brick_colour
    ka: 0.05
    ks: 0.25
    shininess: 40
    normal_map:
      texture: bricks_n
      space: tangent               # tangent (default) | object
      strength: 1.0                # scales the decoded x, y (>= 0)
      flip_green: false            # bricks_normal is OpenGL-style (+y = +v)
    tangent_frame: per_pixel       # per_pixel (default) | per_vertex
objects:
  - name: floor
    primitive: {type: plane, size: 8, divisions: 1}
    material: bricks
  - name: ball
    primitive: {type: uv_sphere, radius: 1.0, segments: 96, rings: 48}
    transform:
      translate: [0, 1.0, 0]
      rotate: [0, 30, 0]
    material: bricks
