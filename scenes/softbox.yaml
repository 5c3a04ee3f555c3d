# Spot the cow on a floor under a softbox: one large rectangle area light low above her and a
# small one-sided fill at the side (lights.areas; diffuse: the exact horizon-clipped polygon
# integral, specular: linearly transformed cosines). Unshadowed; a soft shadow: --set
# 'lights.areas[0].shadow={maps: 4}'.
# Needs the Spot assets (RASTER_ASSETS). Compare with a point light at the softbox's centre:
#   --set 'lights.areas=[]' --set 'lights.points=[{position: [0, 2.2, 0.6], intensity: 10.8}]'
render:
  width: 700
  height: 700
  samples: 4
  shading: pixel
  background: [0.02, 0.02, 0.025]
camera:
  eye: [0, 3, 9]
  target: [0, -0.4, 0]
  fov: 45
  near: 0.1
  far: 50
lights:
  ambient: 0.05
  areas:
    - position: [0, 2.2, 0.6]       # the softbox: 3 × 2, 0.3 above the cow's back, facing down
      normal: [0, -1, 0]
      size: [3, 2]
      up: [0, 0, -1]
      radiance: 1.8
    - position: [-4, 0.2, 2]        # a tall fill panel on the left, facing the cow
      normal: [1, 0, -0.3]
      size: [1, 3]
      radiance: 0.35
textures:
  spot:
    type: image
    file: spot/spot_texture.png
    filter: bilinear
    wrap: clamp
materials:
  spot:
    shader: blinn_phong
    color: spot
    ka: 0.2
    ks: 0.4
    shininess: 60
  floor:
    shader: blinn_phong
    color: 0.55
    ka: 0.2
    ks: 0.2
    shininess: 40
objects:
  - name: floor
    primitive: {type: plane, size: 12, divisions: 1}
    transform: {translate: [0, -1.842, 0]}
    material: floor
  - name: spot
    mesh: spot/spot_triangulated_good.obj
    transform: {rotate: [0, 140, 0], scale: 2.5}
    material: spot
