"""Float64 NumPy shading: the slow, obviously-correct twin of interpolate.py + shade.py.

It recomputes every visible sample from scratch in float64 (perspective-correct barycentrics from
the original clip-space triangle, attributes, uv derivatives, normal/bump maps, Blinn-Phong with
`textures.sample_reference`). The renderer uses it for `render.precision: float64` (the accuracy
reference of the shading-arithmetic knob) and the tests use it as the oracle of the fast kernels.
"""
import numpy as np

from rasterizer.core.limits import (DERIVATIVE_FILTERS, MIP_FILTERS, LX_AREA_MAPS, LX_AX, LX_AZ, LX_BIAS, LX_BX,
                                    LX_BZ, LX_DX, LX_DZ, LX_PCF, LX_PX, LX_PZ, LX_SHADOW, LX_SLOPE,
                                    LX_TYPE, MAX_SLOPE_TAN, SM_DEPTH, SM_OFFSET, SM_RES, SM_TEXEL_A,
                                    SM_TEXEL_B, SUBPIXEL)
from rasterizer.core.sample_patterns import sample_offsets
from rasterizer.prepare.area_lights import area_terms
from rasterizer.scene.lights import LIGHT_POINT, LIGHT_SPOT
from rasterizer.assets.textures import build_mips, luminance, sample_reference


def _unit(v):
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-300)


def _duff(n):
    """Orthonormal tangent around unit n (Duff et al. 2017)."""
    s = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (s + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    return np.stack([1 + s * n[:, 0] ** 2 * a, s * b, -s * n[:, 0]], axis=1)


def barycentrics(clip, faces, tri, sx, sy, width, height):
    """(n,3) float64 perspective-correct weights of the original triangles at window (sx, sy)."""
    px = 2.0 * sx / width - 1.0
    py = 1.0 - 2.0 * sy / height
    c = clip.astype(np.float64)[faces[tri]]                 # (n, 3, 4)
    u = c[:, :, 0] - px[:, None] * c[:, :, 3]
    v = c[:, :, 1] - py[:, None] * c[:, :, 3]
    a = np.stack([u[:, 1] * v[:, 2] - v[:, 1] * u[:, 2],
                  u[:, 2] * v[:, 0] - v[:, 2] * u[:, 0],
                  u[:, 0] * v[:, 1] - v[:, 0] * u[:, 1]], axis=1)
    s = a.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        b = np.where(np.isfinite(s) & (s != 0), a / s, 1.0 / 3.0)
    b = np.clip(b, 0.0, 1.0)
    return b / b.sum(axis=1, keepdims=True), c, px, py, u, v, s


class _Samples:
    """The visible samples `idx` of one material (see shade_samples): their triangles,
    perspective-correct barycentrics and interpolated attributes in float64, and the filtered
    texture lookups at them. n and pos are what the normal map, bump and displacement leave."""

    def __init__(self, ps, plan, tri_id, idx, clip):
        sc = ps.scene.render
        W, H, S = sc.width, sc.height, sc.samples
        offs = sample_offsets(S)
        s = idx % S
        p = idx // S
        sx = ((p % W) * SUBPIXEL + offs[s, 0]) / float(SUBPIXEL)
        sy = ((p // W) * SUBPIXEL + offs[s, 1]) / float(SUBPIXEL)
        self.ps, self.plan, self.k = ps, plan, len(idx)
        self.tri = tri = np.asarray(tri_id).reshape(-1)[idx].astype(np.int64) - 1
        b, c, px, py, uu, vv, ssum = barycentrics(clip, ps.faces, tri, sx, sy, W, H)
        if sc.interpolation == "affine":
            a = b * c[:, :, 3]
            ok = (a >= 0).all(axis=1) & (a.sum(axis=1) > 0)
            b = np.where(ok[:, None], a / np.where(ok, a.sum(axis=1), 1.0)[:, None], b)
        self.b, self.fv = b, ps.faces[tri]
        a = self.a = plan.effects.attributes
        self.n = self.t = None
        if "normal" in a:
            n = self.lerp(ps.normals)
            zero = (n ** 2).sum(axis=1) < 1e-12
            n[zero] = ps.face_normals[tri[zero]]
            self.n = n
        self.uv = self.lerp(ps.uvs) if "uv" in a else None
        self.pos = self.lerp(ps.positions) if "position" in a else None
        self.duv = self._uv_derivatives(c, uu, vv, ssum, W, H) if plan.effects.mipmaps else None
        if "tangent" in a:
            self.t = self.lerp(ps.tangents)[:, :3]
            self.hand = np.where(ps.tangents[self.fv[:, 0], 3] >= 0, 1.0, -1.0)[:, None]

    def lerp(self, attr):
        return np.einsum("nk,nkc->nc", self.b, attr.astype(np.float64)[self.fv])

    def _uv_derivatives(self, c, uu, vv, ssum, W, H):
        """(d uv/d px, d uv/d py) (n, 2) each, in uv per pixel."""
        # d/dpx of a_i: -w_j v_k + v_j w_k ; d/dpy: -u_j w_k + w_j u_k  (cyclic i, j, k)
        w = c[:, :, 3]
        j, k = [1, 2, 0], [2, 0, 1]
        dax = -w[:, j] * vv[:, k] + vv[:, j] * w[:, k]
        day = -uu[:, j] * w[:, k] + w[:, j] * uu[:, k]
        bb = np.stack([uu[:, 1] * vv[:, 2] - vv[:, 1] * uu[:, 2], uu[:, 2] * vv[:, 0] - vv[:, 2] * uu[:, 0],
                       uu[:, 0] * vv[:, 1] - vv[:, 0] * uu[:, 1]], axis=1) / ssum
        dbx = (dax - bb * dax.sum(axis=1, keepdims=True)) / ssum * (2.0 / W)
        dby = (day - bb * day.sum(axis=1, keepdims=True)) / ssum * (-2.0 / H)
        tuv = self.ps.uvs.astype(np.float64)[self.fv]
        return np.einsum("nk,nkc->nc", dbx, tuv), np.einsum("nk,nkc->nc", dby, tuv)

    def lod_of(self, tex_img):
        duv = self.duv
        if duv is None:
            return None
        h, w_ = tex_img.shape[:2]
        ax = duv[0] * (w_, h)
        ay = duv[1] * (w_, h)
        rho2 = np.maximum((ax ** 2).sum(axis=1), (ay ** 2).sum(axis=1))
        with np.errstate(divide="ignore", invalid="ignore"):
            lod = np.where(rho2 > 0, 0.5 * np.log2(rho2), 0.0)
        return np.where(np.isfinite(lod), lod, 0.0)

    def lookup(self, tex, img, src, u, v, filt):
        """One filtered lookup; anisotropic walks the footprint of the same uv derivatives."""
        if filt == "anisotropic":
            duv = self.duv
            return sample_reference(src, u, v, filt, tex.wrap, duv=(duv[0][:, 0], duv[0][:, 1],
                                    duv[1][:, 0], duv[1][:, 1]),
                                    max_anisotropy=tex.max_anisotropy)
        return sample_reference(src, u, v, filt, tex.wrap, self.lod_of(img) if filt in DERIVATIVE_FILTERS
                                else None)

    def texture(self, tex):
        """Texture tex at the samples' uv with its own filter, (n, channels)."""
        src = tex.mips() if tex.filter in MIP_FILTERS else tex.image()
        return self.lookup(tex, tex.image(), src, self.uv[:, 0], self.uv[:, 1], tex.filter)

    def rgb(self, tex):
        """texture() as (n, 3): grey repeated, alpha dropped."""
        rgb = self.texture(tex)
        return np.repeat(rgb, 3, axis=-1) if rgb.shape[-1] == 1 else rgb[..., :3]

    def frame(self, n):
        """(unit n, unit tangent, bitangent) of the samples' tangent frame around n."""
        t = self.t
        nu = _unit(n)
        tt = t - nu * (nu * t).sum(axis=1, keepdims=True) if self.plan.per_pixel_frame else t.copy()
        bad = (tt ** 2).sum(axis=1) <= 1e-12
        tt[bad] = _duff(nu[bad]) if bad.any() else tt[bad]
        tt = _unit(tt)
        return nu, tt, self.hand * np.cross(nu, tt)

    def normal_map(self, nm):
        """self.n perturbed by normal map nm (tangent or object space)."""
        n = self.n
        m = 2 * self.texture(nm.texture)[:, :3] - 1
        if nm.flip_green:
            m[:, 1] = -m[:, 1]
        if nm.space == "object":
            nmat = self.ps.obj_nmat.astype(np.float64)[self.ps.tri_obj[self.tri]]
            o = np.einsum("nij,nj->ni", nmat, m)
            ok = (o ** 2).sum(axis=1) > 1e-30
            n[ok] = _unit(o[ok])
        else:
            m[:, :2] *= nm.strength
            ident = (m[:, 0] == 0) & (m[:, 1] == 0) & (m[:, 2] > 0)
            nu, tt, bt = self.frame(n)
            pn = m[:, :1] * tt + m[:, 1:2] * bt + m[:, 2:3] * nu
            ok = ~ident & ((pn ** 2).sum(axis=1) > 1e-30)
            n[ok] = _unit(pn[ok])

    def bump(self, bp, src):
        """self.n bumped (and self.pos displaced) by the height map of src (a Bump or a shading
        Displacement) with the plan's constants bp."""
        uv, n = self.uv, self.n
        c1, c2, scaled, disp, mid = bp.c_u, bp.c_v, bp.world_scaled, bp.displace, bp.midlevel
        himg = luminance(src.texture.image())
        hh, hw = himg.shape
        hf = src.texture.filter
        # the map's own filter for all three taps; trilinear: one level per sample, from its uv
        # derivatives (the offsets stay level-0 texels)
        hsrc = build_mips(himg) if hf in MIP_FILTERS else himg

        def hgt(du, dv):
            return self.lookup(src.texture, himg, hsrc, uv[:, 0] + du, uv[:, 1] + dv, hf)[..., 0]
        h0, hu, hv = hgt(0, 0), hgt(1.0 / hw, 0), hgt(0, 1.0 / hh)
        cu = np.full(self.k, float(c1))
        cv = np.full(self.k, float(c2))
        if scaled:
            ul = self.lerp(self.ps.uvlen)
            cu = np.where(ul[:, 0] > 1e-30, c1 / np.where(ul[:, 0] > 1e-30, ul[:, 0], 1), 0.0)
            cv = np.where(ul[:, 1] > 1e-30, c2 / np.where(ul[:, 1] > 1e-30, ul[:, 1], 1), 0.0)
        dpdu = cu * (hu - h0)
        dpdv = cv * (hv - h0)
        nu, tt, bt = self.frame(n)
        if disp is not None and self.pos is not None:
            self.pos = self.pos + (float(disp) * (h0 - float(mid)))[:, None] * nu
        pn = -dpdu[:, None] * tt - dpdv[:, None] * bt + nu
        flat = (dpdu == 0) & (dpdv == 0)
        self.n = np.where(flat[:, None], n, _unit(pn))


def shade_samples(ps, plan, tri_id, idx, clip, eye, lights=None, visibility=None):
    """Linear RGB (n, 3) float64 for the visible samples `idx` of material `plan`.

    ps: the PreparedScene; tri_id: the frame's flat visibility ids (triangle + 1 per sample,
    index (y*W + x)*S + s); clip: the frame's clip coordinates; eye: world-space eye; lights:
    None for a scene of unshadowed point lights, else the frame's (light table, shadow maps,
    map table) - every light type, shadowed by the same maps (light_terms). visibility: instead
    of maps, {index in lights.all(): (n,) lit share of each sample} for the shadowed lights
    (the exact ray cast of accuracy.visibility), and for a soft-shadowed area light a function
    (pos, n, v, shininess, triangles) -> its exact (diffuse, specular) integrals (radiance 1;
    accuracy.area_shadow)."""
    eff, mat = plan.effects, plan.material
    s = _Samples(ps, plan, tri_id, idx, clip)
    if eff.normal_map:
        s.normal_map(mat.normal_map)
    if plan.bump is not None:
        s.bump(plan.bump, getattr(mat, "bump", None) or mat.displacement)
    if eff.shader == "normal":
        return (_unit(s.n) + 1.0) * 0.5
    kd = np.broadcast_to(mat.color.astype(np.float64), (s.k, 3)).copy()
    if eff.color_source == "vertex" or (eff.texture and "color" in s.a):   # (texel x vertex)
        kd = s.lerp(ps.colors)
    if eff.texture:
        kd = kd * s.rgb(mat.texture)
    if eff.shader == "color":
        return kd
    n = _unit(s.n)
    v = _unit(np.asarray(eye, np.float64) - s.pos)
    gn = ps.face_normals[s.tri].astype(np.float64) if lights is not None else None
    if eff.shader == "pbr":
        return _pbr(s, kd, n, v, gn, lights, visibility)
    return _blinn_phong(s, kd, n, v, gn, lights, visibility)


def _pbr(s, kd, n, v, gn, lights, visibility):
    """Shader pbr at the samples s: base colour kd, unit normals n and view directions v."""
    mat, eff, k = s.plan.material, s.plan.effects, s.k
    met = np.full(k, float(np.float32(mat.metallic)))
    rough = np.full(k, float(np.float32(mat.roughness)))
    occ = np.ones(k)
    em = np.broadcast_to(mat.emissive.astype(np.float32).astype(np.float64), (k, 3)).copy()
    if "metallic_roughness" in eff.pbr_maps:
        t = s.rgb(mat.metallic_roughness)
        met, rough = met * t[:, 2], rough * t[:, 1]
    if "occlusion" in eff.pbr_maps:
        occ = 1.0 + float(np.float32(mat.occlusion_strength)) * (s.rgb(mat.occlusion)[:, 0] - 1)
    if "emissive_texture" in eff.pbr_maps:
        em = em * s.rgb(mat.emissive_texture)
    L = s.ps.scene.lights
    terms = light_terms(L, s.pos, gn, lights, visibility, every=True)
    return np.minimum(pbr_terms(n, v, kd, met, rough, occ, em, L.ambient, terms), 1e37)


def _blinn_phong(s, kd, n, v, gn, lights, visibility):
    """Shader blinn_phong at the samples s: every light's diffuse and (eff.specular) specular
    term, the area lights' exact integrals (soft shadows: soft_share or visibility's)."""
    mat, eff, pos = s.plan.material, s.plan.effects, s.pos
    L = s.ps.scene.lights
    ka = kd if mat.ka is None else mat.ka                  # ka: null follows kd
    out = np.broadcast_to(ka * L.ambient, (s.k, 3)).astype(np.float64)
    for l, intensity in light_terms(L, pos, gn, lights, visibility):
        ndl = np.maximum(0.0, (n * l).sum(axis=1))[:, None]
        out = out + kd * intensity * ndl
        if eff.specular:
            h = _unit(l + v)
            ndh = np.maximum(0.0, (n * h).sum(axis=1))
            out = out + mat.ks * intensity * (ndh ** mat.shininess)[:, None]
    every = L.all()
    for j0, light in enumerate(L.areas):   # rasterizer.tiles.area_light's twin
        j = len(every) - len(L.areas) + j0
        diff, spec = area_terms(light, pos, n, v, float(mat.shininess))
        if lights is not None and light.shadow is not None:
            table, smap, sinfo = lights
            vd, vs = soft_share(table[j], pos, n, gn, v, float(mat.shininess), smap, sinfo)
            diff, spec = diff * vd, spec * vs
        elif visibility is not None and j in visibility:
            diff, spec = visibility[j](pos, n, v, float(mat.shininess), s.tri)
        rad = np.minimum(np.asarray(light.radiance, np.float64), 1e30)
        out = out + kd * np.minimum(rad * diff[:, None], 1e30)
        if eff.specular:
            out = out + mat.ks * np.minimum(rad * spec[:, None], 1e30)
    return np.minimum(out, 1e37)


def pbr_terms(n, v, base, metallic, roughness, occlusion, emissive, ambient, terms):
    """rasterizer.pbr's L in float64 (the glTF 2.0 appendix B BRDF; see that module): n, v
    (k, 3) unit vectors, base (k, 3), metallic / roughness / occlusion (k,), emissive (k, 3),
    ambient Ia (3,), terms: (l, E) per light (light_terms)."""
    from rasterizer.core.limits import PBR_MIN_ROUGHNESS
    met = metallic[:, None]
    c_diff = base * (1.0 - met)
    f0 = 0.04 * (1.0 - met) + base * met
    a = np.clip(roughness, PBR_MIN_ROUGHNESS, 1.0) ** 2
    a2 = (a * a)[:, None]
    out = np.asarray(ambient, np.float64) * c_diff * occlusion[:, None] + emissive
    ndv = np.clip((n * v).sum(axis=1), 0.0, 1.0)[:, None]
    for l, e in terms:
        h = _unit(l + v)
        ndl = np.clip((n * l).sum(axis=1), 0.0, 1.0)[:, None]
        ndh = np.clip((n * h).sum(axis=1), 0.0, 1.0)[:, None]
        vdh = np.clip((v * h).sum(axis=1), 0.0, 1.0)[:, None]
        F = f0 + (1.0 - f0) * (1.0 - vdh) ** 5
        D = a2 / (np.pi * (ndh * ndh * (a2 - 1.0) + 1.0) ** 2)
        den = ndl * np.sqrt(ndv * ndv * (1.0 - a2) + a2) + ndv * np.sqrt(ndl * ndl * (1.0 - a2) + a2)
        vis = np.where(den > 0, 0.5 / np.where(den > 0, den, 1.0), 0.0)
        out = out + ((1.0 - F) * c_diff / np.pi + F * D * vis) * np.minimum(e * ndl, 1e30)
    return out


def light_terms(scene_lights, pos, gn=None, lights=None, visibility=None, every=False):
    """(l, E) per light, float64: l (n, 3) the unit direction to the light, E (n, 3) what
    arrives (its type's arriving(): point I/r², directional E, spot I/r² · smoothstep(cos outer,
    cos inner, -l·d); area lights: None, shade_samples adds them), times the shadow factor when
    `lights` = (light table, maps, map table) of the frame (rasterizer.tiles.lighting /
    rasterizer.frame.shadows) is given; gn: geometric normals (slope bias);
    or times visibility[j] (see shade_samples) when that is given."""
    every = every or lights is not None or visibility is not None
    rows = scene_lights.all() if every else scene_lights.points
    for j, light in enumerate(rows):
        terms = light.arriving(pos)
        if terms is None:                        # not a direction: shade_samples adds these
            continue
        l, e = terms
        if lights is not None and light.shadow is not None:
            table, smap, sinfo = lights.lights, lights.shadow_maps, lights.map_table
            e = e * shadow_factor(pos, np.abs((gn * l).sum(axis=1)), table[j], smap, sinfo)[:, None]
        elif visibility is not None and j in visibility:
            e = e * np.asarray(visibility[j], np.float64)[:, None]
        yield l, e


def soft_share(row, pos, n, gn, v, p, smap, sinfo):
    """rasterizer.tiles.area_light.soft_pass in float64 NumPy: the (diffuse, specular) lit
    shares (k,) of points pos under area light row `row` (float32 light table), n unit normals,
    gn geometric normals, v unit view directions, p the shininess; each map's bilinear lookup
    is shadow_factor's (a one-map row of that map)."""
    r = np.asarray(row, np.float64)
    nn = int(r[LX_AREA_MAPS])
    c, nl = r[LX_PX:LX_PZ + 1], r[LX_DX:LX_DZ + 1]
    w, h = r[LX_AX:LX_AZ + 1], r[LX_BX:LX_BZ + 1]
    back = ((pos - c) @ nl) < 0
    one = np.array(row, np.float32)
    one[LX_TYPE] = LIGHT_SPOT                    # shadow_factor: map LX_SHADOW, no cube face
    one[LX_PCF] = 2
    sums = np.zeros((6, len(pos)))               # sd, td, s0, t0, ss, ts
    for a in range(nn):
        for b in range(nn):
            l = c + ((2 * a + 1) / nn - 1) * w + ((2 * b + 1) / nn - 1) * h - pos
            r2 = (l * l).sum(axis=1)
            ok = r2 > 1e-300
            l = l / np.sqrt(np.where(ok, r2, 1.0))[:, None]
            g = np.where(ok, np.abs(l @ nl) / np.where(ok, r2, 1.0), 0.0)
            ndl = (n * l).sum(axis=1)
            cos_t = np.abs((gn * l).sum(axis=1))
            vis = np.ones(len(pos))
            for side in (False, True):
                sel = back == side
                if sel.any():
                    one[LX_SHADOW] = r[LX_SHADOW] + (nn * nn if side else 0) + a * nn + b
                    vis[sel] = shadow_factor(pos[sel], cos_t[sel], one, smap, sinfo)
            hv = l + v
            hl = np.linalg.norm(hv, axis=1)
            ch = np.where(hl > 1e-30, (n * hv).sum(axis=1) / np.where(hl > 1e-30, hl, 1.0), 0.0)
            wd = np.where(ndl > 0, ndl * g, 0.0)
            ws = np.where(ndl > 0, np.maximum(ch, 0.0) ** p * g, 0.0)
            for i, wt in enumerate((wd, g, ws)):
                sums[2 * i] += wt * vis
                sums[2 * i + 1] += wt
    sd, td, s0, t0, ss, ts = sums
    with np.errstate(divide="ignore", invalid="ignore"):
        vd = np.where(td > 0, sd / td, np.where(t0 > 0, s0 / t0, 1.0))
        vs = np.where(ts > 0, ss / ts, vd)
    return vd, vs


def shadow_factor(pos, cos_t, light, smap, sinfo):
    """The shadow lookup of rasterizer.tiles.lighting for many points in float64 NumPy (the
    float32 reference depth and map compared as the kernel does): the lit share of the pcf x pcf
    taps around each point's texel, or for pcf 2 the bilinear-weighted 2x2 taps around it (see
    rasterizer.tiles.lighting for the bias)."""
    pos = np.asarray(pos, np.float64)
    m = np.full(len(pos), int(light[LX_SHADOW]), np.int64)
    if int(light[LX_TYPE]) == LIGHT_POINT:
        v = pos - light[LX_PX:LX_PZ + 1].astype(np.float64)
        a = np.abs(v)
        axis = np.where((a[:, 0] >= a[:, 1]) & (a[:, 0] >= a[:, 2]), 0,
                        np.where(a[:, 1] >= a[:, 2], 1, 2))
        m += 2 * axis + (v[np.arange(len(v)), axis] < 0)
    rows = sinfo[m]
    h = np.concatenate([pos, np.ones((len(pos), 1))], axis=1)
    vp = rows[:, :16].reshape(-1, 4, 4)
    c = np.einsum("nij,nj->ni", vp, h)
    d = np.einsum("nj,nj->n", rows[:, SM_DEPTH:SM_DEPTH + 4], h)
    res = rows[:, SM_RES].astype(np.int64)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (c[:, 0] / c[:, 3] * 0.5 + 0.5) * res
        vv = (0.5 - c[:, 1] / c[:, 3] * 0.5) * res
    inside = (c[:, 3] > 0) & (u >= 0) & (u < res) & (vv >= 0) & (vv < res)
    u = np.where(inside, u, 0.0)
    vv = np.where(inside, vv, 0.0)
    cc = np.clip(cos_t, 0.0, 1.0)
    s = np.sqrt(np.maximum(1.0 - cc * cc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_t = np.where(s < MAX_SLOPE_TAN * cc, s / cc, MAX_SLOPE_TAN)
    pcf = int(light[LX_PCF])
    texel = rows[:, SM_TEXEL_A] + rows[:, SM_TEXEL_B] * d
    # the bias folded into a float32 reference depth, compared with the float32 map
    ref = (d - texel * (float(light[LX_BIAS]) + float(light[LX_SLOPE]) * (pcf + 1) / 2 * tan_t)
           ).astype(np.float32)
    off = rows[:, SM_OFFSET].astype(np.int64)
    if pcf == 2:
        # bilinear 2x2: the four texel centres around (u, v), weighted bilinearly
        su, sv = u - 0.5, vv - 0.5
        i0, j0 = np.floor(su).astype(np.int64), np.floor(sv).astype(np.int64)
        fx, fy = su - i0, sv - j0
        lit = np.zeros(len(pos))
        for dj, wj in ((0, 1.0 - fy), (1, fy)):
            jj = np.clip(j0 + dj, 0, res - 1)
            for di, wi in ((0, 1.0 - fx), (1, fx)):
                ii = np.clip(i0 + di, 0, res - 1)
                lit += wi * wj * (ref <= smap[off + jj * res + ii])
        return np.where(inside, lit, 1.0)
    r = pcf // 2
    i0, j0 = u.astype(np.int64), vv.astype(np.int64)
    lit = np.zeros(len(pos))
    for dj in range(-r, r + 1):
        jj = np.clip(j0 + dj, 0, res - 1)
        for di in range(-r, r + 1):
            ii = np.clip(i0 + di, 0, res - 1)
            lit += ref <= smap[off + jj * res + ii]
    return np.where(inside, lit / (2 * r + 1) ** 2, 1.0)
