# A paved road running to the horizon, seen from low above it: filter: anisotropic keeps the
# distant joints sharp along the road where trilinear (compare scenes/checker_plane.yaml) blurs
# them to grey. Try:  --set textures.paving.filter=trilinear   or   textures.paving.max_anisotropy=4
render:
  width: 960
  height: 540
  samples: 1               # 1 spp: the difference comes from texture filtering, not MSAA
  background: [0.55, 0.7, 0.9]
camera:
  eye: [0, 0.5, 28]        # low over one end: footprints of 30:1 and more towards the far end
  target: [0, 0.1, 10]
  fov: 45
  near: 0.1
  far: 200
textures:
  paving:
    type: grid
    size: 2048
    scale: 60
    line_width: 0.08
    colors: [[0.32, 0.3, 0.28], [0.85, 0.82, 0.7]]
    filter: anisotropic
    max_anisotropy: 16
    wrap: repeat
objects:
  - name: road
    primitive: {type: plane, size: 60}
    material:
      shader: color
      color: paving
