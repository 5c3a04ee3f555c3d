# All three light types on white objects, each casting its own shadow: where one light is
# blocked the others' colours show (red and green point lights, a blue spot, a dim white sun).
render:
  width: 960
  height: 540
  samples: 4
  background: [0, 0, 0]
camera:
  eye: [0, 4, 9]
  target: [0, 0.8, 0]
  fov: 40
lights:
  ambient: 0.2
  points:
    - position: [-4, 3, 2]
      intensity: [40, 2, 2]      # red
      shadow: {resolution: 1024}
    - position: [4, 3, 2]
      intensity: [2, 40, 2]      # green
      shadow: {resolution: 1024}
  spots:
    - position: [0, 5, -3]
      direction: [0, -5, 3]      # down and forward, onto the middle of the floor
      intensity: [4, 4, 90]      # blue
      inner_angle: 25
      outer_angle: 40
      shadow: {resolution: 1024, pcf: 5}
  directional:
    - direction: [-0.3, -1, -0.6]
      irradiance: 0.25           # dim white from above and in front
      shadow: {resolution: 2048}
materials:
  white:
    shader: blinn_phong
    color: [0.8, 0.8, 0.8]
    ka: 0.1
    ks: 0.6
    shininess: 100
  matte:
    shader: blinn_phong
    color: 0.7
    ka: 0.1
    ks: 0.05
    shininess: 10
objects:
  - name: floor
    primitive: {type: plane, size: 16, divisions: 8}
    material: matte
  - name: sphere
    primitive: {type: uv_sphere, radius: 1}
    transform: {translate: [-1.6, 1, 0]}
    material: white
  - name: torus
    primitive: {type: torus, major: 0.8, minor: 0.3}
    transform: {translate: [1.6, 0.8, 0], rotate: [90, 0, 0]}
    material: white
  - name: pillar
    primitive: {type: cylinder, radius: 0.35, height: 2.4}
    transform: {translate: [0, 1.2, -1.2]}
    material: white
