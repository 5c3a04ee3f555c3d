# Normal shader on every primitive: colour = (n + 1) / 2 of the interpolated world-space normal.
# Useful to check geometry, winding and normals at a glance. No lights or textures needed.
render:
  width: 800
  height: 450
  samples: 4
  color_space: linear      # show the encoded normals as they are (no sRGB transfer)
  cull: back               # all primitives are closed or one-sided with CCW outward faces
camera:
  eye: [0, 3.5, 9]
  target: [0, 0.3, 0]
  fov: 40
materials:
  n: {shader: normal}
objects:
  - name: uv_sphere
    primitive: {type: uv_sphere, radius: 0.9, segments: 48, rings: 24}
    transform: {translate: [-3.0, 0.9, 0]}
    material: n
  - name: icosphere
    primitive: {type: icosphere, radius: 0.9, subdivisions: 2}   # flat-ish facets at low subdivision
    transform: {translate: [-1.0, 0.9, 0]}
    material: n
  - name: cube
    primitive: {type: cube, size: 1.4}     # flat normals: one colour per face
    transform: {translate: [1.0, 0.7, 0], rotate: [0, 30, 0]}
    material: n
  - name: torus
    primitive: {type: torus, major: 0.7, minor: 0.25}
    transform: {translate: [3.0, 0.9, 0], rotate: [70, 0, 0]}
    material: n
  - name: cylinder
    primitive: {type: cylinder, radius: 0.5, height: 1.2}
    transform: {translate: [0, 0.6, -2.5]}
    material: n
  - name: floor
    primitive: {type: plane, size: [10, 6]}
    material: n                             # faces +Y, so it shows the up colour (0.5, 1, 0.5)
