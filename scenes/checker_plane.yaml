# A checkerboard plane seen at a grazing angle: the classic texture-filtering stress test.
# With filter: trilinear the distant checks fade to grey instead of shimmering (aliasing).
# Try:  --set textures.checks.filter=nearest   or   =bilinear   to compare.
render:
  width: 960
  height: 540
  samples: 1               # keep 1 so the difference comes from texture filtering, not MSAA
  background: [0.45, 0.6, 0.85]   # sky blue (linear)
camera:
  eye: [0, 0.6, 6]         # low above the plane: the view grazes the surface
  target: [0, 0.0, -10]
  fov: 50
  near: 0.1
  far: 200
textures:
  checks:
    type: checker
    size: 2048
    scale: 200             # 200 × 200 checks over the whole plane
    colors: [[0.9, 0.9, 0.9], [0.05, 0.05, 0.05]]
    filter: trilinear
    wrap: repeat
objects:
  - name: plane
    primitive: {type: plane, size: 200}
    material:
      shader: color        # unlit: colour = kd (here the texture), no lights needed
      color: checks
