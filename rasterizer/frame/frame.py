"""The Frame a render returns: the linear image, the optional 8-bit image, visibility buffer and
AOVs, the statistics, and the 8-bit picture on demand (to_uint8, Jupyter's _repr_png_)."""
import numpy as np

from rasterizer.tiles.visibility import zkey_to_depth


class Frame:
    """One rendered frame, plain NumPy arrays.

    color: (H, W, 3) float32 linear radiance (before exposure/transfer); of a frame rendered
           for 8-bit output only (Renderer.render(encode8=True, linear=False)) it is rendered
           on first access, by the same renderer with the same camera and transforms.
    image8: (H, W, 3) uint8 with the scene's exposure and transfer, when asked for
            (Renderer.render(encode8=True)), else None.
    visibility: the per-sample visibility buffer, when asked for (render(visibility=True), any
            AOV, render.precision float64), else None.
    depth: (H, W) float32 view-space distance of each pixel's nearest sample, 0 where empty
           (computed on first access; needs the visibility buffer: render with
           visibility=True or aovs=("depth",), which also gives frame.aovs["depth"]).
    aovs: name -> array; stats: counters, per-stage timings (seconds), effects, kernels used.
    to_uint8(): the 8-bit picture; save(path): an image file (PNG/JPEG/TIFF 8-bit, .npy/.exr
    float32 linear); in Jupyter a frame displays itself (_repr_png_).
    The arrays are the caller's: a later frame of the same Renderer never overwrites a frame
    that is still referenced, unless it was rendered with reuse=True (Renderer.render).
    """

    def __init__(self, color, aovs, stats, visibility=None, camera=None, image8=None,
                 transfer=("srgb", 0.0)):
        self._color = color
        self._color_fn = None              # makes the linear image of an 8-bit-only frame
        self.aovs = aovs
        self.stats = stats
        self.visibility = visibility
        self.camera = camera
        self.image8 = image8
        self.transfer = transfer           # (render.color_space, render.exposure)
        self._depth = None

    @property
    def color(self):
        if self._color is None and self._color_fn is not None:
            fn, self._color_fn = self._color_fn, None
            self._color = fn()
        return self._color

    @color.setter
    def color(self, value):
        self._color = value
        self._color_fn = None

    def color_source(self, fn):
        """fn() -> the linear image, called on the first read of color when the frame has
        none (an 8-bit-only frame)."""
        if self._color is None:
            self._color_fn = fn

    def to_uint8(self) -> np.ndarray:
        """(H, W, 3) uint8 with the scene's exposure and colour space: the pixels of the PNG
        `raster render` writes (Frame.image8 when the frame encoded it, else encoded now)."""
        if self.image8 is not None:
            return self.image8
        from rasterizer.frame.output import encode8
        return encode8(self.color, self.transfer[0], self.transfer[1])

    def save(self, path):
        """Write the frame to `path` (format from the extension: .png/.jpg/.tif 8-bit with the
        scene's exposure and colour space, .npy/.exr float32 linear), atomically, as `raster
        render -o` does. Returns the path."""
        from rasterizer.frame.output import write_image
        return write_image(path, self)

    def __repr__(self) -> str:
        h, w = (self.image8 if self._color is None else self._color).shape[:2]
        st = self.stats or {}
        parts = [f"{w}x{h}"]
        if st.get("samples_covered") is not None:
            parts.append(f"{st['samples_per_pixel']} spp" if "samples_per_pixel" in st else "")
            parts.append(f"{st['samples_covered']:,} samples covered")
        t = (st.get("timings") or {}).get("frame")
        if t is not None:
            parts.append(f"frame {t * 1e3:.1f} ms")
        if st.get("jit_compile_s"):
            parts.append(f"JIT compile {st['jit_compile_s']:.2f} s")
        parts.append("aovs: " + (", ".join(self.aovs) if self.aovs else "none"))
        parts.append("visibility kept" if self.visibility is not None else "no visibility buffer")
        return f"<Frame {', '.join(p for p in parts if p)}>"

    def _repr_png_(self) -> bytes:
        """PNG bytes of to_uint8(): a Frame shows itself inline in Jupyter."""
        import io

        from PIL import Image
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(self.to_uint8())).save(buf, format="PNG")
        return buf.getvalue()

    @property
    def depth(self):
        if self._depth is None:
            v = self.visibility
            if v is None:
                from rasterizer.core.errors import RenderError
                raise RenderError("Frame.depth needs the visibility buffer, which this frame did "
                                  "not keep: render with visibility=True (rz.render(scene, "
                                  "visibility=True)) or aovs=('depth',) and read "
                                  "frame.aovs['depth']")
            zk = v.zkey.min(axis=2)
            self._depth = zkey_to_depth(zk, self.camera).astype(np.float32)
        return self._depth
