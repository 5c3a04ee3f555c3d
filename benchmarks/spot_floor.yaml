# Spot the cow on a floor under one directional and one point light, both with 2048² shadow maps:
# the shadowed workload of `raster bench` (section shadows) and the scene of the shadow knobs in
# `raster accuracy benchmarks/spot_floor.yaml --knob shadow_resolution,shadow_pcf,shadow_bias`.
# Not a shipped scene (scenes/ holds those: goldens, gallery); needs the Spot assets (RASTER_ASSETS).
render:
  width: 700
  height: 700
  samples: 1
  background: [0, 0, 0]
camera:
  eye: [0, 3, 9]
  target: [0, -0.4, 0]
  fov: 45
  near: 0.1
  far: 50
lights:
  ambient: 0.15
  directional:
    - direction: [-0.6, -1, -0.35]     # a sun from the upper right, in front
      irradiance: 0.8
      shadow: {resolution: 2048}
  points:
    - position: [-3.5, 5, 4]
      intensity: 45
      shadow: {resolution: 2048}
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
    ks: 0.05
    shininess: 10
objects:
  - name: floor
    primitive: {type: plane, size: 12, divisions: 1}
    transform: {translate: [0, -1.842, 0]}
    material: floor
  - name: spot
    mesh: spot/spot_triangulated_good.obj
    transform: {rotate: [0, 140, 0], scale: 2.5}
    material: spot
