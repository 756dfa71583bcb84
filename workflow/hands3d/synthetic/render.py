"""Ray-cast rendering of spheres, tapered capsules and ellipsoids through a distorting lens.

Every image is first rendered as an ideal pinhole image on a padded canvas (``LensWarp``) that
covers the whole barrel-distorted field of view, then warped to the raw (distorted) image with
``cv2.remap``. The warp maps each output pixel to its ideal pinhole position with
``cv2.undistortPointsIter``, so a rendered point lands exactly where ``cv2.projectPoints`` with
the same K and D puts it. Pixel centres are at integer coordinates (OpenCV's convention).

Primitives are rasterised by their projected bounding boxes: per primitive one vectorised
ray intersection over the box, z-buffered on the ray distance (mm).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np

from hands3d.camera import Camera

_NEAR_MM = 20.0


@dataclass(frozen=True)
class LensWarp:
    """Padded ideal canvas of one camera and the remap to its distorted image.

    canvas_K: (3, 3) intrinsics of the canvas (K shifted by the padding offset).
    canvas_size: (width, height) of the canvas; image_size: (width, height) of the output.
    map1, map2: fixed-point maps for ``cv2.remap`` (output pixel -> canvas position).
    rays: (Hc, Wc, 3) float32 unit ray directions in the camera frame, one per canvas pixel.
    """

    camera_name: str
    canvas_K: np.ndarray
    canvas_size: tuple[int, int]
    image_size: tuple[int, int]
    map1: np.ndarray
    map2: np.ndarray
    rays: np.ndarray = field(repr=False)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(..., 3) camera-frame points -> (..., 2) canvas pixel positions (pinhole)."""
        p = np.asarray(points_cam, dtype=np.float64)
        K = self.canvas_K
        z = p[..., 2]
        return np.stack([K[0, 0] * p[..., 0] / z + K[0, 1] * p[..., 1] / z + K[0, 2],
                         K[1, 1] * p[..., 1] / z + K[1, 2]], axis=-1)


def ideal_positions(camera: Camera, pixels: np.ndarray) -> np.ndarray:
    """(N, 2) distorted pixels -> (N, 2) ideal pinhole pixels (same K), tight iterative inverse."""
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    pts = np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    out = cv2.undistortPointsIter(pts, camera.K, camera.dist, None, camera.K, criteria)
    return out.reshape(-1, 2)


@functools.lru_cache(maxsize=8)
def _cached_warp(name: str, K: tuple, dist: tuple, size: tuple[int, int], margin_px: int) -> LensWarp:
    camera = Camera(name, np.array(K).reshape(3, 3), np.array(dist), np.eye(3), np.zeros(3), size)
    w, h = size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    ideal = ideal_positions(camera, np.stack([u.ravel(), v.ravel()], axis=-1))
    lo = np.floor(ideal.min(axis=0)) - margin_px
    hi = np.ceil(ideal.max(axis=0)) + margin_px
    offset = -lo  # canvas = ideal + offset
    wc, hc = int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1
    map_xy = (ideal + offset).reshape(h, w, 2).astype(np.float32)
    map1, map2 = cv2.convertMaps(map_xy, None, cv2.CV_16SC2)
    canvas_K = camera.K.copy()
    canvas_K[0, 2] += offset[0]
    canvas_K[1, 2] += offset[1]
    uc, vc = np.meshgrid(np.arange(wc, dtype=np.float64), np.arange(hc, dtype=np.float64))
    y = (vc - canvas_K[1, 2]) / canvas_K[1, 1]
    x = (uc - canvas_K[0, 2] - canvas_K[0, 1] * y) / canvas_K[0, 0]
    rays = np.stack([x, y, np.ones_like(x)], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    rays = rays.astype(np.float32)
    rays.setflags(write=False)
    return LensWarp(name, canvas_K, (wc, hc), (w, h), map1, map2, rays)


def lens_warp(camera: Camera, margin_px: int = 6) -> LensWarp:
    """The canvas and remap of ``camera`` (computed once per distinct intrinsics, then cached)."""
    if camera.image_size is None:
        raise ValueError(f"camera {camera.name}: image_size is needed to render")
    return _cached_warp(camera.name, tuple(camera.K.ravel()), tuple(camera.dist.ravel()),
                        tuple(camera.image_size), margin_px)


@dataclass
class Solids:
    """Primitives in the camera frame (mm) with albedo (BGR, 0-1) and specular strength.

    spheres: centre (S, 3), radius (S,); cones: a (C, 3), b (C, 3), ra (C,), rb (C,);
    ellipsoids: centre (E, 3), axes (E, 3, 3) with semi-axis vectors as columns.
    """

    sphere_c: list = field(default_factory=list)
    sphere_r: list = field(default_factory=list)
    sphere_col: list = field(default_factory=list)
    cone_a: list = field(default_factory=list)
    cone_b: list = field(default_factory=list)
    cone_ra: list = field(default_factory=list)
    cone_rb: list = field(default_factory=list)
    cone_col: list = field(default_factory=list)
    ell_c: list = field(default_factory=list)
    ell_axes: list = field(default_factory=list)
    ell_col: list = field(default_factory=list)

    def add_spheres(self, c: np.ndarray, r: np.ndarray, colour: np.ndarray) -> None:
        c = np.atleast_2d(c)
        self.sphere_c.extend(c)
        self.sphere_r.extend(np.broadcast_to(r, (len(c),)))
        self.sphere_col.extend(np.broadcast_to(colour, (len(c), 4)))

    def add_cones(self, a: np.ndarray, b: np.ndarray, ra: np.ndarray, rb: np.ndarray,
                  colour: np.ndarray) -> None:
        a = np.atleast_2d(a)
        self.cone_a.extend(a)
        self.cone_b.extend(np.atleast_2d(b))
        self.cone_ra.extend(np.broadcast_to(ra, (len(a),)))
        self.cone_rb.extend(np.broadcast_to(rb, (len(a),)))
        self.cone_col.extend(np.broadcast_to(colour, (len(a), 4)))

    def add_ellipsoids(self, c: np.ndarray, axes: np.ndarray, colour: np.ndarray) -> None:
        c = np.atleast_2d(c)
        self.ell_c.extend(c)
        self.ell_axes.extend(np.asarray(axes).reshape(-1, 3, 3))
        self.ell_col.extend(np.broadcast_to(colour, (len(c), 4)))

    def transformed(self, R: np.ndarray, T: np.ndarray) -> "Solids":
        """The same solids after x -> R x + T (e.g. scene frame -> camera frame)."""
        out = Solids()
        if self.sphere_c:
            out.add_spheres(np.asarray(self.sphere_c) @ R.T + T, np.asarray(self.sphere_r),
                            np.asarray(self.sphere_col))
        if self.cone_a:
            out.add_cones(np.asarray(self.cone_a) @ R.T + T, np.asarray(self.cone_b) @ R.T + T,
                          np.asarray(self.cone_ra), np.asarray(self.cone_rb), np.asarray(self.cone_col))
        if self.ell_c:
            out.add_ellipsoids(np.asarray(self.ell_c) @ R.T + T,
                               np.einsum("ij,njk->nik", R, np.asarray(self.ell_axes)),
                               np.asarray(self.ell_col))
        return out


def _boxes(warp: LensWarp, corners: np.ndarray) -> np.ndarray:
    """(N, M, 3) camera-frame corner points of convex hulls -> (N, 4) int boxes x0, y0, x1, y1.

    Boxes of primitives reaching behind the near plane or outside the canvas come out empty.
    """
    wc, hc = warp.canvas_size
    z = corners[..., 2]
    ok = np.all(z > _NEAR_MM, axis=-1)
    zs = np.where(z > _NEAR_MM, z, 1.0)
    uv = warp.project(np.concatenate([corners[..., :2], zs[..., None]], axis=-1))
    x0 = np.floor(uv[..., 0].min(axis=-1))
    x1 = np.ceil(uv[..., 0].max(axis=-1)) + 1
    y0 = np.floor(uv[..., 1].min(axis=-1))
    y1 = np.ceil(uv[..., 1].max(axis=-1)) + 1
    boxes = np.stack([np.clip(x0, 0, wc), np.clip(y0, 0, hc), np.clip(x1, 0, wc), np.clip(y1, 0, hc)],
                     axis=-1).astype(np.int64)
    boxes[~ok] = 0
    return boxes


_CUBE = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


@dataclass(frozen=True)
class Lighting:
    """Directional light in the camera frame (unit vector towards the light) and shading terms."""

    to_light: np.ndarray
    ambient: float = 0.38
    diffuse: float = 0.62
    wrap: float = 0.35
    shininess: float = 24.0


class Rasterizer:
    """Z-buffered ray casting of ``Solids`` onto the canvas of one ``LensWarp``."""

    def __init__(self, warp: LensWarp, background_bgr: np.ndarray, background_depth_mm: np.ndarray,
                 lighting: Lighting) -> None:
        hc_wc = (warp.canvas_size[1], warp.canvas_size[0])
        if background_bgr.shape[:2] != hc_wc or background_depth_mm.shape != hc_wc:
            raise ValueError(f"camera {warp.camera_name}: background must be {hc_wc}, "
                             f"got {background_bgr.shape[:2]} and {background_depth_mm.shape}")
        self.warp = warp
        self.background = background_bgr.astype(np.float32)
        self.background_depth = background_depth_mm.astype(np.float32)
        self.lighting = lighting
        L = np.asarray(lighting.to_light, dtype=np.float64)
        self._L = (L / np.linalg.norm(L)).astype(np.float32)

    def _shade(self, rd: np.ndarray, n: np.ndarray, col: np.ndarray) -> np.ndarray:
        """(k, 3) rays, (k, 3) unit normals, (4,) albedo BGR + specular -> (k, 3) BGR 0-255."""
        lt = self.lighting
        L = self._L
        ndl = n[..., 0] * L[0] + n[..., 1] * L[1] + n[..., 2] * L[2]
        lam = np.clip((ndl + lt.wrap) / (1.0 + lt.wrap), 0.0, 1.0)
        # Blinn-Phong highlight, half vector between the light and the viewer (-rd)
        hx, hy, hz = L[0] - rd[..., 0], L[1] - rd[..., 1], L[2] - rd[..., 2]
        hn = np.sqrt(hx * hx + hy * hy + hz * hz) + 1e-6
        ndh = np.clip((n[..., 0] * hx + n[..., 1] * hy + n[..., 2] * hz) / hn, 0.0, 1.0)
        spec = col[3] * ndh ** lt.shininess
        # rim darkening towards grazing angles helps the silhouette read as a rounded body
        ndv = np.clip(-(n[..., 0] * rd[..., 0] + n[..., 1] * rd[..., 1] + n[..., 2] * rd[..., 2]), 0.0, 1.0)
        shade = (lt.ambient + lt.diffuse * lam) * (0.82 + 0.18 * ndv)
        return 255.0 * (shade[..., None] * col[:3] + spec[..., None])

    def _write(self, img: np.ndarray, zbuf: np.ndarray, box: np.ndarray, t: np.ndarray, rd: np.ndarray,
               normals, col: np.ndarray) -> None:
        """Z-test ray distances ``t`` (h, w) of one primitive's box; shade only the visible pixels.

        normals(hit) -> (k, 3) unit normals of the pixels selected by the boolean mask ``hit``.
        """
        x0, y0, x1, y1 = box
        zb = zbuf[y0:y1, x0:x1]
        hit = t < zb
        if not hit.any():
            return
        n = normals(hit)
        zb[hit] = t[hit]
        img[y0:y1, x0:x1][hit] = self._shade(rd[hit], n, col)

    def render(self, solids: Solids) -> np.ndarray:
        """Canvas image (Hc, Wc, 3) float32 BGR 0-255 of the solids over the background."""
        img = self.background.copy()
        zbuf = self.background_depth.copy()
        self.draw(img, zbuf, solids)
        return img

    def draw(self, img: np.ndarray, zbuf: np.ndarray, solids: Solids) -> None:
        """Z-buffer ``solids`` into ``img`` (Hc, Wc, 3) and ``zbuf`` (Hc, Wc) in place.

        Primitives are drawn front to back (nearest first), so hidden pixels are rarely shaded.
        Long tapered capsules are split into shorter ones (exactly the same solid) to tighten boxes.
        """
        rays = self.warp.rays
        items: list[tuple[float, int, object, np.ndarray, np.ndarray]] = []  # (zmin, order, geom, box, col)
        if solids.sphere_c:
            c = np.asarray(solids.sphere_c, dtype=np.float64)
            r = np.asarray(solids.sphere_r, dtype=np.float64)
            cols = np.asarray(solids.sphere_col, dtype=np.float32)
            boxes = _boxes(self.warp, c[:, None, :] + r[:, None, None] * _CUBE[None])
            for i in range(len(c)):
                items.append((c[i, 2] - r[i], len(items), ("sphere", c[i], r[i]), boxes[i], cols[i]))
        if solids.cone_a:
            pa, pb, ra, rb = _split_cones(np.asarray(solids.cone_a, dtype=np.float64),
                                          np.asarray(solids.cone_b, dtype=np.float64),
                                          np.asarray(solids.cone_ra, dtype=np.float64),
                                          np.asarray(solids.cone_rb, dtype=np.float64),
                                          np.asarray(solids.cone_col, dtype=np.float32))
            cols = ra[1]
            ra, rb = ra[0], rb
            corners = np.concatenate([pa[:, None] + ra[:, None, None] * _CUBE[None],
                                      pb[:, None] + rb[:, None, None] * _CUBE[None]], axis=1)
            boxes = _boxes(self.warp, corners)
            zmin = np.minimum(pa[:, 2] - ra, pb[:, 2] - rb)
            for i in range(len(pa)):
                items.append((zmin[i], len(items), ("cone", pa[i], pb[i], ra[i], rb[i]), boxes[i], cols[i]))
        if solids.ell_c:
            c = np.asarray(solids.ell_c, dtype=np.float64)
            A = np.asarray(solids.ell_axes, dtype=np.float64)
            cols = np.asarray(solids.ell_col, dtype=np.float32)
            boxes = _boxes(self.warp, c[:, None, :] + np.einsum("nij,mj->nmi", A, _CUBE))
            for i in range(len(c)):
                items.append((c[i, 2] - np.linalg.norm(A[i], axis=0).max(), len(items), ("ellipsoid", c[i], A[i]),
                              boxes[i], cols[i]))
        items.sort(key=lambda it: (it[0], it[1]))
        for _, _, geom, box, col in items:
            x0, y0, x1, y1 = box
            if x1 <= x0 or y1 <= y0:
                continue
            rd = rays[y0:y1, x0:x1]
            kind = geom[0]
            if kind == "sphere":
                ci, ri = geom[1].astype(np.float32), np.float32(geom[2])
                t = intersect_sphere(rd, ci, ri)
                self._write(img, zbuf, box, t, rd, lambda hit: (t[hit][:, None] * rd[hit] - ci) / ri, col)
            elif kind == "cone":
                cone = RoundCone(*geom[1:])
                t = cone.intersect(rd)
                self._write(img, zbuf, box, t, rd, lambda hit: cone.normals(rd[hit], t[hit]), col)
            else:
                ell = Ellipsoid(geom[1], geom[2])
                t = ell.intersect(rd)
                self._write(img, zbuf, box, t, rd, lambda hit: ell.normals(rd[hit], t[hit]), col)

    def finish(self, canvas: np.ndarray, noise: np.ndarray | None = None, blur_sigma: float = 0.7) -> np.ndarray:
        """Canvas -> distorted output image (H, W, 3) uint8: remap, optical blur, sensor noise.

        noise: (H, W, 3) int16 (or None) added after the blur.
        """
        out = cv2.remap(np.clip(canvas, 0, 255).astype(np.uint8), self.warp.map1, self.warp.map2,
                        cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if blur_sigma > 0:
            out = cv2.GaussianBlur(out, (0, 0), blur_sigma)
        if noise is not None:
            out = np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)
        return out


def intersect_sphere(rd: np.ndarray, c: np.ndarray, r: float) -> np.ndarray:
    """Ray distance (...,) from the origin along unit ``rd`` (..., 3) to a sphere; inf where missed."""
    c = np.asarray(c, dtype=np.float32)
    b = rd @ c
    h = b * b - np.float32(float(c @ c) - r * r)
    with np.errstate(invalid="ignore"):
        return np.where(h >= 0, b - np.sqrt(h), np.float32(np.inf))


def _split_cones(pa, pb, ra, rb, cols, max_len_mm: float = 90.0):
    """Split round cones longer than ``max_len_mm`` into equal pieces (the union is the same solid).

    Returns pa (N, 3), pb (N, 3), (ra (N,), cols (N, 4)), rb (N,).
    """
    length = np.linalg.norm(pb - pa, axis=-1)
    pieces = np.maximum(1, np.ceil(length / max_len_mm)).astype(int)
    idx = np.repeat(np.arange(len(pa)), pieces)
    k = np.concatenate([np.arange(p) for p in pieces])
    n = pieces[idx]
    s0, s1 = (k / n)[:, None], ((k + 1) / n)[:, None]
    out_a = pa[idx] + s0 * (pb[idx] - pa[idx])
    out_b = pa[idx] + s1 * (pb[idx] - pa[idx])
    out_ra = ra[idx] + s0[:, 0] * (rb[idx] - ra[idx])
    out_rb = ra[idx] + s1[:, 0] * (rb[idx] - ra[idx])
    return out_a, out_b, (out_ra, cols[idx]), out_rb


class Ellipsoid:
    """Ellipsoid with centre c (3,) and axes A (3, 3) (semi-axis vectors as columns), camera frame."""

    def __init__(self, c: np.ndarray, A: np.ndarray) -> None:
        self.Ainv = np.linalg.inv(np.asarray(A, dtype=np.float64)).astype(np.float32)
        self.cl = self.Ainv @ np.asarray(c, dtype=np.float32)

    def intersect(self, rd: np.ndarray) -> np.ndarray:
        """Ray distance (...,) along unit rays ``rd`` (..., 3); inf where missed."""
        dl = rd @ self.Ainv.T
        a = np.einsum("...i,...i->...", dl, dl)
        b = dl @ self.cl
        h = b * b - a * np.float32(float(self.cl @ self.cl) - 1.0)
        with np.errstate(invalid="ignore"):
            return np.where(h >= 0, (b - np.sqrt(h)) / a, np.float32(np.inf))

    def normals(self, rd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Unit outward normals (k, 3) at hits ``t`` (k,) of unit rays ``rd`` (k, 3)."""
        q = t[:, None] * (rd @ self.Ainv.T) - self.cl
        n = q @ self.Ainv
        return n / (np.linalg.norm(n, axis=-1, keepdims=True) + 1e-12)


class RoundCone:
    """Tapered capsule: convex hull of sphere (pa, ra) and sphere (pb, rb), camera frame (mm).

    Closed-form ray intersection for rays from the origin, after I. Quilez's round-cone formula.
    """

    def __init__(self, pa: np.ndarray, pb: np.ndarray, ra: float, rb: float) -> None:
        pa = np.asarray(pa, dtype=np.float64)
        pb = np.asarray(pb, dtype=np.float64)
        if ra < rb:  # larger sphere first
            pa, pb, ra, rb = pb, pa, rb, ra
        self.pa, self.pb, self.ra, self.rb = pa, pb, float(ra), float(rb)
        ba = pb - pa
        self.rr = self.ra - self.rb
        self.m0 = float(ba @ ba)
        self.m1 = float(-ba @ pa)
        self.m5 = float(pa @ pa)
        self.m7 = float(pb @ pb)
        self.d2 = self.m0 - self.rr * self.rr
        self.ba32 = ba.astype(np.float32)
        self.pa32 = pa.astype(np.float32)
        self.pb32 = pb.astype(np.float32)

    def intersect(self, rd: np.ndarray) -> np.ndarray:
        """Ray distance (...,) along unit rays ``rd`` (..., 3); inf where missed."""
        ra, rb, rr, d2, m0, m1, m5, m7 = self.ra, self.rb, self.rr, self.d2, self.m0, self.m1, self.m5, self.m7
        m3 = -(rd @ self.pa32)           # rd . oa
        inf = np.float32(np.inf)
        if d2 <= 1e-6:  # one sphere contains the other
            h1 = m3 * m3 - np.float32(m5 - ra * ra)
            with np.errstate(invalid="ignore"):
                return np.where(h1 > 0, -m3 - np.sqrt(h1), inf)
        m2 = rd @ self.ba32
        m6 = -(rd @ self.pb32)           # rd . ob
        k2 = np.float32(d2) - m2 * m2
        k1 = np.float32(d2) * m3 + m2 * np.float32(-m1 + rr * ra)
        k0 = d2 * m5 - m1 * m1 + 2.0 * m1 * rr * ra - m0 * ra * ra
        h = k1 * k1 - np.float32(k0) * k2
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(h)
            tb = (-sq - k1) / k2
            y = np.float32(m1 - ra * rr) + tb * m2
            body = (y > 0) & (y < d2)
            h1 = m3 * m3 - np.float32(m5 - ra * ra)
            h2 = m6 * m6 - np.float32(m7 - rb * rb)
            t1 = np.where(h1 > 0, -m3 - np.sqrt(h1), inf)
            t2 = np.where(h2 > 0, -m6 - np.sqrt(h2), inf)
            caps = np.minimum(t1, t2)
            t = np.where(body, tb, caps)
            t = np.where(h >= 0, t, inf)
        return t

    def normals(self, rd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Unit outward normals (k, 3) at the hits ``t`` (k,) of unit rays ``rd`` (k, 3)."""
        p = t[:, None] * rd
        # the surface point's sphere of tangency: centre on the axis at parameter s
        ba = self.ba32
        ap = p - self.pa32
        L = np.sqrt(self.m0)
        u = ap @ ba / L                                  # along the axis from pa
        v = np.linalg.norm(ap - u[:, None] * (ba / L), axis=-1)  # distance from the axis
        # tangent spheres: centre at c(s) = pa + s*ba/L; the normal makes angle with sin = rr/L
        sin_a = self.rr / L
        cos_a = np.sqrt(max(1.0 - sin_a * sin_a, 0.0))
        s = u - v * sin_a / max(cos_a, 1e-9)
        s = np.clip(s, 0.0, L)
        centre = self.pa32 + s[:, None] * (ba / L)
        n = p - centre
        return n / (np.linalg.norm(n, axis=-1, keepdims=True) + 1e-12)
