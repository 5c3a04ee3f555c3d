# Transparency: three glass panes (alpha_mode blend) in front of a sphere, two of them crossing
# each other, composited exactly per sample whatever their order in this file; a sheet of leaves
# cut out of a procedural RGBA texture (alpha_mode mask, MSAA-smoothed edges); a glass sphere
# whose back shows through its front.
render:
  width: 960
  height: 540
  samples: 4
  background: [0.02, 0.02, 0.03]
camera:
  eye: [0, 2.2, 7.5]
  target: [0, 1, 0]
  fov: 40
lights:
  ambient: 0.15
  points:
    - position: [-3, 5, 4]
      intensity: 40
    - position: [4, 3, 3]
      intensity: [12, 10, 8]
textures:
  leaves:
    type: leaf
    size: 512
    scale: 3
    filter: trilinear
materials:
  matte:
    shader: blinn_phong
    color: {type: checker, size: 256, scale: 8, colors: [[0.7, 0.7, 0.7], [0.35, 0.35, 0.35]]}
    ks: 0.05
    shininess: 10
  red:
    shader: blinn_phong
    color: [0.8, 0.15, 0.1]
    ks: 0.6
    shininess: 80
  blue_glass:
    shader: blinn_phong
    color: [0.2, 0.4, 0.9]
    ks: 0.8
    shininess: 200
    alpha_mode: blend
    opacity: 0.35
  amber_glass:
    shader: blinn_phong
    color: [0.95, 0.6, 0.1]
    ks: 0.8
    shininess: 200
    alpha_mode: blend
    opacity: 0.45
  clear_glass:
    shader: blinn_phong
    color: [0.9, 0.95, 1.0]
    ks: 0.9
    shininess: 300
    alpha_mode: blend
    opacity: 0.2
  leaf:
    shader: blinn_phong
    color: leaves
    ks: 0.1
    shininess: 20
    alpha_mode: mask
    alpha_cutoff: 0.5
objects:
  - name: floor
    primitive: {type: plane, size: 12, divisions: 4}
    material: matte
  - name: ball
    primitive: {type: uv_sphere, radius: 0.8}
    transform: {translate: [0.3, 0.8, -1.2]}
    material: red
  - name: blue pane
    primitive: {type: plane, size: 2}
    transform: {translate: [-0.25, 1.0, 0.6], rotate: [90, 30, 0]}
    material: blue_glass
  - name: amber pane
    primitive: {type: plane, size: 2}
    transform: {translate: [0.25, 1.0, 0.6], rotate: [90, -30, 0]}
    material: amber_glass
  - name: clear pane
    primitive: {type: plane, size: 2.4}
    transform: {translate: [0.0, 1.2, 1.6], rotate: [90, 0, 0]}
    material: clear_glass
  - name: leaves
    primitive: {type: plane, size: 2}
    transform: {translate: [-2.4, 1.0, -0.5], rotate: [90, 35, 0]}
    material: leaf
  - name: glass ball
    primitive: {type: uv_sphere, radius: 0.5}
    transform: {translate: [2.2, 0.5, 0.2]}
    material: blue_glass
