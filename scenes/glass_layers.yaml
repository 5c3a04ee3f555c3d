# Many layers of glass: 16 coloured panes of opacity 0.2-0.5 stacked and fanned in front of a
# sphere, up to 16 transparent layers in a pixel (the transparency knob's scene in raster accuracy
# and raster bench). Panes alternate between two materials per colour, submitted back to front and
# front to back in turn, so the submission order is no help to an order-dependent method.
render:
  width: 480
  height: 270
  samples: 4
  background: [0.05, 0.05, 0.08]
camera:
  eye: [0, 0.6, 6]
  target: [0, 0.4, 0]
  fov: 40
lights:
  ambient: 0.2
  points:
    - position: [-3, 4, 5]
      intensity: 40
materials:
  ball:
    shader: blinn_phong
    color: [0.9, 0.9, 0.85]
    ks: 0.5
    shininess: 60
  glass0a:
    shader: blinn_phong
    color: [0.9, 0.2, 0.2]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass0b:
    shader: blinn_phong
    color: [0.9, 0.2, 0.2]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass1a:
    shader: blinn_phong
    color: [0.2, 0.9, 0.2]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass1b:
    shader: blinn_phong
    color: [0.2, 0.9, 0.2]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass2a:
    shader: blinn_phong
    color: [0.2, 0.3, 0.9]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass2b:
    shader: blinn_phong
    color: [0.2, 0.3, 0.9]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass3a:
    shader: blinn_phong
    color: [0.9, 0.8, 0.2]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass3b:
    shader: blinn_phong
    color: [0.9, 0.8, 0.2]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass4a:
    shader: blinn_phong
    color: [0.8, 0.2, 0.9]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass4b:
    shader: blinn_phong
    color: [0.8, 0.2, 0.9]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass5a:
    shader: blinn_phong
    color: [0.2, 0.9, 0.9]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass5b:
    shader: blinn_phong
    color: [0.2, 0.9, 0.9]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass6a:
    shader: blinn_phong
    color: [0.9, 0.5, 0.1]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass6b:
    shader: blinn_phong
    color: [0.9, 0.5, 0.1]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
  glass7a:
    shader: blinn_phong
    color: [0.6, 0.6, 0.6]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.2
  glass7b:
    shader: blinn_phong
    color: [0.6, 0.6, 0.6]
    ks: 0.6
    shininess: 120
    alpha_mode: blend
    opacity: 0.45
objects:
  - name: ball
    primitive: {type: uv_sphere, radius: 0.9}
    transform: {translate: [0, 0.4, -2.5]}
    material: ball
  - name: pane0
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-1.20, 0.4, 1.50], rotate: [90, -40, 0]}
    material: glass0a
  - name: pane2
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-0.50, 0.4, 1.10], rotate: [90, -30, 0]}
    material: glass2a
  - name: pane4
    primitive: {type: plane, size: 2.2}
    transform: {translate: [0.20, 0.4, 0.70], rotate: [90, -20, 0]}
    material: glass4a
  - name: pane6
    primitive: {type: plane, size: 2.2}
    transform: {translate: [0.90, 0.4, 0.30], rotate: [90, -10, 0]}
    material: glass6a
  - name: pane8
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-1.20, 0.4, -0.10], rotate: [90, 0, 0]}
    material: glass0b
  - name: pane10
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-0.50, 0.4, -0.50], rotate: [90, 10, 0]}
    material: glass2b
  - name: pane12
    primitive: {type: plane, size: 2.2}
    transform: {translate: [0.20, 0.4, -0.90], rotate: [90, 20, 0]}
    material: glass4b
  - name: pane14
    primitive: {type: plane, size: 2.2}
    transform: {translate: [0.90, 0.4, -1.30], rotate: [90, 30, 0]}
    material: glass6b
  - name: pane15
    primitive: {type: plane, size: 2.2}
    transform: {translate: [1.25, 0.4, -1.50], rotate: [90, 35, 0]}
    material: glass7b
  - name: pane13
    primitive: {type: plane, size: 2.2}
    transform: {translate: [0.55, 0.4, -1.10], rotate: [90, 25, 0]}
    material: glass5b
  - name: pane11
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-0.15, 0.4, -0.70], rotate: [90, 15, 0]}
    material: glass3b
  - name: pane9
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-0.85, 0.4, -0.30], rotate: [90, 5, 0]}
    material: glass1b
  - name: pane7
    primitive: {type: plane, size: 2.2}
    transform: {translate: [1.25, 0.4, 0.10], rotate: [90, -5, 0]}
    material: glass7a
  - name: pane5
    primitive: {type: plane, size: 2.2}
    transform: {translate: [0.55, 0.4, 0.50], rotate: [90, -15, 0]}
    material: glass5a
  - name: pane3
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-0.15, 0.4, 0.90], rotate: [90, -25, 0]}
    material: glass3a
  - name: pane1
    primitive: {type: plane, size: 2.2}
    transform: {translate: [-0.85, 0.4, 1.30], rotate: [90, -35, 0]}
    material: glass1a
