# glTF with its own materials under shader pbr: 4 x 4 spheres (scenes/pbr_spheres.glb, written
# by benchmarks.side_by_side.spheres(path, 4, 2)), metallic 0 -> 1 from the top row down,
# roughness 0 -> 1 from left to right, base colour (0.9, 0.5, 0.2); the object names no
# material, so the file's are used. A pbr floor, a shadowed sun and a warm point light.
render:
  width: 800
  height: 600
  samples: 4
  shading: pixel
camera:
  eye: [0, 1.2, 7.5]
  target: [0, -0.3, 0]
  fov: 45
lights:
  ambient: 0.05
  directional:
    - direction: [-1, -1.5, -2]
      irradiance: 3                 # lux-like: a white diffuse surface facing it shows 3/pi
      shadow: {resolution: 1024}
  points:
    - position: [3, 3, 4]
      intensity: [30, 24, 18]
objects:
  - name: spheres
    mesh: pbr_spheres.glb
  - name: floor
    primitive: {type: plane, size: 12}
    transform: {translate: [0, -2.2, -1]}
    material: {shader: pbr, color: 0.6, metallic: 0, roughness: 0.8}
